"""Parameters: Table 2 defaults, validation, TOML in and out."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import casadi_manip as cm


def test_table2_defaults():
    p = cm.Parameters()
    assert (p.g, p.m_w, p.m_b, p.m1, p.m2, p.m3) == (9.81, 0.25, 1.5, 0.3, 0.5, 0.5)
    assert all(getattr(p, n) == 0.005 for n in ("I_wy", "I_1z", "I_2y", "I_2z", "I_3y", "I_3z"))
    assert (p.r, p.d1, p.a2, p.a3, p.d6, p.l) == (0.15, 0.1, 0.2, 0.2, 0.06, 0.23)
    assert cm.Parameters.names()[:3] == ("g", "m_w", "m_b")


@pytest.mark.parametrize(
    "field,value",
    [
        ("m1", 0.0),
        ("m_b", -1.0),
        ("r", 0.0),
        ("g", -9.81),
        ("I_2y", -0.1),
        ("l", -0.2),
        ("a2", math.nan),
        ("m3", math.inf),
        ("d1", "0.1"),
        ("m2", None),
        ("a3", True),
    ],
)
def test_invalid_field_names_the_field(field, value):
    with pytest.raises(ValueError, match=f"Parameters.{field}"):
        cm.Parameters(**{field: value})


def test_zero_inertia_allowed():
    assert cm.Parameters(I_1z=0.0).I_1z == 0.0


def test_toml_round_trip(tmp_path):
    p = cm.Parameters(m3=0.75, a2=0.25)
    path = tmp_path / "p.toml"
    p.to_toml(path)
    assert cm.Parameters.from_toml(path) == p


def test_toml_partial_top_level(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("m1 = 0.4\n")
    assert cm.Parameters.from_toml(path) == cm.Parameters(m1=0.4)


@pytest.mark.parametrize(
    "text,match",
    [
        ("m1 = [1, 2", "malformed TOML"),
        ("mass = 1.0", "unknown parameter"),
        ("m1 = -0.3", "Parameters.m1"),
        ("m1 = 'heavy'", "Parameters.m1"),
    ],
)
def test_bad_toml(tmp_path, text, match):
    path = tmp_path / "p.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        cm.Parameters.from_toml(path)


def test_missing_toml_file(tmp_path):
    with pytest.raises(ValueError, match="cannot read"):
        cm.Parameters.from_toml(tmp_path / "absent.toml")


_positive = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=50, deadline=None)
@given(m1=_positive, a2=_positive, I_2y=st.floats(min_value=0.0, max_value=1e3), g=_positive)
def test_toml_round_trip_is_exact_for_any_valid_parameters(tmp_path_factory, m1, a2, I_2y, g):
    p = cm.Parameters(m1=m1, a2=a2, I_2y=I_2y, g=g)
    path = tmp_path_factory.mktemp("toml") / "p.toml"
    p.to_toml(path)
    assert cm.Parameters.from_toml(path) == p
