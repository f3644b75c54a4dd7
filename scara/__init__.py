"""SCARA toolkit: analysis and control of a 4-DOF SCARA arm on Pinocchio."""

from scara import errors, kinematics, trajectory  # noqa: I001  (order: no cycles)
from scara import clik, dynamics, control, simulation
from scara.robot import Robot, load_robot

__all__ = [
    "Robot",
    "clik",
    "control",
    "dynamics",
    "errors",
    "kinematics",
    "load_robot",
    "simulation",
    "trajectory",
]
__version__ = "0.1.0"
