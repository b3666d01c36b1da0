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


def pytest_terminal_summary(terminalreporter):
    """Print the counts of the hostile-input campaign, when it ran (tests/test_hostile.py)."""
    from . import hostile_campaign

    for text in hostile_campaign._REPORTED:
        terminalreporter.write_sep("-", "hostile-input campaign (gh-12)")
        terminalreporter.write_line(text)
