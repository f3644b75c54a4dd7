"""Manipulability, singularities and the velocity and force ellipsoids of the planar arm.

Example::

    >>> import numpy as np
    >>> import scara
    >>> from scara import kinematics as kin, manipulability as man
    >>> robot = scara.load_robot()
    >>> q = np.array([0.3, 0.9, 0.7, 0.2])  # [rad, rad, m, rad]
    >>> print(f"{man.manipulability(robot, q):.4f}")  # |a1 a2 sin th2| [m^2]
    0.1958
    >>> ellipse = man.velocity_ellipsoid(robot, q)
    >>> print(ellipse.semi_axes.round(3))  # [m/s per rad/s]
    [1.012 0.194]
    >>> bool(np.allclose(ellipse.center, kin.pose(robot, q)[:2]))
    True
    >>> man.is_singular(robot, np.array([0.3, 0.0, 0.7, 0.2]))  # stretched: th2 = 0
    True

Only joints 1 and 2 move the end effector in the horizontal plane, so the analysis uses the
planar Jacobian J_p: the rows x, y and the columns th1, th2 of J_A (Siciliano et al.,
sec. 3.9). Its determinant is a1 a2 sin(th2): the arm is singular at th2 = 0 and pi.

There the velocity ellipse is flat (a zero semi-axis, a finite result) but the force ellipse
is unbounded (the arm resists any force along the stretched direction with no torque), so
:func:`force_ellipsoid` raises :class:`~scara.errors.SingularityError` naming th2 and its
distance to the singularity rather than return an infinite semi-axis. Every result is
checked finite (:mod:`scara.kinematics`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scara.core.errors import SingularityError
from scara.core.validate import as_int, as_scalar, check_memory, compact, finite_result
from scara.model import forward as kin
from scara.model.robot import Robot

SINGULAR_RTOL = 1e-12  # sigma_min / sigma_max at or below which the force ellipse is unbounded


@dataclass(frozen=True)
class Ellipsoid:
    """A planar manipulability ellipse at one configuration.

    Attributes:
        kind: ``"velocity"`` or ``"force"``.
        center: (2,) end-effector position in the base plane [m].
        directions: (2, 2) unit principal directions as columns (left singular vectors of J_p).
        semi_axes: (2,) semi-axis lengths, in the order of ``directions``: sigma_i for velocity
            [m/s per rad/s], 1/sigma_i for force [N per N m]; always finite (a velocity
            semi-axis is zero at a singularity, where :func:`force_ellipsoid` raises).
    """

    kind: str
    center: np.ndarray
    directions: np.ndarray
    semi_axes: np.ndarray

    def outline(self, n: int = 200, scale: float = 1.0) -> np.ndarray:
        """(n, 2) points on the ellipse, centred at ``center`` and scaled by ``scale``."""
        n = as_int(n, "n", minimum=2)
        scale = as_scalar(scale, "scale", nonnegative=True)
        check_memory(8.0 * n * 8, f"an ellipse outline of {n} points")
        t = np.linspace(0.0, 2 * np.pi, n)
        circle = np.stack([np.cos(t), np.sin(t)])
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below
            pts = (
                self.center[:, None] + scale * self.directions @ (self.semi_axes[:, None] * circle)
            ).T
        axes = {"scale": scale, "semi_axes": self.semi_axes}
        return finite_result(pts, "Ellipsoid.outline", "the outline", axes)


def planar_jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(2, 2) planar Jacobian d[x, y]/d[th1, th2] [m/rad]."""
    kin.geometry(robot)
    return kin.analytic_jacobian(robot, q)[:2, :2]


def manipulability(robot: Robot, q: np.ndarray) -> float:
    """w = sqrt(det(J_p J_p^T)) of the planar part [m^2]; |a1 a2 sin th2| for the SCARA."""
    Jp = planar_jacobian(robot, q)
    return float(np.sqrt(max(0.0, np.linalg.det(Jp @ Jp.T))))


def singularity_distance(robot: Robot, q: np.ndarray) -> float:
    """Smallest singular value of J_p [m/rad]: zero exactly at a singularity."""
    return float(np.linalg.svd(planar_jacobian(robot, q), compute_uv=False)[-1])


def singularity_distances(robot: Robot, Q: np.ndarray) -> np.ndarray:
    """:func:`singularity_distance` at each row of ``Q`` (N, nq), in one batch of SVDs."""
    Jp = kin.analytic_jacobians(robot, Q)[:, :2, :2]
    return np.linalg.svd(Jp, compute_uv=False)[:, -1]


def is_singular(robot: Robot, q: np.ndarray, tol: float = 1e-6) -> bool:
    """True when :func:`singularity_distance` is below ``tol`` [m/rad]."""
    tol = as_scalar(tol, "tol", nonnegative=True, unit="m/rad")
    return singularity_distance(robot, q) < tol


def velocity_ellipsoid(robot: Robot, q: np.ndarray) -> Ellipsoid:
    """Velocity ellipse v^T (J_p J_p^T)^-1 v = 1 for unit-norm joint velocities."""
    U, sigma, _ = np.linalg.svd(planar_jacobian(robot, q))
    return Ellipsoid("velocity", kin.pose(robot, q)[:2], U, sigma)


def force_ellipsoid(robot: Robot, q: np.ndarray) -> Ellipsoid:
    """Force ellipse f^T (J_p J_p^T) f = 1 for unit-norm joint torques (kineto-statics duality).

    Same directions as the velocity ellipse, reciprocal semi-axes. Near a singularity the
    semi-axis along the stretched direction grows as 1/sigma_min = sigma_max / (a1 a2 |sin th2|):
    at th2 = 5 deg it is finite and large (about 51 N per N m for the reference arm).

    Raises:
        SingularityError: at a singularity (sigma_min <= 1e-12 sigma_max, th2 = 0 or pi for
            the reference arm), where that semi-axis is infinite; the message names th2 and
            its distance to the singularity. :func:`velocity_ellipsoid` stays finite there.
    """
    U, sigma, _ = np.linalg.svd(planar_jacobian(robot, q))
    if not sigma[-1] > SINGULAR_RTOL * sigma[0]:
        raise SingularityError(_singular_message(robot, q, sigma))
    return Ellipsoid("force", kin.pose(robot, q)[:2], U, 1.0 / sigma)


def _singular_message(robot: Robot, q: np.ndarray, sigma: np.ndarray) -> str:
    """th2 (joint 2), the nearest singular th2 and the distance to it, and sigma_min."""
    geo = kin.geometry(robot)
    th2 = float(np.asarray(q, dtype=float)[1])
    u2 = float(geo.signs[1]) * th2 + float(geo.offsets[1])  # 0 or pi at a singularity
    d = u2 - np.pi * round(u2 / np.pi)
    at = th2 - float(geo.signs[1]) * d
    return (
        f"force_ellipsoid: q = {compact(q)} is singular: th2 (joint {robot.joint_names[1]!r}) "
        f"= {th2:.6g} rad is {abs(d):.3g} rad from the singularity th2 = {at:.6g} rad "
        f"(sigma_min = {sigma[-1]:.3g} m/rad <= {SINGULAR_RTOL:g} sigma_max), where the force "
        "ellipse is unbounded along the stretched arm; use velocity_ellipsoid, or a q away "
        "from th2 = 0 and pi"
    )
