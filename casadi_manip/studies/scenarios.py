"""Section 4 as data: which reference, wrench, initial state and controllers each scenario uses,
and the paper's three claims about them."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..paper.scenario import (
    EQ61_ALTERNATIVE,
    EQ61_DEFAULT,
    EQ61_FORMULAS,
    F_HAT0_EQ66,
    Q0_EQ62,
    eq59_reference,
    eq60_reference,
    pulse_eq64,
)

__all__ = [
    "CLAIMS",
    "EQ61_ALTERNATIVE",
    "EQ61_DEFAULT",
    "EQ61_FORMULAS",
    "Claim",
    "Scenario",
    "section4_scenarios",
]


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One comparison of Section 4.

    ``controllers`` maps each controller name to what its wrench input receives:
    ``None`` (nothing), ``"exact"`` (the true profile) or a constant 6-vector.
    ``q0 = None`` starts on the reference. ``eq61`` is the reading of Eq. 61 the reference uses.
    """

    name: str
    description: str
    figures: tuple[int, int, int]
    reference: object
    wrench: object
    q0: np.ndarray | None
    controllers: dict
    eq61: str = EQ61_DEFAULT


def section4_scenarios(eq61: str = EQ61_DEFAULT) -> list[Scenario]:
    """The four scenarios of Section 4 (metrics.json keys), with the Eq. 61 reading given."""
    ref60 = eq60_reference(eq61)
    pulse = pulse_eq64()
    return [
        Scenario(
            "eq59_open_loop",
            "Eq. 59 through inverse dynamics, then forward dynamics (Figs. 5-6)",
            (5, 0, 6),
            eq59_reference(),
            None,
            None,
            {"feedforward": None},
            eq61,
        ),
        Scenario(
            "ff_vs_fl",
            "Eqs. 60-62, no wrench: feedforward vs feedback linearization (Figs. 7-9)",
            (7, 8, 9),
            ref60,
            None,
            Q0_EQ62,
            {"feedforward": None, "feedback_linearization": None},
            eq61,
        ),
        Scenario(
            "fl_vs_impedance",
            "Eqs. 60-64: feedback linearization vs impedance knowing the wrench (Figs. 10-12)",
            (10, 11, 12),
            ref60,
            pulse,
            Q0_EQ62,
            {"feedback_linearization": None, "impedance": "exact"},
            eq61,
        ),
        Scenario(
            "impedance_vs_adaptive",
            "Eqs. 60-66: impedance with the constant guess of Eq. 66 vs the "
            "adaptive law starting from it (Figs. 13-16)",
            (13, 14, 15),
            ref60,
            pulse,
            Q0_EQ62,
            {"impedance": F_HAT0_EQ66, "adaptive": None},
            eq61,
        ),
    ]


@dataclasses.dataclass(frozen=True)
class Claim:
    """One claim of Section 4: controller B (``controller``) is better than the baseline A.

    ``paper_value`` is the paper's figure as a fraction (2.89 for "289 %"), ``quote`` the
    paper's words, ``short`` a label for tables and figures.
    """

    key: str
    text: str
    quote: str
    short: str
    scenario: str
    baseline: str
    controller: str
    paper_value: float


#: The paper's three claims, in its order (Section 4.2 and the conclusion).
CLAIMS = (
    Claim(
        "fl_over_ff",
        'feedback linearization "289%" better than feedforward',
        '"the rest of tracking is performed with good accuracy of about 289%"; "289% better than '
        'feed-forward approach"',
        "FL over feedforward",
        "ff_vs_fl",
        "feedforward",
        "feedback_linearization",
        2.89,
    ),
    Claim(
        "impedance_over_fl",
        'impedance "about 7%" better than feedback linearization',
        '"the improvement of tracking is about 7%"; "can improve the tracking and operation of the robot by '
        'about 7%"',
        "impedance over FL",
        "fl_vs_impedance",
        "feedback_linearization",
        "impedance",
        0.07,
    ),
    Claim(
        "adaptive_over_impedance",
        'adaptive "8.5%" better than impedance',
        '"over 8.5% improvement in accuracy"; "about 8.5% improvement"',
        "adaptive over impedance",
        "impedance_vs_adaptive",
        "impedance",
        "adaptive",
        0.085,
    ),
)
