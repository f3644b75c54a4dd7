"""SCARA kinematics on Pinocchio: pose, analytic Jacobian and its derivative, inverse kinematics.

Example::

    >>> import numpy as np
    >>> import scara
    >>> from scara import kinematics as kin
    >>> robot = scara.load_robot()
    >>> q = np.array([0.3, 0.9, 0.7, 0.2])  # [rad, rad, m, rad]
    >>> x = kin.pose(robot, q)  # [x, y, z, phi] [m, m, m, rad]
    >>> print(x.round(4))
    [0.6588 0.6138 0.3    1.    ]
    >>> kin.analytic_jacobian(robot, q).shape
    (4, 4)
    >>> bool(np.allclose(kin.inverse_kinematics(robot, x), q))  # the same elbow
    True

The operational space is ``x = [x, y, z, phi]`` (position of the end-effector frame in the
base frame [m] and its rotation about the vertical axis [rad]). Because every joint axis is
vertical, the analytic Jacobian J_A is the geometric one with the rows of the angular
velocity about x and y removed (Siciliano et al., sec. 3.6).

The SCARA's geometry (a1, a2, d0, axis signs, zero offsets) is read off the Pinocchio model
once per robot by :func:`geometry`; nothing here hard-codes a link length.

Every public function checks its arguments (finite numbers of the right shape; joint
positions, poses and angles within +-:data:`~scara.validate.POSITION_MAX`, 1e6 rad or m, beyond
which sin and cos have lost their precision) and that its result is finite, raising an
:class:`~scara.errors.InputError` that names the input otherwise: no NaN or inf is returned.
"""

from __future__ import annotations

from scara.model.forward import (  # the kinematics, and helpers used as kin.<name>
    AXIS_TOL,
    LWA,
    ROWS,
    ScaraGeometry,
    _check_dq,
    _check_q,
    _pose_error,
    _wrap,
    analytic_jacobian,
    analytic_jacobian_dot,
    analytic_jacobians,
    geometry,
    heading_coefficients,
    inverse_kinematics,
    inverse_kinematics_many,
    jacobian_determinant,
    pose,
    pose_error,
    pose_from_homogeneous,
    poses_from_homogeneous,
    transform,
    unwrap_phi,
    wrap_angle,
    wrap_float,
)
from scara.model.manipulability import (  # singularities and manipulability
    Ellipsoid,
    force_ellipsoid,
    is_singular,
    manipulability,
    singularity_distance,
    singularity_distances,
    velocity_ellipsoid,
)

__all__ = [
    "analytic_jacobian",
    "analytic_jacobian_dot",
    "analytic_jacobians",
    "Ellipsoid",
    "force_ellipsoid",
    "geometry",
    "inverse_kinematics",
    "inverse_kinematics_many",
    "is_singular",
    "jacobian_determinant",
    "manipulability",
    "pose",
    "pose_error",
    "ScaraGeometry",
    "singularity_distance",
    "singularity_distances",
    "transform",
    "unwrap_phi",
    "velocity_ellipsoid",
    "wrap_angle",
]
