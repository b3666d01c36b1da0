"""Section 4 as data: which reference, wrench, initial state and controllers each scenario uses."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..model.paper import F_HAT0_EQ66, Q0_EQ62
from ..simulate.signals import eq59_reference, eq60_reference, pulse_eq64

__all__ = ["CLAIMS", "Scenario", "section4_scenarios"]


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One comparison of Section 4.

    ``controllers`` maps each controller name to what its wrench input receives:
    ``None`` (nothing), ``"exact"`` (the true profile) or a constant 6-vector.
    ``q0 = None`` starts on the reference.
    """

    name: str
    description: str
    figures: tuple[int, int, int]
    reference: object
    wrench: object
    q0: np.ndarray | None
    controllers: dict


def section4_scenarios(eq61: str = "offset") -> list[Scenario]:
    """The four scenarios of Section 4 (metrics.json keys), with the Eq. 61 reading given."""
    ref60 = eq60_reference(eq61)
    pulse = pulse_eq64()
    return [
        Scenario("eq59_open_loop", "Eq. 59 through inverse dynamics, then forward dynamics (Figs. 5-6)",
                 (5, 0, 6), eq59_reference(), None, None, {"feedforward": None}),
        Scenario("ff_vs_fl", "Eqs. 60-62, no wrench: feedforward vs feedback linearization (Figs. 7-9)",
                 (7, 8, 9), ref60, None, Q0_EQ62, {"feedforward": None, "feedback_linearization": None}),
        Scenario("fl_vs_impedance", "Eqs. 60-64: feedback linearization vs impedance knowing the wrench "
                 "(Figs. 10-12)", (10, 11, 12), ref60, pulse, Q0_EQ62,
                 {"feedback_linearization": None, "impedance": "exact"}),
        Scenario("impedance_vs_adaptive", "Eqs. 60-66: impedance with the constant guess of Eq. 66 vs the "
                 "adaptive law starting from it (Figs. 13-16)", (13, 14, 15), ref60, pulse, Q0_EQ62,
                 {"impedance": F_HAT0_EQ66, "adaptive": None}),
    ]


#: The paper's three claims: (text, scenario, baseline, controller, claimed improvement).
CLAIMS = [
    ('feedback linearization "289%" better than feedforward', "ff_vs_fl", "feedforward",
     "feedback_linearization", 2.89),
    ('impedance "about 7%" better than feedback linearization', "fl_vs_impedance", "feedback_linearization",
     "impedance", 0.07),
    ('adaptive "8.5%" better than impedance', "impedance_vs_adaptive", "impedance", "adaptive", 0.085),
]
