"""Motion controllers: robust, adaptive (Slotine-Li), operational-space inverse dynamics."""

from scara.control.adaptive import AdaptiveController
from scara.control.base import ConstantTorque, Controller, JointSpaceController
from scara.control.operational_space import OperationalSpaceController
from scara.control.robust import RobustController

__all__ = [
    "AdaptiveController",
    "ConstantTorque",
    "Controller",
    "JointSpaceController",
    "OperationalSpaceController",
    "RobustController",
]
