"""Recordings with the columns of mimic joints (``identify``'s ``read_recording``).

A recording of a gripper or a coupled linkage logs every joint, the mimic ones too.  Their
positions must follow the master's (``q = k q_master + c``) and their torques act on the
master's coordinate: the generalized force is ``S^T tau``, ``tau_master + k tau_mimic``.  The
check: the two-joint robot whose elbow mimics its shoulder (``k = -0.7``, ``c = 0.3``), its
joints' torques computed on the same robot with the elbow free, folded by the reader, equal
the mimic robot's inverse dynamics (1e-10 N m).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from casadi_manip.cli.identify import MIMIC_RANGE, mimic_couplings, read_recording
from casadi_manip.model.robot import Robot
from casadi_manip.model.tree import Body, Tool, transform
from tests.model.test_urdf_mimic import _planar

K, C = -0.7, 0.3


def _write(path, columns: dict) -> None:
    names = list(columns)
    rows = np.column_stack([columns[n] for n in names])
    path.write_text(",".join(names) + "\n" + "\n".join(",".join(f"{v:.17g}" for v in r) for r in rows) + "\n")


@pytest.fixture(scope="module")
def robots():
    coupled = _planar(K, C)
    free = Robot(
        "free",
        tuple(dataclasses.replace(j, mimic=None) for j in coupled.joints),
        coupled.bodies,
        coupled.tool,
        gravity=coupled.gravity,
    )
    return coupled, free


def _recording(free, n=50, stray=0.0):
    rng = np.random.default_rng(2)
    t = np.arange(n) * 1e-3
    q, qd, qdd = (rng.uniform(-1, 1, n) for _ in range(3))
    q_all = np.column_stack([q, K * q + C])
    qd_all, qdd_all = np.column_stack([qd, K * qd]), np.column_stack([qdd, K * qdd])
    tau_all = np.array([free.inverse_dynamics(*x) for x in zip(q_all, qd_all, qdd_all, strict=True)])
    q_all[n // 2, 1] += stray
    columns = {"t": t, "q_shoulder": q_all[:, 0], "q_elbow": q_all[:, 1]}
    columns |= {"tau_shoulder": tau_all[:, 0], "tau_elbow": tau_all[:, 1]}
    return columns, (q, qd, qdd)


def test_mimic_torques_fold_onto_the_master(robots, tmp_path):
    coupled, free = robots
    assert mimic_couplings(coupled) == {"elbow": ("shoulder", K, C)}
    columns, (q, qd, qdd) = _recording(free)
    _write(tmp_path / "r.csv", columns)
    _, q_read, qd_read, tau = read_recording(
        tmp_path / "r.csv", coupled.joint_names, None, mimic_couplings(coupled)
    )
    assert qd_read is None and q_read.shape == (50, 1)
    np.testing.assert_array_equal(q_read[:, 0], q)
    expected = np.array([coupled.inverse_dynamics([a], [b], [c]) for a, b, c in zip(q, qd, qdd, strict=True)])
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-10)
    # the shoulder's torque alone is not the coordinate's: the fold matters
    assert np.abs(columns["tau_shoulder"] - expected[:, 0]).max() > 0.1


def test_a_mimic_column_that_does_not_follow_its_master_is_refused(robots, tmp_path):
    coupled, free = robots
    columns, _ = _recording(free, stray=3 * MIMIC_RANGE)
    _write(tmp_path / "r.csv", columns)
    with pytest.raises(ValueError, match=r"joint 'elbow' mimics 'shoulder' .* data row 26 has it 0\.03 away"):
        read_recording(tmp_path / "r.csv", coupled.joint_names, None, mimic_couplings(coupled))
    # without the couplings the elbow is a joint the robot does not have
    with pytest.raises(ValueError, match=r"\['elbow'\] are not the robot's"):
        read_recording(tmp_path / "r.csv", coupled.joint_names)


def test_the_mimic_of_a_locked_master_is_locked_with_it(tmp_path):
    """Lock the shoulder at 0.5: the elbow is held at k 0.5 + c; a recording of it elsewhere is refused."""
    z = (0.0, 0.0, 1.0)
    base = _planar(K, C)
    wrist = dataclasses.replace(base.joints[1], name="wrist", mimic=None, parent=1)
    # a third, free joint to record, with a point mass at the wrist
    robot = Robot(
        "three",
        (base.joints[0], base.joints[1], dataclasses.replace(wrist, axis=z)),
        (*base.bodies, Body("hand", 0.5, (0.1, 0.0, 0.0))),
        Tool("tip", 2, transform(p=(0.1, 0.0, 0.0))),
        gravity=base.gravity,
    )
    mimics = mimic_couplings(robot)
    n = 20
    columns = {"t": np.arange(n) * 1e-3, "q_wrist": np.linspace(0, 1, n), "tau_wrist": np.ones(n)}
    columns["q_elbow"] = np.full(n, K * 0.5 + C)
    _write(tmp_path / "held.csv", columns)
    _, q, _, tau = read_recording(tmp_path / "held.csv", ["wrist"], {"shoulder": 0.5}, mimics)
    np.testing.assert_array_equal(q[:, 0], columns["q_wrist"])
    np.testing.assert_array_equal(tau[:, 0], columns["tau_wrist"])
    columns["q_elbow"] = np.full(n, K * 0.5 + C + 0.1)
    _write(tmp_path / "moved.csv", columns)
    with pytest.raises(ValueError, match=r"joint 'elbow', locked at -0\.05"):
        read_recording(tmp_path / "moved.csv", ["wrist"], {"shoulder": 0.5}, mimics)
