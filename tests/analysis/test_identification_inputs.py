"""Hostile input, third round (issue 17): identification.

Names from the user's URDF reach identified.toml, base_parameters.toml and report.md as
data; a CSV with a byte-order mark or quoted names is read; a recording that cannot be
identified (no motion, overflowing torques), filter arguments larger than the recording,
masked or complex arrays, a prior that is not a robot and every other bad argument are
refused before any work; non-finite results are never written; and a failed physically
consistent fit raises SolverError.  Every robot here is a small planar 3R arm and
every recording 2 s at 100 Hz, so that each test runs in well under a second.
"""

import html.parser
import math

import markdown
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.analysis import excitation, identification
from casadi_manip.analysis.excitation import FourierTrajectory, exciting_trajectory
from casadi_manip.analysis.identification import (
    SavitzkyGolay,
    base_parameters,
    check_recording,
    estimate,
    identify,
    least_squares,
    physical,
    physically_consistent,
    savgol_coefficients,
    savgol_filter,
)
from casadi_manip.analysis.identification import base as identification_base
from casadi_manip.cli import main
from casadi_manip.cli.identify import read_recording
from casadi_manip.model.parameters import read_toml
from casadi_manip.model.tree import Body, Joint

#: Link names that break TOML and Markdown written by hand: quotes, a backslash, newlines
#: that open a table, brackets, '=', a tab, non-ASCII, emphasis, code, HTML and a table pipe.
HOSTILE_LINKS = ('l"x\\y', 'a"\n[parameters]\n"m_x', "]=[é\t€ 🤖 *_b_* `c` <i>&amp; |")
#: Joint names that are fine in a CSV header but not in Markdown.
HOSTILE_JOINTS = ("j|1*", "j`2<b>", "j_3_ ~$x$")
HOSTILE_ROBOT = 'arm "#1"\n[x]'


def planar_arm(links=("link1", "link2", "link3"), joints=("joint1", "joint2", "joint3"), name="arm"):
    """A planar 3R arm in the vertical plane (axes y, links 0.4 m along x; the default gravity
    -z, which a URDF keeps), physical bodies."""

    def placement(x):
        T = np.eye(4)
        T[0, 3] = x
        return T

    J = [
        Joint(joints[i], "revolute", i - 1, placement(0.0 if i == 0 else 0.4), [0.0, 1.0, 0.0])
        for i in range(3)
    ]
    B = [
        Body(
            links[i], 1.0 + 0.3 * i, np.array([0.2, 0.0, 0.02 * i]), np.diag([0.02, 0.03 + 0.005 * i, 0.025])
        )
        for i in range(3)
    ]
    return cm.Robot(name, J, B)


#: Every joint moves with speed and acceleration: all 9 base parameters of the arm are seen.
TRAJECTORY = FourierTrajectory(
    2.0,
    [0.1, -0.2, 0.3],
    [[0.8, 0.3, 0.2], [0.5, -0.4, 0.3], [-0.6, 0.2, 0.4]],
    [[0.2, -0.5, 0.3], [0.6, 0.2, -0.3], [0.3, 0.4, -0.2]],
)


def recording(robot, n=200, dt=0.01, noise=1e-3, seed=0):
    """``(t, q, tau)``: TRAJECTORY sampled at ``dt``, exact torques plus white noise."""
    t = np.arange(n) * dt
    q, qd, qdd = TRAJECTORY.evaluate(t)
    tau = np.array([robot.inverse_dynamics(*s) for s in zip(q, qd, qdd, strict=False)])
    return t, q, tau + np.random.default_rng(seed).normal(0.0, noise, tau.shape)


def write_csv(path, robot, t, q, tau, prefix=""):
    names = ["t", *(f"q_{j}" for j in robot.joint_names), *(f"tau_{j}" for j in robot.joint_names)]
    rows = "".join(",".join(repr(float(v)) for v in row) + "\n" for row in np.column_stack([t, q, tau]))
    path.write_text(prefix + ",".join(names) + "\n" + rows, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def arm():
    robot = planar_arm()
    return robot, recording(robot), base_parameters(robot)


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    """The arm with hostile link, joint and robot names, as a URDF, its recording as a CSV, and
    ``casadi-manip identify`` run on them."""
    folder = tmp_path_factory.mktemp("hostile")
    robot = planar_arm(HOSTILE_LINKS, HOSTILE_JOINTS, HOSTILE_ROBOT)
    urdf = folder / "arm.urdf"
    urdf.write_text(robot.to_urdf(), encoding="utf-8")
    assert cm.Robot.from_urdf(urdf).parameter_names == robot.parameter_names  # the names survive the URDF
    t, q, tau = recording(robot)
    csv = write_csv(folder / "run.csv", robot, t, q, tau)
    out = folder / "out"
    status = main(["identify", "--robot", str(urdf), "--data", str(csv), "--out", str(out)])
    return robot, urdf, csv, out, status, (t, q, tau)


# ============================================================ TOML and Markdown injection
def test_hostile_names_round_trip_through_identified_toml(hostile, tmp_path):
    """identified.toml holds the one table [parameters] with exactly the robot's parameter
    names (a name holding '\\n[parameters]\\n' adds no key), and reads back with
    parameters_from_toml and --params to the very values identify() finds (bit for bit);
    base_parameters.toml holds beta and its standard deviations, as identify() finds them."""
    robot, urdf, csv, out, status, (t, q, tau) = hostile
    assert status == 0
    toml = out / "identified.toml"
    data = read_toml(toml)
    assert set(data) == {"parameters"}
    assert set(data["parameters"]) == set(robot.parameter_names)
    robot = cm.Robot.from_urdf(urdf)  # its prior, rounded through the URDF, gives what the data cannot see
    result = identify(robot, t, q, tau)
    np.testing.assert_array_equal(robot.parameters_from_toml(toml), result.p)
    base = read_toml(out / "base_parameters.toml")
    assert set(base) == {"base_parameters", "base_parameters_std"}
    np.testing.assert_array_equal(
        [base["base_parameters"][n] for n in result.base.names], result.estimate.beta
    )
    np.testing.assert_array_equal(
        [base["base_parameters_std"][n] for n in result.base.names], result.estimate.std
    )
    again = tmp_path / "again"
    assert (
        main(
            ["identify", "--robot", str(urdf), "--params", str(toml), "--data", str(csv), "--out", str(again)]
        )
        == 0
    )
    assert set(read_toml(again / "identified.toml")["parameters"]) == set(robot.parameter_names)


class _Html(html.parser.HTMLParser):
    """The tags, the headings' text, the table rows (cell texts) and all text of a page."""

    def __init__(self):
        super().__init__()
        self.tags, self.headings, self.rows, self.text = set(), [], [], []
        self._heading = self._row = self._cell = None

    def handle_starttag(self, tag, attrs):
        self.tags.add(tag)
        if tag in ("h1", "h2"):
            self._heading = []
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("h1", "h2"):
            self.headings.append("".join(self._heading))
            self._heading = None
        elif tag == "tr":
            self.rows.append(self._row)
        elif tag in ("td", "th"):
            self._row.append("".join(self._cell))
            self._cell = None

    def handle_data(self, data):
        self.text.append(data)
        for part in (self._heading, self._cell):
            if part is not None:
                part.append(data)


def _visible(name):
    """How report.md shows a name: line breaks and tabs as the escapes \\n and \\t."""
    return name.replace("\n", "\\n").replace("\t", "\\t")


def test_report_shows_hostile_names_as_text(hostile):
    """report.md rendered (Python-Markdown, tables): the headings are exactly the report's own
    (the robot's name stays inside the title), no tag but the report's (no link, emphasis,
    inline code or HTML from a name), every table row has its header's number of cells (a '|'
    in a joint name splits none), and every name is shown as written."""
    _, _, _, out, status, _ = hostile
    assert status == 0
    page = _Html()
    page.feed(
        markdown.markdown(
            (out / "report.md").read_text(encoding="utf-8"), extensions=["tables", "fenced_code"]
        )
    )
    assert page.headings == [
        f"Identification of {_visible(HOSTILE_ROBOT)}",
        "Filter",
        "Base parameters (9 of 30)",
        "Weighted least-squares estimate",
        "Physically consistent estimate",
        "Held-out torque prediction",
        "Written",
    ]
    assert page.tags <= {
        "h1",
        "h2",
        "p",
        "ul",
        "li",
        "table",
        "thead",
        "tbody",
        "tr",
        "th",
        "td",
        "pre",
        "code",
        "strong",
    }
    widths = {3: 0, 4: 0, 5: 0}  # the noise, the comparison and held-out tables, the estimate's
    for row in page.rows:
        assert len(row) in widths, row
        widths[len(row)] += 1
    assert widths == {3: 4, 4: 4 + 10, 5: 10}  # a header and one row per joint or base parameter
    text = "".join(page.text)
    for name in (*HOSTILE_LINKS, *HOSTILE_JOINTS):
        assert _visible(name) in text, name
    cells = {cell for row in page.rows for cell in row}
    assert set(HOSTILE_JOINTS) <= cells  # the joint tables: one joint per row, its name whole


# ============================================================== identify, silent failures
def test_overflowing_torques_raise_numerical_error_and_write_nothing(arm, tmp_path):
    """Torques times 1e300 (finite, but their squares overflow): identify raises
    NumericalError, and the command exits 2 and writes no folder."""
    robot, (t, q, tau), base = arm
    with pytest.raises(cm.NumericalError, match="tau"):
        identify(robot, t, q, tau * 1e300, base=base)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(robot.to_urdf(), encoding="utf-8")
    csv = write_csv(tmp_path / "big.csv", robot, t, q, tau * 1e300)
    out = tmp_path / "out"
    assert main(["identify", "--robot", str(urdf), "--data", str(csv), "--out", str(out)]) == 2
    assert not out.exists()


@pytest.mark.parametrize("rcond", [math.nan, -1.0, 0.0, 1.0, 1e-300, "1e-6", None])
def test_rcond_must_be_a_real_fraction(arm, rcond):
    """rcond NaN, negative, zero, 1 or below the float rounding of the SVD is refused (each
    would let a recording without motion through, with standard deviations of 1e13 to 1e28)."""
    robot, (t, q, tau), base = arm
    with pytest.raises(ValueError, match="rcond"):
        identify(robot, t, q, tau, base=base, rcond=rcond)


def test_a_recording_without_motion_is_refused_at_the_smallest_rcond(arm):
    """The arm held still: refused as too little excitation even at the smallest rcond taken."""
    robot, (t, _, _), base = arm
    still = np.tile([0.3, -0.2, 0.5], (t.size, 1))
    tau = np.array([robot.inverse_dynamics(s, np.zeros(3), np.zeros(3)) for s in still])
    tau = tau + np.random.default_rng(1).normal(0.0, 1e-3, tau.shape)
    with pytest.raises(ValueError, match="too little excitation"):
        identify(robot, t, still, tau, base=base, rcond=identification.MIN_RCOND)


def test_a_prior_with_a_negative_mass_is_refused(arm):
    robot, (t, q, tau), base = arm
    prior = robot.inertial_parameters()
    prior[10] = -1.0  # the mass of link2
    with pytest.raises(ValueError, match="prior.*mass"):
        identify(robot, t, q, tau, base=base, prior=prior)
    est = estimate(robot, q, q, q, tau, base)
    with pytest.raises(ValueError, match="prior.*mass"):
        physically_consistent(robot, est, prior)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"window": 10**9 + 1}, r"window .*1000000001.* longer than the recording \(200 samples\)"),
        ({"order": 10**6}, r"order must be an integer <= 30"),
        ({"window": 11, "order": 10**6}, r"order must be an integer <= 30"),
        ({"window": 201}, r"window .*201.* longer than the recording"),
    ],
)
def test_filter_arguments_are_checked_against_the_recording(arm, options, message):
    """A window longer than the recording, or an order beyond the 30 the filter computes
    accurately, is refused with ValueError (not a MemoryError building the filter)."""
    robot, (t, q, tau), base = arm
    with pytest.raises(ValueError, match=message):
        identify(robot, t, q, tau, base=base, **options)


def test_the_filter_checks_its_memory_up_front():
    """A window of 10^9 samples refused by the memory estimate, naming the window."""
    with pytest.raises(ValueError, match="window=1000000001 .* would need about"):
        savgol_coefficients(10**9 + 1, 4)
    with pytest.raises(ValueError, match="window=1000000001"):
        SavitzkyGolay(10**9 + 1, 4, 0.01)
    with pytest.raises(ValueError, match=r"x has 5 samples, fewer than the filter window \(1000000001\)"):
        savgol_filter(np.zeros(5), 10**9 + 1, 4)


@pytest.mark.parametrize("which", ["t", "q", "tau"])
@pytest.mark.parametrize("kind", ["masked", "complex"])
def test_masked_and_complex_arrays_are_refused(arm, which, kind):
    robot, (t, q, tau), base = arm
    arrays = {"t": t, "q": q, "tau": tau}
    value = arrays[which]
    arrays[which] = (
        np.ma.masked_array(value, mask=np.zeros(value.shape, bool)) if kind == "masked" else value + 0j
    )
    with pytest.raises(ValueError, match=f"{which} must be .*{'masked' if kind == 'masked' else 'complex'}"):
        identify(robot, arrays["t"], arrays["q"], arrays["tau"], base=base)


# ====================================================================== base parameters
@pytest.fixture
def no_work(monkeypatch):
    """Fail the test if a regressor is stacked, random states drawn or IPOPT built."""

    def boom(*args, **kwargs):
        raise AssertionError("work was done: the refusal must come before it")

    monkeypatch.setattr(identification_base, "stacked_regressor", boom)
    monkeypatch.setattr(identification_base, "_random_states", boom)
    monkeypatch.setattr(least_squares, "stacked_regressor", boom)
    monkeypatch.setattr(excitation, "stacked_regressor", boom)
    monkeypatch.setattr(physical.ca, "nlpsol", boom)


def test_base_parameters_refuses_a_billion_samples_up_front(arm, no_work):
    robot = arm[0]
    with pytest.raises(ValueError, match="n_samples must be an integer <= 100000, got 1000000000"):
        base_parameters(robot, n_samples=10**9)


# ========================================================================== the CSV
def test_a_csv_with_a_byte_order_mark_is_read(arm, tmp_path):
    robot, (t, q, tau), _ = arm
    plain = read_recording(write_csv(tmp_path / "plain.csv", robot, t, q, tau), robot.joint_names)
    marked = read_recording(
        write_csv(tmp_path / "bom.csv", robot, t, q, tau, prefix="\ufeff"), robot.joint_names
    )
    for a, b in zip(plain, marked, strict=False):
        if a is None:
            assert b is None
        else:
            np.testing.assert_array_equal(a, b)


def test_a_csv_header_with_quoted_names_is_read(tmp_path):
    """Joint names holding a comma, a quote and a line break, quoted as the csv module
    writes them: the columns are found and the values read."""
    import csv

    robot = planar_arm(joints=("a,b", 'q"1\\', "j\n2"))
    t, q, tau = recording(robot, n=20)
    path = tmp_path / "quoted.csv"
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(
            ["t", *(f"q_{j}" for j in robot.joint_names), *(f"tau_{j}" for j in robot.joint_names)]
        )
        writer.writerows(np.column_stack([t, q, tau]).tolist())
    t2, q2, qd2, tau2 = read_recording(path, robot.joint_names)
    np.testing.assert_array_equal(t2, t)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(tau2, tau)
    assert qd2 is None


# ========================================================================= the solver
def test_a_failed_physically_consistent_fit_raises_solver_error(arm):
    """IPOPT stopped after one iteration: SolverError with IPOPT's status, not a number."""
    robot, (t, q, tau), base = arm
    _, q, tau, _, filt, n_fit, _ = check_recording(robot, t, q, tau, base=base)
    qf, qdf, qddf = filt(q), filt(q, 1), filt(q, 2)
    h = filt.half
    est = estimate(robot, qf[:n_fit], qdf[:n_fit], qddf[:n_fit], tau[h : h + n_fit], base)
    with pytest.raises(cm.SolverError, match="physically consistent") as err:
        physically_consistent(robot, est, prior=robot.inertial_parameters() * 3, max_iter=1)
    assert err.value.status == "Maximum_Iterations_Exceeded" and err.value.solver == "ipopt"
    assert err.value.iteration == 1


# ===================================================== every argument, before any work
@pytest.fixture(scope="module")
def other_base():
    """The base parameters of another robot (a single link)."""
    rows = [{"a": 0.5, "alpha": 0.0, "d": 0.0}]
    return base_parameters(cm.Robot.from_dh(rows, masses=[1.0], gravity=(0.0, -9.81, 0.0)))


@pytest.fixture(scope="module")
def fitted(arm):
    robot, (_, q, tau), base = arm
    return estimate(robot, q, q, q, tau, base)


BAD = [
    # identify and check_recording
    ("identify", {"holdout": 1.0}, "holdout"),
    ("identify", {"holdout": math.nan}, "holdout"),
    ("identify", {"holdout": True}, "holdout"),
    ("identify", {"window": 10}, "window .*odd"),
    ("identify", {"window": 11.0}, "window must be an integer"),
    ("identify", {"order": 1}, "order must be an integer >= 2"),
    ("identify", {"order": 3.5}, "order must be an integer"),
    ("identify", {"regularization": 0.0}, "regularization"),
    ("identify", {"regularization": math.inf}, "regularization"),
    ("identify", {"prior": np.ones(3)}, "prior must have shape"),
    ("identify", {"prior": "x"}, "prior must be"),
    ("identify", {"base": "x"}, "base must be a BaseParameters"),
    ("identify", {"base": "other"}, "base was computed for"),
    ("identify", {"progress": "yes"}, "progress"),
    ("identify", {"t": np.arange(200.0)[::-1]}, "time must increase"),
    ("identify", {"q": np.zeros((200, 2))}, r"q must have shape \(N, 3\)"),
    ("identify", {"tau": [[1, 2, 3]] * 199}, "tau must have 200 rows"),
    ("identify", {"qd": np.full((200, 3), np.nan)}, "qd must be finite"),
    # the weighted least squares
    ("estimate", {"rcond": math.nan}, "rcond"),
    ("estimate", {"base": "other"}, "base was computed for"),
    ("estimate", {"qdd": np.zeros((5, 3))}, "qdd must have 200 rows"),
    # the physically consistent fit
    ("physical", {"est": "x"}, "est must be a Estimate"),
    ("physical", {"regularization": -1.0}, "regularization"),
    ("physical", {"max_iter": 0}, "max_iter"),
    ("physical", {"max_iter": 1.5}, "max_iter"),
    ("physical", {"prior": np.full(30, np.nan)}, "prior must be finite"),
    ("physical", {"progress": 3}, "progress"),
    # base parameters
    ("base", {"n_samples": 0}, "n_samples must be an integer >= 1"),
    ("base", {"n_samples": 2.5}, "n_samples must be an integer"),
    ("base", {"n_samples": True}, "n_samples must be an integer"),
    ("base", {"tol": 0.0}, "tol"),
    ("base", {"tol": math.nan}, "tol"),
    ("base", {"tol": 1.0}, "tol"),
    ("base", {"rng": 3}, "rng must be a Generator"),
    # the filter
    ("savgol", {"window": 11.5}, "window must be an integer"),
    ("savgol", {"order": -1}, "order must be an integer >= 0"),
    ("savgol", {"order": 31}, "order must be an integer <= 30"),
    ("savgol", {"deriv": 5}, "derivative order"),
    ("savgol", {"dt": 0.0}, "dt must be positive"),
    ("savgol", {"dt": math.nan}, "dt must be positive"),
    ("filter", {"x": np.ma.masked_array(np.zeros(20))}, "x must be .*masked"),
    ("filter", {"x": np.zeros(20) + 1j}, "x must be .*complex"),
    ("filter", {"x": np.full(20, np.inf)}, "x must be finite"),
    ("default", {"dt": -1.0}, "dt must be positive"),
    ("default", {"span": 0.0}, "span must be positive"),
    ("default", {"dt": 1e-300}, "would need about"),
    # the exciting trajectory
    ("excite", {"harmonics": 0}, "harmonics must be an integer >= 1"),
    ("excite", {"harmonics": 2.0}, "harmonics must be an integer"),
    ("excite", {"harmonics": 10**6}, "harmonics=1000000, n_samples=8000000 .*would need about"),
    ("excite", {"n_samples": 10**9}, "n_samples=1000000000 .*would need about"),
    ("excite", {"harmonics": 5, "n_samples": 10}, r"n_samples .* at least 2 harmonics \+ 1 = 11"),
    ("excite", {"n_samples": 0}, "n_samples must be an integer >= 1"),
    ("excite", {"period": 0.0}, "period must be positive"),
    ("excite", {"period": math.inf}, "period must be positive"),
    ("excite", {"limit_scale": 0.0}, "limit_scale"),
    ("excite", {"limit_scale": 1.5}, "limit_scale"),
    ("excite", {"limit_scale": math.nan}, "limit_scale"),
    ("excite", {"seed": -1}, "seed must be an integer >= 0"),
    ("excite", {"seed": "x"}, "seed must be an integer"),
    ("excite", {"max_iter": 0}, "max_iter must be an integer >= 1"),
    ("excite", {"position_limits": [[0, 1], [0, np.nan], [0, 1]]}, "position_limits must be finite"),
    ("excite", {"position_limits": [[0, 1], [1, 0], [0, 1]]}, "position_limits.*lower < upper"),
    ("excite", {"position_limits": np.zeros((2, 2))}, r"position_limits must have shape \(3x2\)"),
    ("excite", {"velocity_limits": -1.0}, "velocity_limits must be positive"),
    ("excite", {"velocity_limits": math.inf}, "velocity_limits must be .*finite"),
    ("excite", {"velocity_limits": [1.0, 2.0]}, "velocity_limits must be a number or 3 numbers"),
    ("excite", {"torque_limits": math.nan}, "torque_limits must be"),
    ("excite", {"torque_limits": 0.0}, "torque_limits must be positive"),
    ("excite", {"base": "other"}, "base was computed for"),
    ("excite", {"progress": "x"}, "progress"),
]


@pytest.mark.parametrize(
    ("function", "options", "message"),
    BAD,
    ids=[f"{f}-{next(iter(o))}-{i}" for i, (f, o, _) in enumerate(BAD)],
)
def test_every_argument_is_checked_before_any_work(
    arm, fitted, other_base, no_work, function, options, message
):
    robot, (t, q, tau), base = arm
    options = dict(options)
    if options.get("base") == "other":
        options["base"] = other_base
    calls = {
        "identify": lambda: identify(
            robot,
            options.pop("t", t),
            options.pop("q", q),
            options.pop("tau", tau),
            options.pop("qd", None),
            **{"base": base, **options},
        ),
        "estimate": lambda: estimate(robot, q, q, options.pop("qdd", q), tau, **{"base": base, **options}),
        "physical": lambda: physically_consistent(robot, options.pop("est", fitted), **options),
        "base": lambda: base_parameters(robot, **options),
        "savgol": lambda: savgol_coefficients(
            **{"window": 11, "order": 4, "deriv": 0, "dt": 0.01, **options}
        ),
        "filter": lambda: savgol_filter(options["x"], 11, 4),
        "default": lambda: SavitzkyGolay.default(**{"dt": 0.01, **options}),
        "excite": lambda: exciting_trajectory(robot, **{"base": base, "harmonics": 3, **options}),
    }
    with pytest.raises(ValueError, match=message):
        calls[function]()
