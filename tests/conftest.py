"""Shared fixtures: one robot per variant, built once per test session."""

import numpy as np
import pytest

import casadi_manip as cm


@pytest.fixture(scope="session", params=cm.MobileManipulator.models())
def robot(request):
    return cm.MobileManipulator(request.param)


@pytest.fixture(scope="session")
def robots():
    return {name: cm.MobileManipulator(name) for name in cm.MobileManipulator.models()}


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


def random_states(rng, n, n_dof=4, speed=3.0):
    """``n`` random (q, qd) pairs: angles in [-pi, pi], rail in [-5, 5], rates in [-speed, speed]."""
    q = rng.uniform(-np.pi, np.pi, (n, n_dof))
    q[:, 0] = rng.uniform(-5, 5, n)
    qd = rng.uniform(-speed, speed, (n, n_dof))
    return q, qd


#: The markers of each test module (registered in pyproject.toml): ``pytest -m "not slow"`` is
#: the quick loop, ``-m "not needs_cc"`` runs without a C compiler.
MODULE_MARKERS = {
    "test_hostile": ("slow",),
    "test_codegen": ("needs_cc", "slow"),
    "test_codegen_names": ("needs_cc", "slow"),
    "test_cache_integrity": ("needs_cc",),
    "test_valgrind": ("needs_cc", "valgrind", "slow"),
    "test_docs": ("docs",),
    "test_montecarlo_dask": ("dask", "slow"),
}


def pytest_collection_modifyitems(config, items):
    """Mark every test of a module in :data:`MODULE_MARKERS`."""
    for item in items:
        module = getattr(item, "module", None)
        name = module.__name__.rsplit(".", 1)[-1] if module is not None else ""
        for marker in MODULE_MARKERS.get(name, ()):
            item.add_marker(marker)


def pytest_terminal_summary(terminalreporter):
    """Print the counts of the hostile-input campaign, when it ran (tests/test_hostile.py)."""
    from . import hostile_campaign

    for text in hostile_campaign._REPORTED:
        terminalreporter.write_sep("-", "hostile-input campaign")
        terminalreporter.write_line(text)
