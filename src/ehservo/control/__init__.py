"""Position controllers of the actuator (paper section 4): backstepping (eqs. (16)-(21)),
its desired-compensation variant (no positive feedback of the velocity estimate), and
linear state feedback (eq. (22)), plus two laws beyond the paper: a textbook servo
(proportional loop with feedforward, position sensor only) and adaptive robust control on
desired compensation (on-line valve-gain scale and input offset). Each law has an ``@njit``
scalar kernel for the 1 kHz closed loop and a frozen-dataclass wrapper; see the module
docstrings for the gains layouts.
The controllers are registered in :mod:`ehservo.control.registry` (:func:`controller_names`,
:func:`get_controller`, :func:`register_controller`); :func:`build_controller` turns a name
(or an object) into a law, for every consumer. Their law kernels
(``backstepping_u``, ``desired_compensation_u``, ``linear_u``) are reached through
``get_controller(name).loop_kind`` and are not part of ``__all__``.
"""

from .adaptive_robust import (
    ARC_ESTIMATES,
    ARC_GAINS_LAYOUT,
    AdaptiveRobust,
    adaptive_robust_u,  # noqa: F401 (law kernel, not in __all__)
)
from .api import build_controller, controller_of
from .backstepping import (
    BS_GAINS_LAYOUT,
    DESIGN_V_TANH,
    Backstepping,
    backstepping_gains,
    backstepping_u,  # noqa: F401 (law kernel, not in __all__)
    design_params,
)
from .desired_compensation import (
    DC_GAINS_LAYOUT,
    DesiredCompensation,
    desired_compensation_gains,
    desired_compensation_u,  # noqa: F401 (law kernel, not in __all__)
    hydraulic_stiffness_nb,  # noqa: F401 (kernel, not in __all__)
)
from .linear import (
    LIN_GAINS_LAYOUT,
    MODE_PAPER,
    MODE_TRACKING,
    LinearStateFeedback,
    default_poles,
    linear_u,  # noqa: F401 (law kernel, not in __all__)
)
from .registry import (
    ControllerInfo,
    controller_names,
    get_controller,
    register_controller,
    unregister_controller,
)
from .servo import SERVO_GAINS_LAYOUT, Servo, servo_u  # noqa: F401 (servo_u: kernel)

__all__ = [
    "ARC_ESTIMATES",
    "ARC_GAINS_LAYOUT",
    "AdaptiveRobust",
    "SERVO_GAINS_LAYOUT",
    "Servo",
    "BS_GAINS_LAYOUT",
    "DC_GAINS_LAYOUT",
    "DESIGN_V_TANH",
    "LIN_GAINS_LAYOUT",
    "MODE_PAPER",
    "MODE_TRACKING",
    "Backstepping",
    "ControllerInfo",
    "DesiredCompensation",
    "LinearStateFeedback",
    "backstepping_gains",
    "build_controller",
    "controller_of",
    "controller_names",
    "default_poles",
    "desired_compensation_gains",
    "design_params",
    "get_controller",
    "register_controller",
    "unregister_controller",
]
