"""``casadi-manip identify``: inertial parameters of a URDF robot from a recording (CSV).

Reads ``t``, ``q_<joint>``, optionally ``qd_<joint>``, and ``tau_<joint>`` columns (the
names of the URDF's joints; other columns are ignored, so the CSV of
``SimulationResult.to_csv`` works as is; joints not recorded must be locked with
``--lock``), splits it at its gaps and makes each segment uniform
(:func:`casadi_manip.analysis.identification.uniform_segments`: jittered timestamps are
resampled, ``--dt``, ``--max-gap``), filters and differentiates with a zero-phase
Savitzky-Golay filter, estimates the base parameters by weighted least squares, fits a
physically consistent parameter vector, and writes ``identified.toml`` (a ``--params``
file), ``identified.urdf``, ``base_parameters.toml`` and ``report.md`` into ``--out`` (all
or nothing: the folder is replaced as a whole when the run succeeds, so what it held before
is gone).  The names of the user's files reach them as data: TOML through ``tomli_w``,
Markdown escaped (:func:`_md`).

``--friction`` (or ``--joint-model``) identifies each joint's friction, offset and armature
with the bodies (:data:`FRICTIONS`); ``identified.urdf`` then carries the viscous and Coulomb
coefficients in ``<dynamics damping friction>`` and ``identified.toml`` a ``[joints.<name>]``
table per joint.  ``--validate OTHER.csv`` measures the identified and the prior model's
torque prediction on another recording (``report.md``, ``validation_torques.png``,
``validation_residuals.png`` and ``validation.pdf``).
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import tomli_w

from ..analysis.identification import FRICTION_DOMINATED, GAP_FACTOR, MAX_FILTER_ORDER
from ..codegen.encode import markdown_text, printable
from .args import (
    check_out,
    finite_float,
    input_file,
    integer,
    load_model,
    nonnegative_float,
    positive_float,
    positive_int,
    robot_parent,
)

__all__ = ["FRICTIONS", "add_parser", "read_recording", "run"]

#: The values of ``--friction`` and the joint model (:data:`casadi_manip.model.tree.JOINT_MODELS`)
#: each identifies: ``none`` the bodies alone (and the armature with ``--joint-model armature``),
#: ``viscous`` ``fv qd`` and the armature, ``coulomb-viscous`` ``fv qd + fc tanh(qd / eps) + f0``
#: and the armature, ``sigmoid`` ``fc tanh(qd / eps) + f0`` and the armature (the Stribeck-free
#: sigmoid of Gaz et al. 2019, no viscous term; ``eps = --coulomb-eps``, a constant of the robot).
FRICTIONS = {"none": None, "viscous": "viscous", "coulomb-viscous": "coulomb-viscous", "sigmoid": "sigmoid"}


_DESCRIPTION = (
    "Identify the inertial parameters of a robot (--robot FILE.urdf) from a recording: a CSV with a header "
    "row and the columns t, q_<joint> and tau_<joint> (optionally qd_<joint>), named after the URDF's "
    "joints; other columns are ignored (the CSV of SimulationResult.to_csv works as is). Joints the "
    "recording lacks must be locked at the value they held (--lock JOINT=VALUE). Time must increase "
    "strictly; jittered steps are fine: the positions are then resampled onto a uniform grid (--dt, default "
    "the median step) by a cubic spline for the filter, and a step longer than --max-gap (default 10 "
    "median steps) splits the recording into segments, never interpolated across. q (and qd, when given) "
    "are filtered and differentiated with a Savitzky-Golay filter: a least-squares polynomial of --order "
    "over a symmetric window of --window samples, its derivatives giving qd and qdd; zero phase by "
    "construction; the window//2 samples at each end of each segment are dropped. The torques are used "
    "unfiltered, at their recorded times. The last --holdout of the samples is held out to measure the "
    "torque-prediction error. Writes identified.toml ([parameters] named as robot.parameter_names, for "
    "--params), identified.urdf, base_parameters.toml (the base parameters and their standard deviations) "
    "and report.md into --out, all or nothing (the folder is replaced as a whole: what "
    "it held is gone). The --robot's parameters (or "
    "--params) are the prior: what the data cannot identify keeps its value. --friction identifies each "
    "joint's friction, torque offset and armature with them; --validate OTHER.csv predicts another "
    "recording's torques with the identified and the prior model."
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
        "--dt",
        type=positive_float("--dt"),
        default=None,
        metavar="SECONDS",
        help="step of the uniform grid a jittered recording is resampled onto for the filter (default: the "
        "median step; a recording whose steps are all equal is used as it is)",
    )
    c.add_argument(
        "--max-gap",
        type=positive_float("--max-gap"),
        default=None,
        metavar="SECONDS",
        help=f"a step longer than this splits the recording into segments, each filtered on its own and never "
        f"interpolated across (default: {GAP_FACTOR:g} times the median step)",
    )
    c.add_argument(
        "--regularization",
        type=positive_float("--regularization"),
        default=1e-3,
        help="weight of the divergence to the prior in the physically consistent fit",
    )
    c.add_argument(
        "--friction",
        choices=tuple(FRICTIONS),
        default=None,
        help="identify each joint's friction, torque offset and armature with the inertial parameters: none, "
        "viscous (fv qd), coulomb-viscous (fv qd + fc tanh(qd/eps) + f0) or sigmoid (fc tanh(qd/eps) + f0, "
        "no viscous term), each with the armature; eps is --coulomb-eps (default: as --joint-model, none)",
    )
    c.add_argument(
        "--min-speed",
        type=nonnegative_float("--min-speed"),
        default=0.0,
        metavar="SPEED",
        help="leave out of the fit, the held-out error and the validation the samples where a joint moves "
        "slower than SPEED [rad/s or m/s]: stiction is in no friction model",
    )
    c.add_argument(
        "--validate",
        metavar="OTHER.csv",
        type=input_file("--validate"),
        default=None,
        help="another recording, of the --data format: the identified and the prior model's torque "
        "predictions of it, per joint RMS and relative RMS errors in report.md, and validation_torques.png, "
        "validation_residuals.png and validation.pdf (default: none)",
    )
    c.set_defaults(func=run)


# ============================================================================ input
def mimic_couplings(robot) -> dict[str, tuple[str, float, float]]:
    """``{mimic joint: (its master, k, c)}`` of ``robot`` (``q = k q_master + c``), for
    :func:`read_recording`."""
    return {
        j.name: (robot.joints[j.mimic.joint].name, j.mimic.multiplier, j.mimic.offset)
        for j in getattr(robot, "joints", ())
        if getattr(j, "mimic", None) is not None
    }


#: How far [rad or m] a recorded mimic joint may stray from ``k q_master + c``.
MIMIC_RANGE = 1e-2


def read_recording(path: str | Path, joint_names, locked=None, mimics=None, ignored=()) -> tuple:
    """``(t, q, qd or None, tau)`` of a CSV recording for the joints ``joint_names``.

    The file is UTF-8 text, with or without a byte-order mark.  ``ValueError`` naming the
    file and the problem: unreadable, no header, missing columns (all named), a joint of
    the robot not recorded (:func:`~casadi_manip.analysis.identification.match_joints`:
    lock it), the columns of another robot's joints, the positions of a locked joint that
    do not hold its value (:func:`~casadi_manip.analysis.identification.check_locked`),
    non-numeric or non-finite cells (the column and the row).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    joint_names : sequence of str
        The robot's joints, in order: the columns ``q_<joint>`` and ``tau_<joint>``.
    locked : mapping of str to float, optional
        The joints locked (``--lock``), with their values: the recording may lack them.
    mimics : mapping of str to (str, float, float), optional
        The robot's mimic joints (:func:`mimic_couplings`): a recording may have their
        columns.  Their positions must follow their master's (``q = k q_master + c`` within
        :data:`MIMIC_RANGE`, else ``ValueError``), and a mimic joint's torque acts on its
        master's coordinate: ``tau_<master>`` becomes ``tau_master + k tau_mimic``, the
        generalized force on the coordinate (``S^T tau``).
    ignored : sequence of str
        Joints whose columns are not read, whether the recording has them or not (a wheeled
        base's pose).
    """
    from ..analysis.identification import check_locked, match_joints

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
    joints, locked = list(joint_names), dict(locked or {})
    in_data = [n[2:] for n in names if n.startswith("q_") and not n.startswith("q_ref_")]
    # a joint with a torque column but no position column is recorded, its q_ column missing
    recorded = in_data + [j for j in joints if j not in in_data and f"tau_{j}" in names]
    recorded = [j for j in recorded if j not in ignored]
    mimics = dict(mimics or {})
    # a mimic joint of a locked master is locked with it, at k value + c
    locked.update(
        {j: k * locked[m] + c for j, (m, k, c) in mimics.items() if m in locked and j not in locked}
    )
    coupled = {j: m for j, m in mimics.items() if j in recorded and j not in locked and m[0] in joints}
    held = match_joints([j for j in recorded if j not in coupled], joints, locked, f"the recording {path}")
    required = ["t", *(f"q_{j}" for j in joints), *(f"tau_{j}" for j in joints)]
    missing = [c for c in required if c not in names]
    if missing:
        raise ValueError(f"the recording {path} lacks the column(s) {missing}")
    try:
        table = np.loadtxt(path, delimiter=",", skiprows=header_lines, ndmin=2, encoding="utf-8-sig")
    except ValueError as exc:
        raise ValueError(f"cannot read the recording {path}: {exc}") from None
    if table.size and table.shape[1] != len(names):
        raise ValueError(
            f"the recording {path} has {table.shape[1]} values per row and {len(names)} column names"
        )
    has_qd = all(f"qd_{j}" in names for j in joints)
    following = [f"{x}_{j}" for j in coupled for x in ("q", "tau") if f"{x}_{j}" in names]
    used = required + ([f"qd_{j}" for j in joints] if has_qd else []) + [f"q_{j}" for j in held] + following
    for col in used:
        values = table[:, names.index(col)] if table.size else np.zeros(0)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ValueError(
                f"the recording {path}: column {col}, data row {bad[0] + 1}, is "
                f"{values[bad[0]]} ({bad.size} non-finite value(s) in that column)"
            )
    for j in held:
        values = table[:, names.index(f"q_{j}")] if table.size else np.zeros(0)
        check_locked(j, values, locked[j], f"the recording {path}")

    def cols(prefix: str) -> np.ndarray:
        return (
            np.column_stack([table[:, names.index(f"{prefix}_{j}")] for j in joints])
            if table.size
            else np.zeros((0, len(joints)))
        )

    t = table[:, names.index("t")] if table.size else np.zeros(0)
    q, tau = cols("q"), cols("tau")
    for j, (master, k, c) in coupled.items():
        m = joints.index(master)
        if f"q_{j}" in names and table.size:
            stray = np.abs(table[:, names.index(f"q_{j}")] - (k * q[:, m] + c))
            if stray.max() > MIMIC_RANGE:
                row = int(np.argmax(stray))
                raise ValueError(
                    f"the recording {path}: joint {j!r} mimics {master!r} (q = {k:g} q_{master} + {c:g}), but "
                    f"data row {row + 1} has it {stray[row]:.3g} away from that (at most {MIMIC_RANGE:g}): the "
                    "columns are not of this robot, or the coupling is not its URDF's"
                )
        if f"tau_{j}" in names and table.size:
            tau[:, m] = tau[:, m] + k * table[:, names.index(f"tau_{j}")]
    return t, q, cols("qd") if has_qd else None, tau


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# =========================================================================== output
def _toml(robot, p: np.ndarray, which: str) -> str:
    """identified.toml, a ``--params`` file written by ``tomli_w`` (the names are the user's,
    quoted and escaped as TOML keys, never spliced into the text): ``[parameters]``, the
    bodies' parameters; with a joint model also ``[joint_model]`` (its name and, with Coulomb
    friction, ``coulomb_eps``) and a ``[joints.<name>]`` table per coordinate joint of its
    ``viscous``, ``coulomb``, ``offset`` and ``armature``
    (:func:`casadi_manip.model.parameters.write_joint_tables`)."""
    from ..model.parameters import write_joint_tables
    from ..model.tree import JOINT_MODELS

    n = robot.n_body_params
    bodies = zip(robot.parameter_names[:n], p[:n], strict=True)
    text = tomli_w.dumps({"parameters": {name: float(v) for name, v in bodies}})
    if robot.joint_model is not None:
        model: dict = {"name": robot.joint_model}
        if "fc" in JOINT_MODELS[robot.joint_model]:
            model["coulomb_eps"] = robot.coulomb_eps
        text += (
            "\n" + tomli_w.dumps({"joint_model": model}) + "\n" + write_joint_tables(robot.joint_tables(p))
        )
    return (
        f"# Parameters identified by casadi-manip identify ({which} estimate).\n"
        "# Read back with robot.parameters_from_toml(path) or --params (with a [joint_model]: of a robot\n"
        "# built with that joint model and coulomb_eps, --joint-model and --coulomb-eps).\n" + text
    )


def _identified_robot(robot, p: np.ndarray):
    """The robot of ``p`` for identified.urdf: ``robot.with_parameters(p)``, and, with a joint
    model, the damping, Coulomb friction and offset the model lacks written as 0 (the
    identified model has none: the URDF's nominal values were not fitted)."""
    from ..model.robot import Robot
    from ..model.tree import JOINT_MODELS

    identified = robot.with_parameters(p)
    if robot.joint_model is None:
        return identified
    fields = {"fv": "damping", "fc": "friction", "f0": "torque_offset"}
    absent = {field: 0.0 for term, field in fields.items() if term not in JOINT_MODELS[robot.joint_model]}
    if not absent:
        return identified
    joints = tuple(dataclasses.replace(j, **absent) for j in identified.joints)
    return Robot(
        identified.name,
        joints,
        identified.bodies,
        identified.tools,
        identified.gravity,
        identified.base,
        max_joints=len(joints),
        joint_model=robot.joint_model,
        coulomb_eps=robot.coulomb_eps,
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


def _report(robot, args, result, t: np.ndarray, has_qd: bool, validation=None) -> str:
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
        *_base_lines(robot),
        f"- prior: {prior} (what the data cannot identify keeps its value)",
        f"- joint model: {_joint_model_text(robot)}",
        f"- data: {_md(args.data)}, {t.size} samples, t = {t[0]:.6g} .. {t[-1]:.6g} s",
        *(f"- {line}" for line in result.recording.describe()),
        *(f"- locked: {_md(j)} = {v:g}" for j, v in (getattr(args, "lock", None) or [])),
        (
            f"- fit on {result.n_fit} samples, {result.n_holdout} held out (the last {args.holdout:g} of the "
            "record)"
        ),
        *(
            [
                (
                    f"- left out of the fit and the held-out error: {result.n_slow} samples where a joint moved "
                    f"slower than {result.min_speed:g} rad/s or m/s (--min-speed)"
                )
            ]
            if result.min_speed > 0
            else []
        ),
        "",
        *(["## Warnings", "", *(f"- {_md(w)}" for w in result.warnings), ""] if result.warnings else []),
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
    out += _joint_section(robot, result, joints)
    out += ["", "## Held-out torque prediction", ""]
    if result.holdout_rms is None:
        out.append("No samples held out (--holdout 0, or none moving at --min-speed).")
    else:
        out += [
            f"RMS error over the {result.n_holdout} held-out samples"
            + (" (those where every joint moves at --min-speed or faster)." if result.min_speed > 0 else "."),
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
            + (
                " identified.urdf carries each joint's viscous friction as <dynamics damping> and its Coulomb "
                "friction as <dynamics friction> (as Pinocchio and MuJoCo read them), the armature and the offset "
                "in <casadi_manip:armature> and <casadi_manip:offset>, the terms the joint model lacks as 0; "
                "identified.toml a [joints.<name>] table per joint."
                if robot.joint_model is not None
                else ""
            )
        ),
        "",
    ]
    if validation is not None:
        out += _validation_section(robot, args, validation, joints)
    return "\n".join(out)


def _base_lines(model) -> list[str]:
    """report.md's line on a wheeled base (none for a robot)."""
    from ..model.reduced import ReducedModel

    if not isinstance(model, ReducedModel):
        return []
    wheeled = model.wheeled
    wheels = ", ".join(_md(w) for w in wheeled.base.wheels)
    return [
        (
            f"- base: {type(wheeled.base).__name__} on the wheels {wheels}; fitted on its reduced dynamics in the "
            "coordinates of the joints above (their rates are the pseudo-velocities), with the generalized forces "
            "Br tau of the recorded wheel and arm torques; the base's pose is not used (on a level floor the "
            "dynamics do not depend on it)"
        )
    ]


def _joint_model_text(robot) -> str:
    """The joint model of ``robot`` in words, for report.md."""
    if robot.joint_model is None:
        return (
            "none (the armature a constant of the URDF; its damping and friction carried, not modelled or "
            "identified)"
        )
    from ..model.tree import JOINT_MODELS

    terms = {"fv": "fv qd", "fc": "fc tanh(qd / eps)", "f0": "f0", "Ia": "Ia qdd"}
    model = JOINT_MODELS[robot.joint_model]
    eps = f", eps = {robot.coulomb_eps:g} rad/s or m/s" if "fc" in model else ""
    return f"{robot.joint_model}: tau = ID_rigid + {' + '.join(terms[t] for t in model)} per joint{eps}"


def _joint_section(robot, result, joints) -> list[str]:
    """report.md's section on the joint model: the identified values per joint, the
    parameters that are not identifiable apart, and which joints are friction-dominated."""
    from ..analysis.identification import FRICTION_DOMINATED

    if robot.joint_model is None:
        return []
    n, base = robot.n_body_params, result.base
    identified, prior = robot.joint_tables(result.p), robot.joint_tables()
    keys = list(identified[robot.joint_names[0]])
    out = [
        "",
        "## Joint friction, offsets and armature",
        "",
        (
            f"Identified with the bodies ({_joint_model_text(robot)}); fv, fc and Ia bounded to >= 0 in the "
            "physically consistent fit. The values written (the prior's in parentheses):"
        ),
        "",
        "| joint | " + " | ".join(keys) + " |",
        "|---|" + "---:|" * len(keys),
    ]
    for name, j in zip(robot.joint_names, joints, strict=True):
        cells = [f"{identified[name][k]:.5g} ({prior[name][k]:.4g})" for k in keys]
        out.append(f"| {j} | " + " | ".join(cells) + " |")
    apart, chart = [], []
    for i in range(n, robot.n_params):
        if i in base.independent:
            continue
        if i in robot.chart_joint_parameters:
            chart.append(_md(robot.parameter_names[i]))
            continue
        column = np.flatnonzero(base.K[:, i])
        where = ", ".join(base.names[k] for k in column) or "no base parameter (no effect on the torques)"
        apart.append(f"- {_md(robot.parameter_names[i])}: in {where}; kept at the prior's value")
    if chart:
        out += [
            "",
            (
                "Kept at the prior's values, not fitted: the joint model's terms on the base's pose joints (the "
                "chart of its root joint: coordinates, not driven joints), " + ", ".join(chart) + "."
            ),
        ]
    if apart:
        out += [
            "",
            (
                "Not identifiable on their own (regrouped with a body's inertia: the first joint turns its body about "
                "a fixed axis, so its armature and that inertia act as one):"
            ),
            "",
            *apart,
        ]
    dominated = result.friction_dominated
    if dominated is not None:
        out += [
            "",
            (
                f"A joint is friction-dominated when its friction torque RMS (fv qd + fc tanh(qd / eps), offsets "
                f"not counted, over the fitting samples) is at least {FRICTION_DOMINATED:g} of its measured torque "
                "RMS: its torques then say more about the friction than about the bodies."
            ),
            "",
            "| joint | friction torque RMS | measured torque RMS | share | friction-dominated |",
            "|---|---:|---:|---:|---|",
        ]
        rows = zip(joints, result.friction_rms, result.fit_torque_rms, dominated, strict=True)
        for j, f, m, d in rows:
            share = f / m if m > 0 else float("inf")
            out.append(f"| {j} | {f:.4g} | {m:.4g} | {share:.3g} | {'yes' if d else 'no'} |")
    return out


def _validation_section(robot, args, validation, joints) -> list[str]:
    """report.md's section on the prediction of the ``--validate`` recording."""
    rec = validation.recording
    rms, rel = validation.rms, validation.relative_rms
    out = [
        "",
        f"## Validation on {_md(args.validate)}",
        "",
        (
            f"{rec.t.size} samples filtered as the fit's ({rec.filter.describe()}); the errors over the "
            f"{int(np.sum(rec.moving))} of them"
            + (
                f" where every joint moves at {rec.min_speed:g} rad/s or m/s or faster (--min-speed)"
                if rec.min_speed > 0
                else ""
            )
            + ". Relative: the RMS error over the RMS measured torque."
        ),
        "",
        "| joint | RMS torque | identified: RMS error | relative | prior: RMS error | relative |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    rows = zip(
        joints,
        validation.torque_rms,
        rms["identified"],
        rel["identified"],
        rms["prior"],
        rel["prior"],
        strict=True,
    )
    out += [f"| {j} | {s:.4g} | {a:.4g} | {ra:.3%} | {b:.4g} | {rb:.3%} |" for j, s, a, ra, b, rb in rows]
    out += [
        "",
        (
            "Figures: validation_torques.png (measured and predicted torques, one panel per joint), "
            "validation_residuals.png (histograms of measured minus predicted, one panel per joint), both in "
            "validation.pdf."
        ),
        "",
    ]
    return out


# ========================================================================== figures
#: The figures ``--validate`` writes (each also a page of validation.pdf).
VALIDATION_FIGURES = ("validation_torques.png", "validation_residuals.png")
#: The line of each model in the validation figures: colour (Okabe-Ito) and dashes.
_MODEL_LINES = {"identified": {"color": "#0072B2"}, "prior": {"color": "#D55E00", "linestyle": (0, (4, 2))}}


def _unit(joint) -> str:
    return "N" if joint.kind == "prismatic" else "N m"


def validation_figures(robot, validation, title: str):
    """The two figures of ``--validate``, in the report's style (:mod:`casadi_manip.report.style`):
    the measured and predicted torques against time, and the histograms of measured minus
    predicted over the moving samples, each with one panel per joint.

    Parameters
    ----------
    robot : Robot
    validation : Validation
        Of :func:`casadi_manip.analysis.identification.validate`, with the models
        ``identified`` and ``prior``.
    title : str
        What the recording is (its file), for the figures' titles.

    Returns
    -------
    list of Figure
        In the order of :data:`VALIDATION_FIGURES`.
    """
    import matplotlib as mpl

    from ..report import style

    rec, n = validation.recording, robot.n_dof
    with mpl.rc_context(style.RC):
        torques = style.new_figure(7.0, 1.1 + 1.9 * n)
        residuals = style.new_figure(7.0, 1.1 + 1.9 * n)
        for fig, what in ((torques, "measured and predicted torques"), (residuals, "torque residuals")):
            style.title(fig, f"{what}: {style.plain(title)}")
        axes_t = torques.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
        axes_r = residuals.subplots(n, 1, squeeze=False)[:, 0]
        for i, joint in enumerate(robot.coordinate_joints):
            unit, name = _unit(joint), style.plain(joint.name)
            ax = axes_t[i]
            ax.plot(rec.t, rec.tau[:, i], color="black", linewidth=0.8, label="measured", zorder=3)
            for model, line in _MODEL_LINES.items():
                ax.plot(rec.t, validation.predicted[model][:, i], linewidth=1.2, label=model, **line)
            ax.set_title(name)
            ax.set_ylabel(f"torque [{unit}]")
            ax = axes_r[i]
            m = rec.moving
            for model, line in _MODEL_LINES.items():
                error = rec.tau[m, i] - validation.predicted[model][m, i]
                ax.hist(error, bins=50, histtype="step", linewidth=1.4, color=line["color"], label=model)
            ax.set_title(name)
            ax.set_xlabel(f"measured - predicted [{unit}]")
            ax.set_ylabel("samples")
        axes_t[-1].set_xlabel("t [s]")
        axes_t[0].legend(loc="upper right", ncols=3)
        axes_r[0].legend(loc="upper right")
        for fig in (torques, residuals):
            fig.canvas.draw()
    return [torques, residuals]


def _write_validation_figures(folder: Path, robot, validation, title: str) -> None:
    """Write :func:`validation_figures` as PNGs into ``folder`` and all of them into
    ``folder/validation.pdf``, one page each."""
    import matplotlib as mpl

    from ..report import figure_book, style

    figures = validation_figures(robot, validation, title)
    with mpl.rc_context(style.RC), figure_book(folder / "validation.pdf") as pdf:
        for name, fig in zip(VALIDATION_FIGURES, figures, strict=True):
            style.write_png(fig, folder / name)
            pdf.savefig(fig)


# ============================================================================== run
def _joint_model_option(args) -> None:
    """Set ``args.joint_model`` from ``--friction`` (:data:`FRICTIONS`), or refuse a
    ``--joint-model`` that contradicts it."""
    friction = getattr(args, "friction", None)
    if friction is None:
        return
    given = getattr(args, "joint_model", None)
    wanted = FRICTIONS[friction]
    if given in (None, "none") or given == wanted or (wanted is None and given == "armature"):
        args.joint_model = given if wanted is None else wanted
        return
    raise ValueError(
        f"--friction {friction} contradicts --joint-model {given}: give one of them (--friction {friction} is "
        f"--joint-model {wanted or 'none'})"
    )


def _read(args, path, model) -> tuple:
    """:func:`read_recording` of ``path`` for ``model``: its joints, the ``--lock`` values and
    its mimic couplings.  For a wheeled robot's reduced model: the columns of every wheel and
    arm joint (the base's pose ignored), returned as the reduced model's coordinates (the
    independent wheels' and the arm's positions) and generalized forces ``Br tau``."""
    from ..model.reduced import ReducedModel

    reduced = isinstance(model, ReducedModel)
    robot = model.robot if reduced else model
    joints = model.actuated_names if reduced else robot.joint_names
    ignored = model.wheeled.base.base if reduced else ()
    t, q, qd, tau = read_recording(
        path, joints, dict(getattr(args, "lock", None) or ()), mimic_couplings(robot), ignored
    )
    if not reduced:
        return t, q, qd, tau
    index = [joints.index(j) for j in model.joint_names]
    return t, q[:, index], None if qd is None else qd[:, index], model.generalized_forces(tau)


def _validation_recording(args, model):
    """The ``--validate`` recording read and filtered as the fit's, before any work; its
    errors name the option."""
    from ..analysis.identification import filter_recording

    try:
        tv, qv, qdv, tauv = _read(args, args.validate, model)
        return filter_recording(
            model,
            tv,
            qv,
            tauv,
            qdv,
            window=args.window,
            order=args.order,
            max_gap=args.max_gap,
            min_speed=args.min_speed,
        )
    except ValueError as exc:
        raise ValueError(f"--validate: {exc}") from None


def run(args) -> int:
    from .._output import output_folder
    from ..analysis.identification import identify, validate
    from ..model.reduced import ReducedModel
    from ..model.robot import Robot
    from ..model.wheeled import WheeledRobot

    if not getattr(args, "robot", None):
        raise ValueError("identify needs --robot FILE.urdf: the robot whose parameters are identified")
    if not 0 <= args.holdout < 1:  # finite already (its type); the range checked here
        raise ValueError(f"--holdout must be a fraction in [0, 1), got {args.holdout}")
    if args.dt is not None and args.max_gap is not None and args.max_gap < args.dt:
        raise ValueError(f"--max-gap ({args.max_gap:g} s) must be at least --dt ({args.dt:g} s)")
    _joint_model_option(args)
    out = check_out(args, args.data, *([args.validate] if args.validate else []))
    loaded = load_model(args)
    # on a wheeled base the fit runs on the reduced model; the files are of the robot
    model = loaded.reduced if isinstance(loaded, WheeledRobot) else loaded
    robot = model.robot if isinstance(model, ReducedModel) else model
    if not isinstance(robot, Robot):
        raise ValueError("identify needs a rigid-body --robot")
    t, q, qd, tau = _read(args, args.data, model)
    held_out = None if args.validate is None else _validation_recording(args, model)
    # identify checks the recording and the options before any work, and refuses a non-finite
    # result (NumericalError) or a failed physically consistent fit (SolverError): nothing is
    # written then, and the command exits with status 2 or 1.
    try:
        result = identify(
            model,
            t,
            q,
            tau,
            qd,
            window=args.window,
            order=args.order,
            holdout=args.holdout,
            regularization=args.regularization,
            progress=True,
            dt=args.dt,
            max_gap=args.max_gap,
            min_speed=args.min_speed,
        )
    except ValueError as exc:  # the library names its argument min_speed; the option is --min-speed
        if not str(exc).startswith("min_speed: "):
            raise
        raise ValueError(f"--min-speed: {str(exc).removeprefix('min_speed: ')}") from None
    base = result.base
    validation = None
    if held_out is not None:
        validation = validate(model, held_out, {"identified": result.p, "prior": robot.inertial_parameters()})
    toml = _toml(robot, result.p, result.chosen)
    base_toml = _base_toml(result)
    urdf = _identified_robot(robot, result.p).to_urdf()
    report = _report(model, args, result, t, qd is not None, validation)
    with output_folder(out, "--out") as tmp:
        (tmp / "identified.toml").write_text(toml, encoding="utf-8")
        (tmp / "base_parameters.toml").write_text(base_toml, encoding="utf-8")
        (tmp / "identified.urdf").write_text(urdf, encoding="utf-8")
        (tmp / "report.md").write_text(report, encoding="utf-8")
        if validation is not None:
            _write_validation_figures(tmp, model, validation, Path(args.validate).name)
    for line in result.recording.describe():
        print(line)
    print(
        f"identified {base.rank} base parameters of {_verbatim(robot.name)} from "
        f"{result.n_fit + result.n_holdout} of {t.size} samples ({result.filter.describe()})"
    )
    if result.holdout_rms is not None:
        print(
            f"held-out RMS torque error per joint: {_vector(result.holdout_rms)} (RMS torque "
            f"{_vector(result.torque_rms)})"
        )
    if result.friction_dominated is not None:
        share = result.friction_rms / np.where(result.fit_torque_rms > 0, result.fit_torque_rms, np.inf)
        dominated = [
            _verbatim(j) for j, d in zip(model.joint_names, result.friction_dominated, strict=True) if d
        ]
        print(
            f"friction torque RMS over measured torque RMS per joint: {_vector(share)}; friction-dominated "
            f"(at least {FRICTION_DOMINATED:g}): {', '.join(dominated) or 'none'}"
        )
    if validation is not None:
        for model in ("identified", "prior"):
            relative = ", ".join(f"{r:.3%}" for r in validation.relative_rms[model])
            print(
                f"validation on {_verbatim(args.validate)}, {model} model: RMS torque error per joint "
                f"{_vector(validation.rms[model])} (relative {relative})"
            )
    figures = (
        ", validation_torques.png, validation_residuals.png, validation.pdf" if validation is not None else ""
    )
    print(
        f"wrote identified.toml, identified.urdf ({result.chosen} estimate), base_parameters.toml, "
        f"report.md{figures} to {_verbatim(args.out)}"
    )
    return 0
