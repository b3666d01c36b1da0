"""``SimulationResult.plot()`` and ``PointToPointResult.plot()`` (report/plots.py, gh-19): the panels
promised, the results' own arrays in the drawn lines, the limits where the robot has them, joints=
and the refusals before anything is drawn."""

import dataclasses

import numpy as np
import pytest
from matplotlib.figure import Figure

import casadi_manip as cm
from casadi_manip.control import make_controller
from casadi_manip.optimal.point_to_point import PointToPointResult
from casadi_manip.report import plots, style
from casadi_manip.simulate import simulate
from casadi_manip.simulate.result import SimulationResult
from casadi_manip.simulate.signals import home_reference

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EFFORT = 5.0  # N m, joint1's effort limit (joint2 has none)
VELOCITY = 3.0  # rad/s, joint1's velocity limit (joint2 has none)


@pytest.fixture(scope="module")
def arm():
    """A planar 2-link arm whose first joint has effort and velocity limits, the second none."""
    rows = [{"a": 0.5, "alpha": 0.0, "d": 0.0}, {"a": 0.4, "alpha": 0.0, "d": 0.0}]
    dh = cm.Robot.from_dh(rows, masses=[1.0, 1.0])
    joints = [dataclasses.replace(dh.joints[0], effort=EFFORT, velocity=VELOCITY), dh.joints[1]]
    return cm.Robot(dh.name, joints, dh.bodies, dh.tool, dh.gravity)


@pytest.fixture(scope="module")
def run(arm):
    """0.2 s of feedback linearization from 0.05 rad off the reference: a visible error."""
    ref = home_reference(arm)
    ctrl = make_controller("feedback_linearization", arm)
    return simulate(arm, ctrl, ref, q0=ref(0.0)[0] + np.array([0.05, -0.03]), t_final=0.2, dt=0.01)


@pytest.fixture(scope="module")
def move(arm):
    """A move of 4 intervals with distinct numbers in every array (no solve needed)."""
    t = np.linspace(0.0, 0.4, 5)
    q = np.column_stack([np.linspace(0.0, 0.3, 5), np.linspace(0.1, -0.2, 5) ** 2])
    qd = np.column_stack([np.sin(7 * t), np.cos(5 * t)])
    tau = np.array([[4.0, -1.0], [1.5, 0.5], [-2.0, 2.5], [-4.0, -3.0]])
    return PointToPointResult(
        success=True,
        status="Solve_Succeeded",
        objective="min_time",
        cost=0.4,
        torque_limit=np.array([4.0, 6.0]),
        max_abs_torque=4.0,
        solve_time_s=0.1,
        T=0.4,
        t=t,
        q=q,
        qd=qd,
        tau=tau,
        q_start=q[0],
        q_goal=q[-1] + np.array([0.01, -0.02]),
        joint_names=arm.joint_names,
    )


def synthetic(n: int, names=()) -> SimulationResult:
    """A run of ``n`` joints on 11 samples, each signal different."""
    t = np.linspace(0.0, 1.0, 11)
    wave = np.sin(np.outer(t, np.arange(1, n + 1)))
    zeros6 = np.zeros((t.size, 6))
    return SimulationResult(
        t, wave, 2 * wave, 3 * wave, 4 * wave, zeros6, zeros6, 0.5 * wave, wave, wave,
        np.zeros((t.size, 3)), np.zeros((t.size, 3)), controller="impedance", joint_names=names,
    )  # fmt: skip


def signal(ax, label: str):
    """The one line of ``ax`` labelled ``label``."""
    (line,) = [line for line in ax.get_lines() if line.get_label() == label]
    return line


def limit_levels(ax) -> list[float]:
    """The levels of the dashed limit lines of ``ax``, sorted."""
    lines = [line for line in ax.get_lines() if line.get_linestyle() == "--" and line.get_color() == "0.35"]
    return sorted(float(v) for line in lines for v in set(np.asarray(line.get_ydata(), dtype=float)))


def grid(fig: Figure, columns: int = 3) -> np.ndarray:
    """The figure's panels as rows x columns."""
    return np.array(fig.axes).reshape(-1, columns)


# ---------------------------------------------------------------- simulation
def test_the_simulation_figure_draws_the_results_own_arrays(arm, run):
    fig = run.plot(arm)
    assert isinstance(fig, Figure)
    rows = grid(fig)
    assert rows.shape == (2, 3)
    assert [ax.get_title() for ax in rows[0]] == ["joint position", "tracking error q − q_d", "torque"]
    label = style.words(run.controller)
    assert label == "feedback linearization"
    for i, (ax_q, ax_e, ax_tau) in enumerate(rows):
        for ax, label_, values in (
            (ax_q, label, run.q[:, i]),
            (ax_q, style.DESIRED, run.q_ref[:, i]),
            (ax_e, label, run.q[:, i] - run.q_ref[:, i]),
            (ax_tau, label, run.tau[:, i]),
        ):
            line = signal(ax, label_)
            np.testing.assert_array_equal(line.get_xdata(), run.t)
            np.testing.assert_array_equal(line.get_ydata(), values)
        assert signal(ax_q, label).get_color() == style.line_style("feedback_linearization")["color"]
        assert ax_q.get_ylabel() == f"{arm.joint_names[i]} [rad]" and ax_tau.get_ylabel().endswith("[N m]")
    assert np.abs(run.joint_error).max() > 0.01  # the error panels show something


def test_the_torque_limits_sit_at_the_robots_finite_effort_limits(arm, run):
    rows = grid(run.plot(arm))
    assert limit_levels(rows[0, 2]) == [-EFFORT, EFFORT]
    assert limit_levels(rows[1, 2]) == []  # joint2: no effort limit, no line
    assert all(limit_levels(ax) == [] for ax in rows[:, :2].ravel())
    # without the robot the limits are unknown: none drawn
    assert all(limit_levels(ax) == [] for ax in run.plot().axes)


def test_joints_picks_the_rows_by_name_or_index_in_the_order_given(arm, run):
    rows = grid(run.plot(arm, joints="joint2"))
    assert rows.shape == (1, 3)
    np.testing.assert_array_equal(signal(rows[0, 0], "feedback linearization").get_ydata(), run.q[:, 1])
    assert limit_levels(rows[0, 2]) == []
    rows = grid(run.plot(arm, joints=[1, "joint1"]))
    assert [ax.get_ylabel() for ax in rows[:, 0]] == ["joint2 [rad]", "joint1 [rad]"]
    np.testing.assert_array_equal(signal(rows[1, 2], "feedback linearization").get_ydata(), run.tau[:, 0])
    assert limit_levels(rows[1, 2]) == [-EFFORT, EFFORT]
    assert len(run.plot(arm, joints=np.int64(0)).axes) == 3


def test_by_default_at_most_seven_joints_and_the_title_says_which():
    result = synthetic(9)
    fig = result.plot()
    rows = grid(fig)
    assert rows.shape == (plots.DEFAULT_JOINTS, 3) == (7, 3)
    assert [ax.get_ylabel() for ax in rows[:, 0]] == [f"th{i} [rad or m]" for i in range(7)]
    assert "joints 0, 1, 2, 3, 4, 5, 6 of 9" in fig._suptitle.get_text().replace("\n", " ")
    assert grid(result.plot(joints=range(9))).shape == (9, 3)
    assert "of 9" not in result.plot(joints=range(9))._suptitle.get_text()
    assert grid(synthetic(3).plot()).shape == (3, 3)


def test_names_from_files_are_shown_as_written(tmp_path):
    """A ``$`` in a joint name is text, not the start of mathtext (which fails when drawn)."""
    fig = synthetic(2, names=("price$", "a$b$c")).plot(path=tmp_path / "names.png")
    assert [ax.get_ylabel() for ax in grid(fig)[:, 0]] == [r"price\$ [rad or m]", r"a\$b\$c [rad or m]"]
    assert (tmp_path / "names.png").read_bytes().startswith(PNG_SIGNATURE)


def test_path_writes_the_png_whole(arm, run, tmp_path):
    out = tmp_path / "run.png"
    out.write_bytes(b"old")
    fig = run.plot(arm, path=out)
    assert isinstance(fig, Figure) and out.read_bytes().startswith(PNG_SIGNATURE)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.png"]  # no temporary left
    run.plot(arm, path=str(out))
    assert out.read_bytes().startswith(PNG_SIGNATURE)


@pytest.fixture
def nothing_drawn(monkeypatch):
    """Fail the test if a figure is made: a refusal must come before any drawing."""

    def boom(*args, **kwargs):
        raise AssertionError("a figure was made before the input was checked")

    monkeypatch.setattr(style, "new_figure", boom)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"joints": "elbow"}, r"joints: no joint is named 'elbow'"),
        ({"joints": 2}, r"joints: index 2 is out of range for 2 joints"),
        ({"joints": [0, -1]}, r"joints: index -1 is out of range"),
        ({"joints": ["joint1", 0]}, r"joints: joint 'joint1' is given twice"),
        ({"joints": []}, r"joints must pick at least one joint"),
        ({"joints": [True]}, r"joints must hold joint names or indices"),
        ({"joints": 1.0}, r"joints must be a joint name, an index or a sequence"),
        ({"path": 3}, r"path must be a file path"),
        ({"path": ""}, r"path must name a file"),
        ({"path": "a\0b.png"}, r"path must not contain a NUL character"),
    ],
)
def test_bad_arguments_are_refused_before_drawing(arm, run, move, nothing_drawn, kwargs, message):
    for result in (run, move):
        with pytest.raises(ValueError, match=message):
            result.plot(arm, **kwargs)


def test_unwritable_paths_are_refused_before_drawing(arm, run, move, tmp_path, nothing_drawn):
    for result in (run, move):
        with pytest.raises(ValueError, match=r"path .*missing.*: its folder .* does not exist"):
            result.plot(arm, path=tmp_path / "missing" / "run.png")
        with pytest.raises(ValueError, match=r"path .* is a folder, not a file"):
            result.plot(arm, path=tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_a_robot_with_other_joints_is_refused(run, move, nothing_drawn):
    three = cm.Robot.from_dh([{"a": 0.3, "alpha": 0.0, "d": 0.0}] * 3, masses=[1.0] * 3)
    for result in (run, move):
        with pytest.raises(ValueError, match=r"robot: its joints .* are not the joints of the"):
            result.plot(three)
        with pytest.raises(ValueError, match=r"robot must be"):
            result.plot("ur5")


# --------------------------------------------------------------------- a move
def test_the_move_figure_draws_q_qd_and_tau_against_their_limits(arm, move):
    fig = move.plot(arm)
    rows = grid(fig)
    assert rows.shape == (2, 3)
    assert [ax.get_title() for ax in rows[0]] == ["joint position", "joint rate", "torque"]
    for i, (ax_q, ax_qd, ax_tau) in enumerate(rows):
        for ax, values in ((ax_q, move.q[:, i]), (ax_qd, move.qd[:, i])):
            line = signal(ax, "min time")
            np.testing.assert_array_equal(line.get_xdata(), move.t)
            np.testing.assert_array_equal(line.get_ydata(), values)
        step = signal(ax_tau, "min time")  # constant on [t_k, t_k+1): the last value held to T
        assert step.get_drawstyle() == "steps-post"
        np.testing.assert_array_equal(step.get_xdata(), move.t)
        np.testing.assert_array_equal(step.get_ydata(), np.append(move.tau[:, i], move.tau[-1, i]))
        goal = signal(ax_q, "goal")
        assert (goal.get_xdata()[0], goal.get_ydata()[0]) == (move.t[-1], move.q_goal[i])
        assert limit_levels(ax_tau) == [-move.torque_limit[i], move.torque_limit[i]]
        assert ax_qd.get_ylabel() == f"{arm.joint_names[i]} [rad/s]"
    assert limit_levels(rows[0, 1]) == [-VELOCITY, VELOCITY]
    assert limit_levels(rows[1, 1]) == []  # joint2: no velocity limit
    assert limit_levels(grid(move.plot())[0, 1]) == []  # no robot, no velocity limits
    assert grid(move.plot(joints="joint2")).shape == (1, 3)
