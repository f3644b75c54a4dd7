"""SCARA toolkit: analysis and control of a 4-DOF SCARA arm on Pinocchio."""

from scara import errors, kinematics, trajectory
from scara.robot import Robot, load_robot

__all__ = ["Robot", "errors", "kinematics", "load_robot", "trajectory"]
__version__ = "0.1.0"
