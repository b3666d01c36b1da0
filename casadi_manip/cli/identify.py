"""``casadi-manip identify``: inertial parameters of a URDF robot from a recording (CSV).

Reads ``t``, ``q_<joint>``, optionally ``qd_<joint>``, and ``tau_<joint>`` columns (the
names of the URDF's joints; other columns are ignored, so the CSV of
``SimulationResult.to_csv`` works as is), filters and differentiates with a zero-phase
Savitzky-Golay filter, estimates the base parameters by weighted least squares, fits a
physically consistent parameter vector, and writes ``identified.toml`` (a ``--params``
file), ``identified.urdf``, ``base_parameters.toml`` and ``report.md`` into ``--out`` (all
or nothing: the folder is replaced as a whole when the run succeeds, so what it held before
is gone).  The names of the user's files reach them as data: TOML through ``tomli_w``,
Markdown escaped (:func:`_md`).
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import tomli_w

from ..analysis.identification import MAX_FILTER_ORDER
from ..codegen.encode import markdown_text, printable
from .args import (
    check_out,
    finite_float,
    input_file,
    integer,
    load_robot,
    positive_float,
    positive_int,
    robot_parent,
)

__all__ = ["add_parser", "read_recording", "run"]


_DESCRIPTION = (
    "Identify the inertial parameters of a robot (--robot FILE.urdf) from a recording: a CSV with a header "
    "row and the columns t, q_<joint> and tau_<joint> (optionally qd_<joint>), named after the URDF's "
    "joints; other columns are ignored (the CSV of SimulationResult.to_csv works as is). Time must increase "
    "with a uniform step. q (and qd, when given) are filtered and differentiated with a Savitzky-Golay "
    "filter: a least-squares polynomial of --order over a symmetric window of --window samples, its "
    "derivatives giving qd and qdd; zero phase by construction; the window//2 samples at each end are "
    "dropped. The torques are used unfiltered. The last --holdout of the samples is held out to measure the "
    "torque-prediction error. Writes identified.toml ([parameters] named as robot.parameter_names, for "
    "--params), identified.urdf, base_parameters.toml (the base parameters and their standard deviations) "
    "and report.md into --out, all or nothing (the folder is replaced as a whole: what "
    "it held is gone). The --robot's parameters (or "
    "--params) are the prior: what the data cannot identify keeps its value."
)


def add_parser(sub) -> None:
    c = sub.add_parser(
        "identify",
        parents=[robot_parent()],
        help="identify the inertial parameters of a --robot URDF from a recorded CSV",
        description=_DESCRIPTION,
    )
    c.add_argument(
        "--data", required=True, metavar="FILE.csv", type=input_file("--data"), help="the recording"
    )
    c.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output folder, replaced as a whole when the run succeeds (what it held is gone)",
    )
    c.add_argument(
        "--window",
        type=positive_int("--window"),
        default=None,
        metavar="SAMPLES",
        help="Savitzky-Golay window, an odd number of samples (default: the odd number nearest "
        "0.1 s of samples, at least order + 3: 101 at 1 kHz, a -3 dB cutoff near 16 Hz with "
        "order 4)",
    )
    c.add_argument(
        "--order",
        type=integer("--order", 2, MAX_FILTER_ORDER, "an integer >= 2"),
        default=4,
        help=f"Savitzky-Golay polynomial order, in [2, {MAX_FILTER_ORDER}]",
    )
    c.add_argument(
        "--holdout",
        type=finite_float("--holdout"),
        default=0.25,
        help="fraction of the samples (the last ones) held out for the torque-prediction error, in [0, 1)",
    )
    c.add_argument(
        "--regularization",
        type=positive_float("--regularization"),
        default=1e-3,
        help="weight of the divergence to the prior in the physically consistent fit",
    )
    c.set_defaults(func=run)


# ============================================================================ input
def read_recording(path: str | Path, joint_names) -> tuple:
    """``(t, q, qd or None, tau)`` of a CSV recording for the joints ``joint_names``.

    The file is UTF-8 text, with or without a byte-order mark.  ``ValueError`` naming the
    file and the problem: unreadable, no header, missing columns (all named), the columns
    of another number of joints, non-numeric or non-finite cells (the column and the row).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    joint_names : sequence of str
        The robot's joints, in order: the columns ``q_<joint>`` and ``tau_<joint>``.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"cannot read the recording {path}: not a file")
    try:
        # utf-8-sig: a byte-order mark is not part of the first name; the csv module reads a
        # quoted name that holds a comma, a quote ("") or a line break
        with path.open(encoding="utf-8-sig", newline="") as f:
            reader = csv.reader(f, skipinitialspace=True)
            header = next(reader, [])
            header_lines = reader.line_num
    except OSError as exc:
        raise ValueError(f"cannot read the recording {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ValueError(f"the recording {path} is not UTF-8 text") from None
    except csv.Error as exc:
        raise ValueError(f"cannot read the header row of the recording {path}: {exc}") from None
    names = [h.strip() for h in header]
    if names:
        names[0] = names[0].lstrip("#").strip()  # a header written as a comment ("# t,q_...")
    if not "".join(names) or all(_is_number(n) for n in names):
        raise ValueError(
            f"the recording {path} needs a header row naming its columns (t, q_<joint>, tau_<joint>)"
        )
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"the recording {path} names columns {twice} more than once")
    joints = list(joint_names)
    in_data = [n[2:] for n in names if n.startswith("q_") and not n.startswith("q_ref_")]
    required = ["t", *(f"q_{j}" for j in joints), *(f"tau_{j}" for j in joints)]
    missing = [c for c in required if c not in names]
    if missing:
        extra = [j for j in in_data if j not in joints]
        hint = ""
        if len(in_data) != len(joints) and in_data:
            hint = (
                f"; the recording has the positions of {len(in_data)} joint(s) {in_data}, the robot "
                f"{len(joints)} joint(s) {joints}"
            )
        elif extra:
            hint = f"; the recording's joints {in_data} are not the robot's {joints}"
        raise ValueError(f"the recording {path} lacks the column(s) {missing}{hint}")
    if len(in_data) != len(joints):
        raise ValueError(
            f"wrong joint count: the recording {path} has the positions of {len(in_data)} "
            f"joints {in_data}, the robot has {len(joints)} {joints}"
        )
    try:
        table = np.loadtxt(path, delimiter=",", skiprows=header_lines, ndmin=2, encoding="utf-8-sig")
    except ValueError as exc:
        raise ValueError(f"cannot read the recording {path}: {exc}") from None
    if table.size and table.shape[1] != len(names):
        raise ValueError(
            f"the recording {path} has {table.shape[1]} values per row and {len(names)} column names"
        )
    has_qd = all(f"qd_{j}" in names for j in joints)
    used = required + ([f"qd_{j}" for j in joints] if has_qd else [])
    for col in used:
        values = table[:, names.index(col)] if table.size else np.zeros(0)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ValueError(
                f"the recording {path}: column {col}, data row {bad[0] + 1}, is "
                f"{values[bad[0]]} ({bad.size} non-finite value(s) in that column)"
            )

    def cols(prefix: str) -> np.ndarray:
        return (
            np.column_stack([table[:, names.index(f"{prefix}_{j}")] for j in joints])
            if table.size
            else np.zeros((0, len(joints)))
        )

    t = table[:, names.index("t")] if table.size else np.zeros(0)
    return t, cols("q"), cols("qd") if has_qd else None, cols("tau")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# =========================================================================== output
def _toml(robot, p: np.ndarray, which: str) -> str:
    """identified.toml: the one table ``[parameters]`` (a ``--params`` file), written by
    ``tomli_w``: the names are the user's, quoted and escaped as TOML keys, never spliced
    into the text."""
    table = {"parameters": {n: float(v) for n, v in zip(robot.parameter_names, p, strict=False)}}
    return (
        f"# Inertial parameters identified by casadi-manip identify ({which} estimate).\n"
        "# Read back with robot.parameters_from_toml(path) or --params.\n" + tomli_w.dumps(table)
    )


def _base_toml(result) -> str:
    """base_parameters.toml: ``[base_parameters]`` (the estimate) and ``[base_parameters_std]``
    (its standard deviations), keyed ``beta1``, ``beta2``, ... as in report.md."""
    est = result.estimate
    tables = {
        "base_parameters": {n: float(v) for n, v in zip(result.base.names, est.beta, strict=False)},
        "base_parameters_std": {n: float(v) for n, v in zip(result.base.names, est.std, strict=False)},
    }
    return (
        "# The weighted least-squares estimate of the base parameters (see report.md for what each is)\n"
        "# and its standard deviations, by casadi-manip identify.\n" + tomli_w.dumps(tables)
    )


def _md(text) -> str:
    """``text`` as literal Markdown text for a line, a table cell or a heading
    (:func:`casadi_manip.codegen.encode.markdown_text`), line breaks, tabs and other
    unprintable characters shown as their escapes (``\\n``)."""
    return markdown_text(printable(str(text)))


def _verbatim(text) -> str:
    """``text`` for a line of a fenced code block (shown as is): unprintable characters
    (a line break that would end the line, a tab) as their escapes (``\\n``)."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in str(text))


def _renamed(base, rename):
    """``base`` (BaseParameters) with ``rename`` applied to its parameter names."""
    return dataclasses.replace(base, parameter_names=tuple(rename(n) for n in base.parameter_names))


def _vector(values) -> str:
    return ", ".join(f"{v:.4g}" for v in values)


def _report(robot, args, result, t: np.ndarray, has_qd: bool) -> str:
    """report.md; every name from the user's files (robot, joints, links, paths) through
    :func:`_md`, or :func:`_verbatim` inside the code block."""
    est, phys, filt, base = result.estimate, result.physical, result.filter, result.base
    joints = [_md(j) for j in robot.joint_names]
    prior = f"{_md(args.params)}" if args.params else "the URDF inertial data"
    qd_from = "the measured qd smoothed" if has_qd else "first derivative of q"
    qdd_from = "first derivative of qd" if has_qd else "second derivative of q"
    out = [
        f"# Identification of {_md(robot.name)}",
        "",
        (
            f"- robot: {_md(args.robot)} ({robot.n_dof} joints: {', '.join(joints)}; {robot.n_params} standard "
            f"parameters, {base.rank} base parameters)"
        ),
        f"- prior: {prior} (what the data cannot identify keeps its value)",
        f"- data: {_md(args.data)}, {t.size} samples, t = {t[0]:.6g} .. {t[-1]:.6g} s",
        (
            f"- fit on {result.n_fit} samples, {result.n_holdout} held out (the last {args.holdout:g} of the "
            "record)"
        ),
        "",
        "## Filter",
        "",
        f"{filt.describe()}.",
        "",
        f"- q: smoothed; qd: {qd_from}; qdd: {qdd_from} (the fitted polynomial's)",
        "- tau: as measured (unfiltered, so that its noise stays white and the covariance below holds)",
        "",
        f"## Base parameters ({base.rank} of {robot.n_params})",
        "",
        (
            "Found by a QR of the regressor stacked at random states (lead parameters in the order of "
            "the robot's parameter names); beta = K p."
        ),
        "",
        "```",
        _renamed(base, _verbatim).describe(),
        "```",
        "",
        "## Weighted least-squares estimate",
        "",
        (
            "Two-step: ordinary least squares, the torque-noise variance of each joint from its residuals, "
            "then least squares weighted by it (repeated until the variances settle)."
        ),
        "",
        "| joint | noise std [N m or N] | residual RMS |",
        "|---|---:|---:|",
    ]
    out += [
        f"| {j} | {s:.4g} | {r:.4g} |" for j, s, r in zip(joints, est.sigma, est.residual_rms, strict=False)
    ]
    physical = "yes" if result.least_squares_is_physical else "no"
    eigenvalues = ", ".join(
        f"{_md(b.name)} {e:.3g}" for b, e in zip(robot.bodies, phys.min_eigenvalues, strict=False)
    )
    out += [
        "",
        dataclasses.replace(est, base=_renamed(base, _md)).table(),
        "",
        f"- condition number of the base regressor: {est.condition_number:.4g}",
        f"- condition number of the covariance: {est.covariance_condition:.4g}",
        (
            f"- every body physical (positive-definite pseudo-inertia) with the least-squares estimate: "
            f"{physical}"
        ),
        "",
        "## Physically consistent estimate",
        "",
        (
            "Log-Cholesky parameterization of each body's pseudo-inertia (Rucker & Wensing 2022), fitted "
            f"with IPOPT to the estimate in its covariance's metric plus {args.regularization:g} times the "
            "log-det divergence to the prior."
        ),
        "",
        f"- IPOPT: {_md(phys.status)}, {phys.iterations} iterations",
        (
            f"- fit (K p - beta)^T Cov^-1 (K p - beta) = {phys.fit:.4g} (chi-square scale: {base.rank} "
            "degrees of freedom)"
        ),
        f"- smallest pseudo-inertia eigenvalue per body: {eigenvalues}",
        "",
        "| base parameter | least squares | physically consistent | difference / std |",
        "|---|---:|---:|---:|",
    ]
    out += [
        f"| {n} | {b:.6g} | {c:.6g} | {(c - b) / s:.3g} |"
        for n, b, c, s in zip(base.names, est.beta, phys.beta, est.std, strict=False)
    ]
    out += ["", "## Held-out torque prediction", ""]
    if result.holdout_rms is None:
        out.append("No samples held out (--holdout 0).")
    else:
        out += [
            f"RMS error over the {result.n_holdout} held-out samples.",
            "",
            "| joint | least squares | physically consistent | RMS torque |",
            "|---|---:|---:|---:|",
        ]
        rows = zip(joints, result.holdout_rms, result.holdout_rms_physical, result.torque_rms, strict=False)
        out += [f"| {j} | {a:.4g} | {b:.4g} | {c:.4g} |" for j, a, b, c in rows]
    reason = (
        "every body of the least-squares estimate is physical"
        if result.least_squares_is_physical
        else "the least-squares estimate is not physical at every body"
    )
    out += [
        "",
        "## Written",
        "",
        (
            f"identified.toml and identified.urdf hold the **{result.chosen}** estimate ({reason}); "
            "base_parameters.toml the least-squares estimate of the base parameters and their standard "
            "deviations."
        ),
        "",
    ]
    return "\n".join(out)


# ============================================================================== run
def run(args) -> int:
    from .._output import output_folder
    from ..analysis.identification import identify
    from ..model.robot import Robot

    if not getattr(args, "robot", None):
        raise ValueError("identify needs --robot FILE.urdf: the robot whose parameters are identified")
    if not 0 <= args.holdout < 1:  # finite already (its type); the range checked here
        raise ValueError(f"--holdout must be a fraction in [0, 1), got {args.holdout}")
    out = check_out(args, args.data)
    robot = load_robot(args)
    if not isinstance(robot, Robot):
        raise ValueError("identify needs a rigid-body --robot")
    t, q, qd, tau = read_recording(args.data, robot.joint_names)
    # identify checks the recording and the options before any work, and refuses a non-finite
    # result (NumericalError) or a failed physically consistent fit (SolverError): nothing is
    # written then, and the command exits with status 2 or 1.
    result = identify(
        robot,
        t,
        q,
        tau,
        qd,
        window=args.window,
        order=args.order,
        holdout=args.holdout,
        regularization=args.regularization,
        progress=True,
    )
    base = result.base
    identified = robot.with_parameters(result.p)
    toml = _toml(robot, result.p, result.chosen)
    base_toml = _base_toml(result)
    urdf = identified.to_urdf()
    report = _report(robot, args, result, t, qd is not None)
    with output_folder(out, "--out") as tmp:
        (tmp / "identified.toml").write_text(toml, encoding="utf-8")
        (tmp / "base_parameters.toml").write_text(base_toml, encoding="utf-8")
        (tmp / "identified.urdf").write_text(urdf, encoding="utf-8")
        (tmp / "report.md").write_text(report, encoding="utf-8")
    print(
        f"identified {base.rank} base parameters of {_verbatim(robot.name)} from {t.size} samples "
        f"({result.filter.describe()})"
    )
    if result.holdout_rms is not None:
        print(
            f"held-out RMS torque error per joint: {_vector(result.holdout_rms)} (RMS torque "
            f"{_vector(result.torque_rms)})"
        )
    print(
        f"wrote identified.toml, identified.urdf ({result.chosen} estimate), base_parameters.toml and "
        f"report.md to {_verbatim(args.out)}"
    )
    return 0
