"""The paper's robot (Tourajizadeh & Afshari): its description (Tables 1 and 2), its printed
kinematics (Eqs. 1-6), its model variants (the rigid-body one and the printed energies), the
Eq. 39 operating-point fit and the Section 4 scenario (references, wrench pulse, gains), all
built on the generic core (:mod:`casadi_manip.model` and the layers above it).

Nothing outside ``paper/``, ``studies/`` and the command line imports this package: generic
code receives the paper's scenario as data (a reference, a wrench, gains).
"""

from .description import RobotDescription, dh_rotation, paper_robot
from .operating_point import (
    EQ39_OPERATING_POINT,
    PRINTED_A,
    PRINTED_B,
    OperatingPointFit,
    fit_operating_point,
    reading_family,
    search_readings,
)
from .parameters import Parameters
from .printed_kinematics import printed_tool_pose
from .robot import (
    EULER_COS_MIN,
    EULER_COS_WARN,
    MobileManipulator,
    SingularConfigurationError,
    SingularityWarning,
    is_paper_robot,
)
from .scenario import (
    EQ61_ALTERNATIVE,
    EQ61_DEFAULT,
    EQ61_FORMULAS,
    EQ61_REPAIRS,
    F_HAT0_EQ66,
    GAMMA_EQ65,
    LAMBDA_EQ65,
    Q0_EQ62,
    bundle_scenario,
    eq59_reference,
    eq60_reference,
    pulse_eq64,
)
from .variants import PaperReading, resolve_variant, variant_names

__all__ = [
    "EQ39_OPERATING_POINT",
    "EQ61_ALTERNATIVE",
    "EQ61_DEFAULT",
    "EQ61_FORMULAS",
    "EQ61_REPAIRS",
    "EULER_COS_MIN",
    "EULER_COS_WARN",
    "F_HAT0_EQ66",
    "GAMMA_EQ65",
    "LAMBDA_EQ65",
    "PRINTED_A",
    "PRINTED_B",
    "Q0_EQ62",
    "MobileManipulator",
    "OperatingPointFit",
    "PaperReading",
    "Parameters",
    "RobotDescription",
    "SingularConfigurationError",
    "SingularityWarning",
    "bundle_scenario",
    "dh_rotation",
    "eq59_reference",
    "eq60_reference",
    "fit_operating_point",
    "is_paper_robot",
    "paper_robot",
    "printed_tool_pose",
    "pulse_eq64",
    "reading_family",
    "resolve_variant",
    "search_readings",
    "variant_names",
]
