"""Recover the unprinted operating point of Eq. 39, and the reading of the energies
that reproduces the printed A and B.

Eq. 39 prints A and B but not the operating point ``(x0, u0)``.  Given printed
entries, :func:`fit_operating_point` finds the ``(q0, u0)`` (and optionally ``qd0``)
of one model that reproduces them, by nonlinear least squares with IPOPT
(``casadi.nlpsol``) from several starting points; :func:`search_readings` runs it
over the family of readings of the printed energies (:class:`PaperReading`) and
ranks them.  ``theta0`` is cyclic (the rail position enters no entry of A or B), so
it is reported as 0.
"""

from __future__ import annotations

import dataclasses
import itertools

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_array, as_float, as_int
from .._progress import bar_for, is_enabled
from ..model.dynamics import as_model, interleave
from .robot import MobileManipulator
from .variants import PaperReading

__all__ = [
    "EQ39_OPERATING_POINT",
    "PRINTED_A",
    "PRINTED_B",
    "OperatingPointFit",
    "fit_operating_point",
    "reading_family",
    "search_readings",
]

#: The operating point of Eq. 39 recovered by ``fit_operating_point`` for the
#: ``eq39`` model (docs/paper-errata.md): ``q0``, ``qd0 = 0``, ``u0 = 0``.
EQ39_OPERATING_POINT = {
    "q0": (0.0, 0.45, 0.45, 0.45),
    "qd0": (0.0, 0.0, 0.0, 0.0),
    "u0": (0.0, 0.0, 0.0, 0.0),
}
#: Eq. 39, A as printed (every entry is legible).
PRINTED_A = np.array(
    [
        [0, 1, 0, 0, 0, 0, 0, 0],
        [0, 0, 1.1875, 0, -4.0049, 0, 0.8202, 0],
        [0, 0, 0, 1, 0, 0, 0, 0],
        [0, 0, -1.0638, 0, -1.0770, 0, 0.0833, 0],
        [0, 0, 0, 0, 0, 1, 0, 0],
        [0, 0, 0.3059, 0, -3.8195, 0, -6.6578, 0],
        [0, 0, 0, 0, 0, 0, 0, 1],
        [0, 0, 0.7797, 0, 42.3584, 0, 36.7394, 0],
    ],
    dtype=float,
)

#: Eq. 39, the entries of B that survived the extraction intact, ``{(row, col): value}``
#: (0-based).  Columns 1-2 are shredded; in column 4 the sign of ``55.4458`` and the
#: leading digit of ``06.9782`` are lost (docs/paper-errata.md).
PRINTED_B = {
    (1, 2): 1.1915,
    (3, 2): 0.2669,
    (5, 2): 29.5068,
    (7, 2): -55.4458,
    (1, 3): 3.0368,
    (3, 3): 0.6802,
}


@dataclasses.dataclass(frozen=True)
class OperatingPointFit:
    """The best operating point of one model for the given printed entries.

    ``max_abs_error_A`` is the largest ``|A - A_printed|`` over the entries fitted
    (the printed values carry four decimals, so 5e-5 is exact agreement);
    ``max_abs_error_B`` the same over the given B entries, whether fitted or not.
    """

    model: str
    q0: np.ndarray
    qd0: np.ndarray
    u0: np.ndarray
    A: np.ndarray
    B: np.ndarray
    max_abs_error_A: float
    max_rel_error_A: float
    max_abs_error_B: float
    cost: float

    @property
    def x0(self) -> np.ndarray:
        return interleave(self.q0, self.qd0)

    def as_dict(self) -> dict:
        return {
            "model": self.model,
            "q0": self.q0.tolist(),
            "qd0": self.qd0.tolist(),
            "u0": self.u0.tolist(),
            "max_abs_error_A": self.max_abs_error_A,
            "max_rel_error_A": self.max_rel_error_A,
            "max_abs_error_B": self.max_abs_error_B,
            "cost": self.cost,
        }


def _entries(M: np.ndarray | dict | None, shape: tuple[int, int], name: str) -> dict:
    if M is None:
        return {}
    if isinstance(M, dict):
        out = {}
        for key, v in M.items():
            if not (
                isinstance(key, tuple)
                and len(key) == 2
                and all(isinstance(k, (int, np.integer)) and not isinstance(k, bool) for k in key)
            ):
                raise ValueError(f"{name} keys must be (row, col) integer pairs, got {key!r}")
            i, j = key
            if not (0 <= i < shape[0] and 0 <= j < shape[1]):
                raise ValueError(f"{name} entry ({i}, {j}) is outside shape {shape}")
            out[(int(i), int(j))] = as_float(v, f"{name} entry ({i}, {j})")
        return out
    M = as_array(M, shape, name)
    return {(i, j): float(M[i, j]) for i in range(shape[0]) for j in range(shape[1])}


def fit_operating_point(
    robot: MobileManipulator,
    A: ArrayLike = PRINTED_A,
    B: ArrayLike | None = None,
    *,
    fit_velocity: bool = False,
    n_starts: int = 8,
    seed: int = 0,
    progress=False,
) -> OperatingPointFit:
    """Fit ``(q0, u0)`` so that ``robot``'s linearization reproduces printed entries.

    Parameters
    ----------
    robot : MobileManipulator
    A, B : ndarray or dict, optional
        Printed entries: a full matrix, or ``{(row, col): value}`` for the legible
        ones.  Default: all of the printed A, none of B (B is then a check, see
        ``max_abs_error_B`` with ``B_check``).
    fit_velocity : bool
        Also fit ``qd0``.  Off by default: the velocity columns of the printed A
        vanish, which ``qd0 = 0`` explains (``df/dqd`` is linear in ``qd``).
    n_starts : int
        Starting points (the first at ``q = (0, 0.1, ...), u = 0``, the others drawn
        with ``seed``).
    seed : int
        Seed of the random starting points.
    progress : bool or tqdm
        A progress bar over the starts on stderr (``casadi_manip._progress``): False
        (default) shows nothing, True a bar when stderr is a terminal; a bar passed in is
        advanced by one per start.

    Returns
    -------
    OperatingPointFit
    """
    robot = as_model(robot)
    n = robot.n_dof
    nx = robot.n_state
    a_entries = _entries(A, (nx, nx), "A")
    b_entries = _entries(B, (nx, n), "B")
    if not a_entries and not b_entries:
        raise ValueError("give at least one printed entry of A or B")
    if not isinstance(fit_velocity, (bool, np.bool_)):
        raise ValueError(f"fit_velocity must be True or False, got {fit_velocity!r}")
    as_int(n_starts, "n_starts", minimum=1)
    as_int(seed, "seed", minimum=0)
    is_enabled(progress)
    nq = n - 1
    z = ca.SX.sym("z", nq + (n if fit_velocity else 0) + n)
    q = ca.vertcat(0, z[:nq])
    qd = z[nq : nq + n] if fit_velocity else ca.SX.zeros(n)
    u = z[-n:]
    x = ca.SX.zeros(nx)
    x[0::2], x[1::2] = q, qd
    p0 = robot.inertial_parameters()
    Asym, Bsym = robot.functions["linearization"](x, u, ca.SX.zeros(6), p0)
    # Absolute residuals: the printed entries carry four decimals, so their rounding
    # error is absolute and the same for every entry.
    res = [Asym[i, j] - v for (i, j), v in a_entries.items()]
    res += [Bsym[i, j] - v for (i, j), v in b_entries.items()]
    r = ca.vertcat(*res)
    solver = ca.nlpsol(
        "operating_point_fit",
        "ipopt",
        {"x": z, "f": 0.5 * ca.dot(r, r)},
        {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-14,
            "ipopt.max_iter": 300,
        },
    )
    lbz = -np.inf * np.ones(z.numel())
    ubz = np.inf * np.ones(z.numel())
    lbz[:nq], ubz[:nq] = -np.pi, np.pi
    rng = np.random.default_rng(seed)
    best = None
    with bar_for(progress, n_starts, desc="fit", unit="start") as bar:
        for k in range(n_starts):
            z0 = np.zeros(z.numel())
            z0[:nq] = 0.1 if k == 0 else rng.uniform(-1.5, 1.5, nq)
            sol = solver(x0=z0, lbx=lbz, ubx=ubz)
            cost = float(sol["f"])
            if best is None or cost < best[0]:
                best = (cost, np.array(sol["x"]).ravel())
            bar.update(1)
    cost, zopt = best
    q0 = np.concatenate([[0.0], zopt[:nq]])
    qd0 = zopt[nq : nq + n] if fit_velocity else np.zeros(n)
    u0 = zopt[-n:]
    Af, Bf = (
        np.array(M)
        for M in robot.functions["linearization"](np.column_stack([q0, qd0]).ravel(), u0, np.zeros(6), p0)
    )
    errA = [abs(Af[i, j] - v) for (i, j), v in a_entries.items()]
    relA = [abs(Af[i, j] - v) / abs(v) for (i, j), v in a_entries.items() if v != 0]
    errB = [abs(Bf[i, j] - v) for (i, j), v in (b_entries or PRINTED_B).items()]
    return OperatingPointFit(
        robot.model,
        q0,
        qd0,
        u0,
        Af,
        Bf,
        max(errA, default=0.0),
        max(relA, default=0.0),
        max(errB, default=0.0),
        cost,
    )


def reading_family() -> list[PaperReading]:
    """The readings of Eqs. 22-31 searched: where the link-2 and link-3 kinetic-energy
    points sit (as printed or at mid-point), whether the inertia tensors rotate with
    their links, and 4 or 2 wheels -- 16 readings, the printed one first."""
    return [
        PaperReading(link2_z=z2, link3_a3=a3, inertia_frame=fr, n_wheels=nw)
        for z2, a3, fr, nw in itertools.product((1.0, 0.5), (1.0, 0.5), ("world", "link"), (4, 2))
    ]


def search_readings(
    readings=None, A: ArrayLike = PRINTED_A, B: ArrayLike | None = None, *, progress=False, **fit_options
) -> list[tuple[PaperReading, OperatingPointFit]]:
    """Fit every reading (default :func:`reading_family`); best (lowest cost) first.

    Parameters
    ----------
    readings : iterable of PaperReading, optional
        The readings of the printed energies to fit (default :func:`reading_family`).
    A, B : ndarray or dict, optional
        The printed entries, as in :func:`fit_operating_point`.
    progress : bool or tqdm
        One progress bar over every start of every reading on stderr: False (default) shows
        nothing, True a bar when stderr is a terminal.
    **fit_options
        Passed to :func:`fit_operating_point` (``n_starts``, ``seed``, ``fit_velocity``).

    Returns
    -------
    list of (PaperReading, OperatingPointFit)
        Sorted by the cost of the fit, lowest first.
    """
    is_enabled(progress)
    readings = reading_family() if readings is None else list(readings)
    n_starts = as_int(fit_options.get("n_starts", 8), "n_starts", minimum=1)
    results = []
    with bar_for(progress, len(readings) * n_starts, desc="fit Eq. 39", unit="start") as bar:
        for reading in readings:
            robot = MobileManipulator(reading)
            bar.set_postfix_str(reading.label()[:40], refresh=False)
            results.append((reading, fit_operating_point(robot, A, B, progress=bar, **fit_options)))
    return sorted(results, key=lambda item: item[1].cost)
