"""An independent check of the friction identification (issue 20): MuJoCo makes the recordings.

MuJoCo simulates the double pendulum of ``tests/data/robots/double_pendulum.urdf`` (the
URDF that ``to_urdf`` writes of it, no geometry so no contacts) with ``dof_damping``,
``dof_frictionloss`` and ``dof_armature`` set (:data:`TRUE`), RK4 at 0.2 ms, driven by the
rigid model's inverse dynamics along an exciting trajectory plus a PD on it (so the friction
and the armature are the model error the PD fights).  The recordings pick the simulation's
samples at steps drawn uniformly from 0.8 to 8.8 ms (seeded), with position noise 1e-6 rad
and torque noise 1e-3 N m: one of 8 s to identify on, one of 4 s along another exciting
trajectory, held out.  Nothing of casadi-manip's simulator is used.

MuJoCo's friction loss is a constraint: while a joint slides it is ``frictionloss *
sign(qd)``, at rest anything up to it (stiction), which no smooth ``fc tanh(qd / eps)``
describes.  The trajectories pass through zero speed a few times per period (1 to 2 % of the
samples below 0.1 rad/s); there the constraint and ``tanh`` differ by up to the friction
itself, 30 to 50 times the noise.  ``--min-speed 0.2`` leaves the samples where a joint moves
slower than 0.2 rad/s (20 eps) out of the fit and of the errors (measured: without it the
noise-free residual is 4.7e-3 and 2.8e-3 N m, with it 1.9e-4 and 1e-4).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import casadi_manip as cm

mujoco = pytest.importorskip("mujoco")

PENDULUM = Path(__file__).resolve().parents[1] / "data" / "robots" / "double_pendulum.urdf"
#: MuJoCo's joint parameters per joint: damping [N m s/rad], friction loss [N m], armature [kg m^2].
TRUE = {"damping": (0.08, 0.04), "frictionloss": (0.05, 0.03), "armature": (2e-3, 1e-3)}
DT = 2e-4
TORQUE_NOISE, POSITION_NOISE = 1e-3, 1e-6
MIN_SPEED = 0.2


def _true_robot():
    """The pendulum with the joint model at :data:`TRUE` (no offsets)."""
    robot = cm.Robot.from_urdf(PENDULUM, joint_model="coulomb-viscous")
    p = robot.inertial_parameters()
    p[20:] = [
        v
        for j in zip(TRUE["damping"], TRUE["frictionloss"], (0.0, 0.0), TRUE["armature"], strict=True)
        for v in j
    ]
    return robot.with_parameters(p)


def _simulate(robot, trajectory, t_final: float, seed: int) -> dict[str, np.ndarray]:
    """MuJoCo's run of ``robot`` (the true one) along ``trajectory`` (a FourierTrajectory), sampled
    at jittered steps with noise: the columns of a recording, by name."""
    model = mujoco.MjModel.from_xml_string(robot.to_urdf())
    np.testing.assert_array_equal(model.dof_damping, TRUE["damping"])
    np.testing.assert_array_equal(model.dof_frictionloss, TRUE["frictionloss"])
    model.dof_armature[:] = TRUE["armature"]  # MuJoCo does not read <casadi_manip:armature>
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = DT
    rigid = cm.Robot.from_urdf(PENDULUM)
    n = round(t_final / DT)
    t = np.arange(n) * DT
    q_ref, qd_ref, qdd_ref = trajectory.evaluate(t)
    feedforward = np.array(
        rigid.functions["inverse_dynamics"].map(n)(
            q_ref.T,
            qd_ref.T,
            qdd_ref.T,
            np.zeros((6, n)),
            np.tile(rigid.inertial_parameters()[:, None], (1, n)),
        )
    ).T
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q_ref[0], qd_ref[0]
    q, tau = np.zeros((n, 2)), np.zeros((n, 2))
    kp, kd = np.array([20.0, 10.0]), np.array([2.0, 1.0])
    for k in range(n):
        q[k] = data.qpos
        tau[k] = feedforward[k] + kp * (q_ref[k] - data.qpos) + kd * (qd_ref[k] - data.qvel)
        data.qfrc_applied[:] = tau[k]
        mujoco.mj_step(model, data)
    rng = np.random.default_rng(seed)
    pick = np.concatenate([[0], np.cumsum(rng.integers(4, 45, size=n // 4))])
    pick = pick[pick < n]
    q = q[pick] + rng.normal(0.0, POSITION_NOISE, (pick.size, 2))
    tau = tau[pick] + rng.normal(0.0, TORQUE_NOISE, (pick.size, 2))
    columns = {"t": t[pick]}
    columns.update({f"q_joint{i + 1}": q[:, i] for i in range(2)})
    columns.update({f"tau_joint{i + 1}": tau[:, i] for i in range(2)})
    return columns


def _write_csv(path: Path, columns: dict[str, np.ndarray]) -> Path:
    np.savetxt(
        path,
        np.column_stack(list(columns.values())),
        delimiter=",",
        header=",".join(columns),
        comments="",
        fmt="%.17g",
    )
    return path


def make_recordings(folder: Path) -> tuple[Path, Path]:
    """``(fit.csv, heldout.csv)`` in ``folder``: MuJoCo's runs along two exciting trajectories."""
    from casadi_manip.analysis.excitation import exciting_trajectory

    rigid = cm.Robot.from_urdf(PENDULUM)
    robot = _true_robot()
    fit = exciting_trajectory(rigid, harmonics=3, period=4.0, seed=0).trajectory
    other = exciting_trajectory(rigid, harmonics=3, period=4.0, seed=1).trajectory
    return (
        _write_csv(folder / "fit.csv", _simulate(robot, fit, 8.0, 1)),
        _write_csv(folder / "heldout.csv", _simulate(robot, other, 4.0, 2)),
    )


# ============================================================================ fixtures
@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    return make_recordings(tmp_path_factory.mktemp("mujoco"))


@pytest.fixture(scope="module")
def identified(recordings, tmp_path_factory):
    """``casadi-manip identify --friction coulomb-viscous --min-speed 0.2 --validate heldout.csv``
    on the MuJoCo recording: the output folder and what the command printed."""
    import contextlib
    import io

    from casadi_manip.cli import main

    fit, heldout = recordings
    out = tmp_path_factory.mktemp("identified") / "out"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(
            [
                "identify",
                "--robot",
                str(PENDULUM),
                "--data",
                str(fit),
                "--friction",
                "coulomb-viscous",
                "--min-speed",
                str(MIN_SPEED),
                "--validate",
                str(heldout),
                "--out",
                str(out),
            ]
        )
    assert status == 0
    return out, printed.getvalue()


def _identified_p(out: Path):
    """The coulomb-viscous pendulum and the ``p`` of ``out/identified.toml``."""
    robot = cm.Robot.from_urdf(PENDULUM, joint_model="coulomb-viscous")
    return robot, robot.parameters_from_toml(out / "identified.toml")


# ====================================================================== recovery
def test_identify_recovers_mujocos_damping_frictionloss_and_armature(identified):
    """Each of MuJoCo's ``damping`` and ``frictionloss`` within 1% and 4 standard deviations,
    the second joint's ``armature`` within 3% and 4 standard deviations (measured: 0.02 to 0.34%
    and 1.1%, at most 1 standard deviation); the offsets (MuJoCo has none) within 4 standard
    deviations of 0; every base parameter within 4 standard deviations of MuJoCo's model.

    The first joint's armature is not identifiable apart: joint 1 turns link 1 about a fixed axis,
    so ``Ia_joint1`` and link 1's inertia about that axis act as one, ``beta3 = Ixx_link1 + 0.01
    m_link2 + Ia_joint1``; that sum is what is checked for it."""
    from casadi_manip.analysis.identification import base_parameters
    from casadi_manip.model.parameters import read_toml

    out, _ = identified
    robot, p = _identified_p(out)
    tables = read_toml(out / "identified.toml")["joints"]
    base = base_parameters(robot)
    true = _true_robot().inertial_parameters()
    saved = read_toml(out / "base_parameters.toml")
    beta = np.array(list(saved["base_parameters"].values()))
    std = np.array(list(saved["base_parameters_std"].values()))
    z = (beta - base.K @ true) / std
    print("base parameters, (estimate - MuJoCo's) / std:", np.round(z, 2))
    assert np.all(np.abs(z) <= 4.0)
    lead = {name: i for i, name in enumerate(base.parameter_names[j] for j in base.independent)}
    for i, joint in enumerate(("joint1", "joint2")):
        for key, true_value, rel in (
            ("viscous", TRUE["damping"][i], 0.01),
            ("coulomb", TRUE["frictionloss"][i], 0.01),
            ("armature", TRUE["armature"][i], 0.03),
        ):
            name = f"{ {'viscous': 'fv', 'coulomb': 'fc', 'armature': 'Ia'}[key] }_{joint}"
            if name not in lead:  # Ia_joint1: regrouped into beta3, checked above
                assert name == "Ia_joint1" and base.K[2, robot.parameter_names.index(name)] == 1.0
                continue
            value = tables[joint][key]
            print(f"{name}: {value:.6g} against MuJoCo's {true_value:g} ({value / true_value - 1:+.2%})")
            assert value == pytest.approx(true_value, rel=rel)
            assert abs(value - true_value) <= 4 * std[lead[name]]
        assert abs(tables[joint]["offset"]) <= 4 * std[lead[f"f0_{joint}"]]
    assert base.names[2] == "beta3" and base.expressions()[2] == "Ixx_link1 + 0.01 m_link2 + Ia_joint1"
    np.testing.assert_allclose(p[20:], [v for j in tables.values() for v in j.values()], rtol=0, atol=0)


def test_identified_model_predicts_a_held_out_mujoco_trajectory_to_the_noise(identified):
    """On MuJoCo's run along another exciting trajectory, the identified model's RMS torque error
    is within 15% of the noise (1e-3 N m) on each joint (measured: 1.053e-3 and 1.023e-3, 0.20% and
    0.44% of the torques); the prior (the URDF's bodies, damping 0.05, no Coulomb friction or
    armature) is off by 0.088 and 0.017 N m."""
    out, printed = identified
    report = (out / "report.md").read_text(encoding="utf-8")
    section = report.split("## Validation on ", 1)[1]
    rows = [
        line.split("|")[1:-1]
        for line in section.splitlines()
        if line.startswith("| joint") and "RMS" not in line
    ]
    assert [r[0].strip() for r in rows] == ["joint1", "joint2"]
    identified_rms = np.array([float(r[2]) for r in rows])
    prior_rms = np.array([float(r[4]) for r in rows])
    print("held-out MuJoCo run: identified", identified_rms, "prior", prior_rms)
    assert np.all(identified_rms <= 1.15 * TORQUE_NOISE)
    assert np.all(prior_rms >= 10 * TORQUE_NOISE)
    assert "validation on" in printed and "identified model: RMS torque error per joint" in printed


def test_without_min_speed_stiction_spoils_the_fit(recordings):
    """The same recording identified with every sample (``min_speed=0``): the residuals near zero
    speed, where MuJoCo's friction loss sticks, raise the torque noise estimated to 2.8 to 4.2 times
    the true 1e-3 N m (measured) and move the second joint's armature by a third; with
    ``min_speed=0.2`` the noise is estimated within 5% and the armature within 3%."""
    from casadi_manip.analysis.identification import identify
    from casadi_manip.cli.identify import read_recording

    fit, _ = recordings
    robot = cm.Robot.from_urdf(PENDULUM, joint_model="coulomb-viscous")
    t, q, qd, tau = read_recording(fit, robot.joint_names)
    ia2 = robot.parameter_names.index("Ia_joint2")
    every = identify(robot, t, q, tau, qd)
    moving = identify(robot, t, q, tau, qd, min_speed=MIN_SPEED)
    print("noise estimated, all samples:", every.estimate.sigma, "moving ones:", moving.estimate.sigma)
    print("Ia_joint2, all samples:", every.p[ia2], "moving ones:", moving.p[ia2])
    assert every.n_slow == 0 and moving.n_slow > 0
    assert np.all(every.estimate.sigma >= 2 * TORQUE_NOISE)
    assert abs(every.p[ia2] / TRUE["armature"][1] - 1) >= 0.2
    np.testing.assert_allclose(moving.estimate.sigma, TORQUE_NOISE, rtol=0.05)
    assert moving.p[ia2] == pytest.approx(TRUE["armature"][1], rel=0.03)


# ====================================================================== output files
def _pinocchio_model(urdf_text: str):
    """Pinocchio's model of a URDF with the armature of its ``<casadi_manip:armature>`` set (Pinocchio
    does not read it) and the offsets of ``<casadi_manip:offset>``, read here by hand."""
    import xml.etree.ElementTree as ET

    from casadi_manip.model.urdf import NAMESPACE

    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(urdf_text)
    joints = {j.get("name"): j for j in ET.fromstring(urdf_text).iter("joint")}

    def custom(name: str, tag: str) -> float:
        element = joints[name].find(f"{{{NAMESPACE}}}{tag}")
        return 0.0 if element is None else float(element.get("value"))

    names = list(model.names)[1:]
    model.armature[:] = [custom(n, "armature") for n in names]
    return pin, model, np.array([custom(n, "offset") for n in names])


def _pinocchio_torques(pin, model, offset, q, qd, qdd, sign):
    """``rnea + damping qd + friction sign(qd) + offset`` per sample (``sign``: the smooth or the hard one)."""
    data = model.createData()
    rigid = np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
    return rigid + model.damping * qd + model.friction * sign(qd) + offset


def test_identified_urdf_gives_pinocchio_our_predicted_torques(identified):
    """identified.urdf read by Pinocchio: its ``model.damping`` and ``model.friction`` are the
    identified viscous and Coulomb coefficients of identified.toml, and ``rnea + damping qd +
    friction sign(qd) + offset`` (the armature set from ``<casadi_manip:armature>``) is the torque
    our model of identified.toml predicts, within the smoothing of the sign, ``friction (1 -
    tanh(|qd| / eps))`` (at 1e-12), at speeds from 3 eps on; from 20 eps on (``tanh`` is 1 in
    floating point) to 1e-12."""
    from casadi_manip.analysis.identification import predicted_torques
    from casadi_manip.model.parameters import read_toml

    out, _ = identified
    pin, model, offset = _pinocchio_model((out / "identified.urdf").read_text(encoding="utf-8"))
    tables = read_toml(out / "identified.toml")
    assert tables["joint_model"] == {"name": "coulomb-viscous", "coulomb_eps": 0.01}
    assert list(model.names)[1:] == ["joint1", "joint2"]
    for i, joint in enumerate(("joint1", "joint2")):
        assert set(tables["joints"][joint]) == {"viscous", "coulomb", "offset", "armature"}
        assert model.damping[i] == tables["joints"][joint]["viscous"] > 0
        assert model.friction[i] == tables["joints"][joint]["coulomb"] > 0
        assert offset[i] == tables["joints"][joint]["offset"]
        assert model.armature[i] == tables["joints"][joint]["armature"]
    robot, p = _identified_p(out)
    eps = robot.coulomb_eps
    rng = np.random.default_rng(5)
    for low in (3 * eps, 20 * eps):
        q = rng.uniform(-np.pi, np.pi, (200, 2))
        qd = rng.choice([-1.0, 1.0], (200, 2)) * rng.uniform(low, 2.0, (200, 2))
        qdd = rng.normal(0.0, 3.0, (200, 2))
        ours = predicted_torques(robot, p, q, qd, qdd)
        theirs = _pinocchio_torques(pin, model, offset, q, qd, qdd, np.sign)
        bound = model.friction * (1.0 - np.tanh(np.abs(qd) / eps)) + 1e-12
        print(f"speeds from {low:g}: largest difference {np.abs(ours - theirs).max():.3g}")
        assert np.all(np.abs(ours - theirs) <= bound)


def test_validation_numbers_figures_and_pdf(identified, recordings):
    """The validation's numbers in report.md are a direct computation's: Pinocchio's torques of
    identified.urdf (and of the pendulum's own URDF for the prior: its damping 0.05 is the prior's
    viscous friction) at the held-out recording's filtered samples, the RMS over those where every
    joint moves at 0.2 rad/s or faster (to the 4 digits printed; validate() to 1e-12 of it).  Both
    figures exist as PNGs, have one panel per joint (titled with its name) and are the two pages of
    validation.pdf."""
    from casadi_manip.analysis.identification import filter_recording, validate
    from casadi_manip.cli.identify import VALIDATION_FIGURES, read_recording, validation_figures

    out, _ = identified
    _, heldout = recordings
    robot, p = _identified_p(out)
    t, q, qd, tau = read_recording(heldout, robot.joint_names)
    rec = filter_recording(robot, t, q, tau, qd, min_speed=MIN_SPEED)
    m = rec.moving
    assert 0.9 * m.size <= m.sum() < m.size
    direct = {}
    for name, urdf in (("identified", out / "identified.urdf"), ("prior", PENDULUM)):
        pin, model, offset = _pinocchio_model(urdf.read_text(encoding="utf-8"))
        smooth = _pinocchio_torques(pin, model, offset, rec.q, rec.qd, rec.qdd, lambda v: np.tanh(v / 0.01))
        direct[name] = np.sqrt(np.mean((rec.tau[m] - smooth[m]) ** 2, axis=0))
    validation = validate(robot, rec, {"identified": p, "prior": robot.inertial_parameters()})
    for name, rms in direct.items():
        np.testing.assert_allclose(validation.rms[name], rms, rtol=1e-12)
        np.testing.assert_allclose(validation.relative_rms[name], rms / validation.torque_rms, rtol=1e-12)
    report = (out / "report.md").read_text(encoding="utf-8").split("## Validation on ", 1)[1]
    rows = [
        line.split("|")[1:-1]
        for line in report.splitlines()
        if line.startswith("| joint") and "RMS" not in line
    ]
    for i, row in enumerate(rows):
        assert float(row[1]) == pytest.approx(validation.torque_rms[i], rel=5e-4)
        assert float(row[2]) == pytest.approx(direct["identified"][i], rel=5e-4)
        percent = 100 * direct["identified"][i] / validation.torque_rms[i]
        assert float(row[3].strip().rstrip("%")) == pytest.approx(percent, abs=5e-4)
        assert float(row[4]) == pytest.approx(direct["prior"][i], rel=5e-4)
    for name in VALIDATION_FIGURES:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for fig in validation_figures(robot, validation, "heldout.csv"):
        panels = [ax for ax in fig.axes if ax.has_data()]
        assert len(panels) == len(fig.axes) == robot.n_dof
        assert [ax.get_title() for ax in panels] == list(robot.joint_names)
    pdf = (out / "validation.pdf").read_bytes()
    assert pdf.startswith(b"%PDF") and len(re.findall(rb"/Type\s*/Page\b", pdf)) == len(VALIDATION_FIGURES)
