"""The model: the URDF read and checked, the :class:`~scara.model.robot.Robot`, kinematics,
manipulability, dynamics, the regressor and parameter estimates.

Imports only :mod:`scara.core`.
"""
