"""The hostile-input campaign (tools/hostile_campaign/runner.py) and a hypothesis fuzz of the
numeric methods: no crash, no silent wrong answer, and clear errors (gh-12)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import casadi_manip as cm
from tools.hostile_campaign import runner

#: The share of refused inputs whose error must be clear (a ValueError naming the argument).
CLEAR_SHARE = 0.98


@pytest.fixture(scope="module")
def campaign():
    return runner.run_campaign()


def _listed(records, outcome):
    return "\n".join(f"  {r['id']}: {r['detail']}" for r in records if r["outcome"] == outcome)


def test_campaign_has_no_crash(campaign):  # gh-12
    runner.report(campaign)
    assert not _listed(campaign, "crash"), "crashes:\n" + _listed(campaign, "crash")


def test_campaign_has_no_silent_wrong_answer(campaign):  # gh-12
    assert not _listed(campaign, "silent"), "silent wrong answers:\n" + _listed(campaign, "silent")


def test_campaign_errors_are_clear(campaign):  # gh-12
    clear = sum(r["outcome"] == "clear" for r in campaign)
    unclear = sum(r["outcome"] == "unclear" for r in campaign)
    assert clear + unclear > 1000, "the campaign lost its cases"
    assert clear / (clear + unclear) >= CLEAR_SHARE, "unclear errors:\n" + _listed(campaign, "unclear")


def test_campaign_valid_inputs_stay_valid(campaign):  # gh-12
    # The good call of every signature must give a finite answer: a campaign whose checks
    # refused everything would otherwise pass.
    good = [r for r in campaign if r["id"].endswith("(good)")]
    assert len(good) > 20
    assert all(r["outcome"] == "valid" for r in good), [r for r in good if r["outcome"] != "valid"]


# ---------------------------------------------------------------------------- fuzzing
_anything = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5),
    st.complex_numbers(),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=8),
    st.lists(st.lists(st.floats(), max_size=3), max_size=4),
    st.dictionaries(st.text(max_size=2), st.floats(), max_size=2),
)


@pytest.fixture(scope="module")
def paper():
    return cm.MobileManipulator("consistent")


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=_anything, slot=st.sampled_from(["q", "qd", "tau", "wrench", "p"]))
def test_forward_dynamics_refuses_or_answers_finite(paper, value, slot):  # gh-12
    args = {"q": np.zeros(4), "qd": np.zeros(4), "tau": np.ones(4), "wrench": None, "p": None, slot: value}
    try:
        qdd = paper.forward_dynamics(**args)
    except ValueError as exc:
        assert slot in str(exc) or isinstance(exc, cm.NumericalError), str(exc)
    else:
        assert qdd.shape == (4,) and np.all(np.isfinite(qdd))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    x=st.lists(st.floats(min_value=-1e300, max_value=1e300), min_size=8, max_size=8),
    u=st.lists(st.floats(min_value=-1e300, max_value=1e300), min_size=4, max_size=4),
)
def test_linearize_of_finite_inputs_is_finite_or_refused(paper, x, u):  # gh-12
    try:
        A, B = cm.linearize(paper, np.array(x), np.array(u))
    except cm.NumericalError:
        return
    assert np.all(np.isfinite(A)) and np.all(np.isfinite(B))
