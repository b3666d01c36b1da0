"""casadi-manip: model, analyse, control and deploy rail-guided mobile manipulators with CasADi.

The first robot is the firing manipulator of Tourajizadeh & Afshari; see
``docs/`` for the conventions and ``docs/paper-errata.md`` for every place where
the implementation departs from the printed paper.
"""

from .analysis import (
                       ControllabilityReport,
                       controllability,
                       controllability_matrix,
                       fit_operating_point,
                       linearize,
                       search_readings,
                       state_space,
)
from .model.description import DHLink, RailBase, RobotDescription, paper_robot
from .model.paper import (
                       MobileManipulator,
                       SingularConfigurationError,
                       SingularityWarning,
                       deinterleave,
                       interleave,
)
from .model.parameters import Parameters
from .model.variants import PaperReading

__version__ = "0.1.0"

#: The operating point of Eq. 39 recovered by ``fit_operating_point`` for the
#: ``eq39`` model (docs/paper-errata.md): ``q0``, ``qd0 = 0``, ``u0 = 0``.
EQ39_OPERATING_POINT = {"q0": (0.0, 0.45, 0.45, 0.45), "qd0": (0.0, 0.0, 0.0, 0.0),
                        "u0": (0.0, 0.0, 0.0, 0.0)}

__all__ = [
                       "EQ39_OPERATING_POINT",
                       "ControllabilityReport",
                       "DHLink",
                       "MobileManipulator",
                       "PaperReading",
                       "Parameters",
                       "RailBase",
                       "RobotDescription",
                       "SingularConfigurationError",
                       "SingularityWarning",
                       "controllability",
                       "controllability_matrix",
                       "deinterleave",
                       "fit_operating_point",
                       "interleave",
                       "linearize",
                       "paper_robot",
                       "search_readings",
                       "state_space",
]
