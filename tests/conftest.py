"""Shared fixtures: one robot per variant, built once per test session."""

from pathlib import Path

import numpy as np
import pytest

import casadi_manip as cm


@pytest.fixture(scope="session", params=cm.MobileManipulator.models())
def robot(request):
    return cm.MobileManipulator(request.param)


@pytest.fixture(scope="session")
def robots():
    return {name: cm.MobileManipulator(name) for name in cm.MobileManipulator.models()}


#: IPOPT's own default ``max_wall_time`` [s], its "no limit".
NO_WALL_TIME_LIMIT = 1e20


@pytest.fixture
def no_wall_clock(monkeypatch):
    """The solves of a test without the wall-time limit (``point_to_point``'s and the
    ``optimize`` command's default ``DEFAULT_TIME_LIMIT`` raised to IPOPT's own 1e20 s): a test's
    outcome must not turn on how fast the machine is.  ``monkeypatch.undo()`` in a test brings
    the shipped default back."""
    import importlib

    from casadi_manip.cli import optimize as cli_optimize

    ptp = importlib.import_module("casadi_manip.optimal.point_to_point")  # the module, not the function
    monkeypatch.setattr(ptp, "DEFAULT_TIME_LIMIT", NO_WALL_TIME_LIMIT)
    monkeypatch.setattr(cli_optimize, "DEFAULT_TIME_LIMIT", NO_WALL_TIME_LIMIT)


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


def random_states(rng, n, n_dof=4, speed=3.0):
    """``n`` random (q, qd) pairs: angles in [-pi, pi], rail in [-5, 5], rates in [-speed, speed]."""
    q = rng.uniform(-np.pi, np.pi, (n, n_dof))
    q[:, 0] = rng.uniform(-5, 5, n)
    qd = rng.uniform(-speed, speed, (n, n_dof))
    return q, qd


#: The markers of each test module (registered in pyproject.toml), by its path under tests/:
#: ``pytest -m "not slow"`` is the quick loop, ``-m "not needs_cc"`` runs without a C compiler.
MODULE_MARKERS = {
    "project/test_campaign.py": ("slow",),
    "codegen/test_codegen.py": ("needs_cc", "slow"),
    "codegen/test_codegen_names.py": ("needs_cc", "slow"),
    "codegen/test_cache_integrity.py": ("needs_cc",),
    "codegen/test_valgrind.py": ("needs_cc", "valgrind", "slow"),
    "project/test_docs.py": ("docs",),
    "studies/test_montecarlo_dask.py": ("dask", "slow"),
}
TESTS = Path(__file__).resolve().parent


def pytest_collection_modifyitems(config, items):
    """Mark every test of a module in :data:`MODULE_MARKERS` (a key that names no test
    module is an error: a moved module would silently lose its markers)."""
    missing = [name for name in MODULE_MARKERS if not (TESTS / name).is_file()]
    if missing:
        raise pytest.UsageError(f"MODULE_MARKERS names test modules that do not exist: {missing}")
    for item in items:
        path = Path(item.path).resolve()
        name = path.relative_to(TESTS).as_posix() if path.is_relative_to(TESTS) else ""
        for marker in MODULE_MARKERS.get(name, ()):
            item.add_marker(marker)


def pytest_terminal_summary(terminalreporter):
    """Print the counts of the hostile-input campaign, when it ran (tests/project/test_campaign.py)."""
    from tools.hostile_campaign import runner

    for text in runner._REPORTED:
        terminalreporter.write_sep("-", "hostile-input campaign")
        terminalreporter.write_line(text)
