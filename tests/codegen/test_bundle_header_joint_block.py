"""The bundle header describes the joint block of ``p`` of a robot with a joint model (its
entries, units and names), and nothing more for a robot without one."""

from __future__ import annotations

from pathlib import Path

import pytest

import casadi_manip as cm
from casadi_manip.codegen.bundle import _preamble, bundle_closed_loop

PENDULUM = Path(__file__).parents[1] / "data" / "robots" / "double_pendulum.urdf"


@pytest.mark.parametrize(
    ("joint_model", "names"),
    [
        ("coulomb-viscous", "(named fv_<joint>, fc_<joint>, f0_<joint>, Ia_<joint>)."),
        ("armature", "(named Ia_<joint>)."),
        (None, None),
    ],
)
def test_header_describes_the_joint_block(joint_model, names):
    robot, loop = bundle_closed_loop(
        cm.Robot.from_urdf(PENDULUM, joint_model=joint_model), "feedback_linearization"
    )
    header = _preamble(robot, loop)
    assert ("joint block" in header) == (joint_model is not None)
    if joint_model is None:
        assert f"p_controller; {robot.n_params} entries" in header and robot.n_params == 20
        return
    assert f"then the joint block of the joint model '{joint_model}', per coordinate joint" in header
    assert names in header
    assert '"Ia_joint1"' in header and '"Ia_joint2"' in header  # the names, in the parameter order
    if joint_model == "coulomb-viscous":
        assert "fv viscous friction [N m s/rad or N s/m]" in header
        assert "fc Coulomb friction [N m or N] (times tanh(qd / 0.01))" in header
