"""Direct and inverse kinematics of the SCARA read off the model: its geometry, the pose
[x, y, z, phi], the homogeneous transform, the analytic Jacobian and its time derivative.

The public module is :mod:`scara.model.kinematics` (``scara.kinematics``), which joins this
one and :mod:`scara.model.manipulability`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit

from scara.core.errors import InputError, NotScaraError, UnreachablePoseError
from scara.core.kernels import wrap as wrap_float  # one float angle to (-pi, pi]
from scara.core.validate import (
    as_numbers,
    as_positions,
    finite_float,
    finite_result,
    model_fault,
    within_bound,
)
from scara.model.robot import Robot, as_robot

__all__ = [
    "ScaraGeometry",
    "analytic_jacobian",
    "analytic_jacobian_dot",
    "geometry",
    "inverse_kinematics",
    "inverse_kinematics_many",
    "jacobian_determinant",
    "pose",
    "pose_error",
    "transform",
    "unwrap_phi",
    "wrap_angle",
]

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
ROWS = [0, 1, 2, 5]  # vx, vy, vz, wz of a 6-D Jacobian: the analytic Jacobian's rows
AXIS_TOL = 1e-9  # |1 - |axis . e_z|| allowed for a joint axis to count as vertical


@dataclass(frozen=True)
class ScaraGeometry:
    """Geometry of an R R P R arm with vertical axes, read off the model at q = 0.

    The pose is ``p_xy = base_xy + a1 u(u1) + a2 u(u1 + u2)``, ``z = d0 + sign3 d3``,
    ``phi = phi0 + sign1 th1 + sign2 th2 + sign4 th4`` with ``u_i = sign_i th_i + offset_i``
    and ``u(a) = [cos a, sin a]``.
    """

    a1: float  # [m] horizontal distance joint 1 axis -> joint 2 axis
    a2: float  # [m] horizontal distance joint 2 axis -> end-effector frame
    d0: float  # [m] end-effector height at d3 = 0
    base_xy: np.ndarray  # [m] joint 1 axis in the base plane
    signs: np.ndarray  # (4,) +-1: axis direction of each joint along world z
    offsets: np.ndarray  # (2,) [rad] link directions at th1 = th2 = 0
    phi0: float  # [rad] end-effector heading at q = 0


def geometry(robot: Robot) -> ScaraGeometry:
    """The SCARA geometry of ``robot`` (computed once, then cached on the robot).

    Raises:
        NotScaraError: the robot is not R R P R with every axis vertical.
    """
    cached = getattr(robot, "_scara_geometry", None)
    if cached is not None:
        return cached
    as_robot(robot)
    model = robot.model
    kinds = "".join(robot.joint_kind(i) for i in range(robot.nq))
    if kinds != "RRPR":
        raise NotScaraError(
            f"expected joints R R P R, {robot.urdf_path.name} has {' '.join(kinds)}"
        )
    data = model.createData()
    q0 = np.zeros(4)
    pin.computeJointJacobians(model, data, q0)
    pin.updateFramePlacements(model, data)
    J = np.asarray(data.J)
    signs = np.zeros(4)
    for i, kind in enumerate(kinds):
        axis = J[3:, i] if kind == "R" else J[:3, i]
        if abs(abs(axis[2]) - 1.0) > AXIS_TOL:
            raise NotScaraError(
                f"joint {robot.joint_names[i]!r} axis {np.round(axis, 6).tolist()} is not vertical"
            )
        signs[i] = np.sign(axis[2])
    p1 = data.oMi[1].translation[:2]
    p2 = data.oMi[2].translation[:2]
    ee = data.oMf[robot.ee_frame_id]
    pe = ee.translation
    d12, d2e = p2 - p1, pe[:2] - p2
    o1 = float(np.arctan2(d12[1], d12[0]))
    o2 = float(np.arctan2(d2e[1], d2e[0])) - o1
    geo = ScaraGeometry(
        a1=float(np.linalg.norm(d12)),
        a2=float(np.linalg.norm(d2e)),
        d0=float(pe[2]),
        base_xy=p1.copy(),
        signs=signs,
        offsets=np.array([o1, o2]),
        phi0=float(np.arctan2(ee.rotation[1, 0], ee.rotation[0, 0])),
    )
    numbers = [geo.a1, geo.a2, geo.d0, *geo.base_xy, *geo.offsets, geo.phi0]
    if not np.isfinite(numbers).all():
        raise InputError(
            f"geometry: {model_fault(robot) or 'the model gives a non-finite geometry'}"
        )
    robot._scara_geometry = geo  # type: ignore[attr-defined]
    return geo


def _check_q(robot: Robot, q: np.ndarray, name: str = "q") -> np.ndarray:
    """``q`` as finite joint positions (nq,) of ``robot``, each within +-POSITION_MAX (1e6 rad
    or m), or an InputError naming ``name``."""
    return as_positions(q, as_robot(robot).model.nq, name)


def _check_dq(robot: Robot, dq: np.ndarray, name: str = "dq") -> np.ndarray:
    """``dq`` as a finite float vector (nv,) of ``robot``, or an InputError naming ``name``."""
    return as_numbers(dq, (as_robot(robot).model.nv,), name)


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles [rad] (any shape, finite, within +-1e6 rad) to (-pi, pi]."""
    return _wrap(within_bound(as_numbers(a, None, "angle"), "angle", "rad"))


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    """:func:`wrap_angle` without checks (NaN stays NaN), for arrays the package built."""
    return np.pi - np.mod(np.pi - np.asarray(a), 2 * np.pi)


def transform(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform base -> end-effector frame."""
    q = _check_q(robot, q)
    pin.framesForwardKinematics(robot.model, robot.data, q)
    H = robot.data.oMf[robot.ee_frame_id].homogeneous.copy()
    return finite_result(H, "transform", "the transform", {"q": q}, robot)


def pose(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(4,) pose ``[x, y, z, phi]`` [m, m, m, rad], phi = th1 + th2 - th4 for the reference arm.

    phi is the heading of the end-effector frame from Pinocchio, continued by whole turns so
    that it is the same linear function of the joint angles everywhere (no wrap at pi).
    """
    coeff = heading_coefficients(robot)
    q = _check_q(robot, q)
    pin.framesForwardKinematics(robot.model, robot.data, q)
    x = _pose_from_placement(coeff, q, robot.data.oMf[robot.ee_frame_id])
    return finite_result(x, "pose", "the pose", {"q": q}, robot)


def heading_coefficients(robot: Robot) -> tuple[float, float, float, float]:
    """(phi0, sign1, sign2, sign4): phi = phi0 + sign1 th1 + sign2 th2 + sign4 th4."""
    g = geometry(robot)
    return g.phi0, float(g.signs[0]), float(g.signs[1]), float(g.signs[3])


def _pose_from_placement(
    coeff: tuple[float, float, float, float], q: np.ndarray, M: pin.SE3
) -> np.ndarray:
    """Pose from the end-effector placement M at q (see :func:`pose_from_homogeneous`)."""
    x = np.empty(4)
    pose_from_homogeneous(M.homogeneous, np.ascontiguousarray(q, dtype=float), np.array(coeff), x)
    return x


@njit(cache=True)
def pose_from_homogeneous(H, q, heading, x):
    """SCARA pose [x, y, z, phi] from the end-effector placement H (4, 4) at q, into x (4,).

    The position is H's translation. phi = phi0 + sign1 th1 + sign2 th2 + sign4 th4 (the
    linear heading, ``heading`` = :func:`heading_coefficients`) corrected by the wrapped
    difference to the heading atan2(H_10, H_00) of H: exact where the URDF's frames agree
    with the geometry, and continuous in q (no wrap at pi). The one place this is written:
    :func:`pose`, the CLIK schemes, the operational-space controller and the simulator's
    logged poses use it.
    """
    phi_lin = heading[0] + heading[1] * q[0] + heading[2] * q[1] + heading[3] * q[3]
    x[0] = H[0, 3]
    x[1] = H[1, 3]
    x[2] = H[2, 3]
    x[3] = phi_lin + wrap_float(math.atan2(H[1, 0], H[0, 0]) - phi_lin)


@njit(cache=True)
def poses_from_homogeneous(H, Q, heading, X):
    """:func:`pose_from_homogeneous` of every placement H[k] (N, 4, 4) at Q[k], into X (N, 4)."""
    for k in range(Q.shape[0]):
        pose_from_homogeneous(H[k], Q[k], heading, X[k])


def pose_error(x_ref: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x_ref - x for poses (..., 4) (entries within +-1e6 m or rad), the orientation
    component wrapped to (-pi, pi]."""
    a, b = _poses(x_ref, "x_ref"), _poses(x, "x")
    if a.shape != b.shape:
        raise InputError(f"x_ref and x must have the same shape, got {a.shape} and {b.shape}")
    return _pose_error(a, b)


def _pose_error(x_ref: np.ndarray, x: np.ndarray) -> np.ndarray:
    """:func:`pose_error` without checks, for arrays the package built (NaN stays NaN)."""
    e = np.array(x_ref, dtype=float) - x
    e[..., 3] = _wrap(e[..., 3])
    return e


def _poses(x: object, name: str) -> np.ndarray:
    a = as_numbers(x, None, name)
    if a.ndim == 0 or a.shape[-1] != 4:
        raise InputError(f"{name} must be poses [x, y, z, phi] of shape (..., 4), got {a.shape}")
    return within_bound(a, name, "m or rad")


def unwrap_phi(x: np.ndarray) -> np.ndarray:
    """Copy of an (N, 4) pose sequence (entries within +-1e6 m or rad) with phi unwrapped
    along the sequence."""
    x = np.array(within_bound(as_numbers(x, (None, 4), "x"), "x", "m or rad"))
    x[:, 3] = np.unwrap(x[:, 3])
    return x


def analytic_jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(4, 4) analytic Jacobian d[x, y, z, phi]/dq from Pinocchio's frame Jacobian."""
    geometry(robot)
    q = _check_q(robot, q)
    return finite_result(_jacobian(robot, q), "analytic_jacobian", "J_A", {"q": q}, robot)


def analytic_jacobians(robot: Robot, Q: np.ndarray) -> np.ndarray:
    """(N, 4, 4) :func:`analytic_jacobian` at each row of ``Q`` (N, nq), the rows' checks
    once for all (a path's thousands of samples)."""
    geometry(robot)
    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != robot.model.nq:
        raise InputError(f"Q must be (N, {robot.model.nq}), got shape {Q.shape}")
    J = np.empty((len(Q), len(ROWS), robot.model.nv))
    for k in range(len(Q)):
        J[k] = _jacobian(robot, Q[k])
    if not np.isfinite(J).all():
        k = int(np.argmin(np.isfinite(J).all(axis=(1, 2))))
        return analytic_jacobian(robot, Q[k])  # raises, naming that q
    return J


def _jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.ee_frame_id, LWA)
    return np.asarray(J)[ROWS].copy()


def analytic_jacobian_dot(robot: Robot, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """(4, 4) time derivative of the analytic Jacobian along the joint velocity ``dq``."""
    geometry(robot)
    q, dq = _check_q(robot, q), _check_dq(robot, dq)
    pin.computeJointJacobiansTimeVariation(robot.model, robot.data, q, dq)
    pin.updateFramePlacements(robot.model, robot.data)
    dJ = pin.getFrameJacobianTimeVariation(robot.model, robot.data, robot.ee_frame_id, LWA)
    dJ = np.asarray(dJ)[ROWS].copy()
    return finite_result(dJ, "analytic_jacobian_dot", "dJ_A/dt", {"q": q, "dq": dq}, robot)


def jacobian_determinant(robot: Robot, q: np.ndarray) -> float:
    """det J_A(q); a1 a2 sin(th2) for the reference arm [m^2]."""
    geometry(robot)
    q = _check_q(robot, q)
    J = finite_result(_jacobian(robot, q), "jacobian_determinant", "J_A", {"q": q}, robot)
    det = float(np.linalg.det(J))
    return finite_float(det, "jacobian_determinant", "det J_A", {"q": q}, robot)


def inverse_kinematics(robot: Robot, x: np.ndarray, elbow: str = "positive") -> np.ndarray:
    """Closed-form inverse kinematics of the pose ``x = [x, y, z, phi]``.

    Args:
        elbow: ``"positive"`` for the solution with th2 > 0 (elbow to the right of the
            arm seen from above, counter-clockwise), ``"negative"`` for th2 < 0.

    th1 is shifted by whole turns into its joint limits where possible; th4 then follows
    from phi exactly, so that ``pose(inverse_kinematics(x)) == x`` including phi's turns.

    Raises:
        UnreachablePoseError: the point is outside the annulus the arm reaches, or a joint
            would leave its limits.
    """
    x = within_bound(as_numbers(x, (4,), "x (pose [x, y, z, phi])"), "x", "m or rad")
    return inverse_kinematics_many(robot, x[None, :], elbow)[0]


def inverse_kinematics_many(robot: Robot, X: np.ndarray, elbow: str = "positive") -> np.ndarray:
    """:func:`inverse_kinematics` of every row of ``X`` (N, 4), vectorised; (N, 4) joints.

    Raises:
        UnreachablePoseError: for the first unreachable row, naming it.
    """
    if not isinstance(elbow, str) or elbow not in ("positive", "negative"):
        raise InputError(f"elbow must be 'positive' or 'negative', got {elbow!r}")
    X = as_numbers(X, (None, 4), "X (poses [x, y, z, phi])")
    within_bound(X, "X", "m or rad")
    geo = geometry(robot)
    a1, a2 = geo.a1, geo.a2
    px, py = X[:, 0] - geo.base_xy[0], X[:, 1] - geo.base_xy[1]
    r2 = px * px + py * py
    c2 = (r2 - a1 * a1 - a2 * a2) / (2 * a1 * a2)
    out = np.flatnonzero(np.abs(c2) > 1.0)
    where = (
        (lambda i: f"pose {np.round(X[i], 6).tolist()}")
        if len(X) == 1
        else (lambda i: f"pose {i} {np.round(X[i], 6).tolist()}")
    )
    if out.size:
        i = int(out[0])
        raise UnreachablePoseError(
            f"{where(i)}: planar distance {np.sqrt(r2[i]):.6g} m is outside "
            f"the annulus [{abs(a1 - a2):.6g}, {a1 + a2:.6g}] m"
        )
    s2 = np.sqrt(np.maximum(0.0, 1.0 - c2 * c2)) * (1.0 if elbow == "positive" else -1.0)
    u2 = np.arctan2(s2, c2)
    u1 = np.arctan2(py, px) - np.arctan2(a2 * s2, a1 + a2 * c2)
    s, lo, hi = geo.signs, robot.q_lower, robot.q_upper
    th1 = _shift_into((u1 - geo.offsets[0]) * s[0], lo[0], hi[0])
    th2 = _shift_into((u2 - geo.offsets[1]) * s[1], lo[1], hi[1])
    d3 = (X[:, 2] - geo.d0) * s[2]
    # th4 from phi as given (no whole-turn shift: phi counts turns)
    th4 = (X[:, 3] - geo.phi0 - s[0] * th1 - s[1] * th2) * s[3]
    Q = np.stack([th1, th2, d3, th4], axis=1)
    bad = np.argwhere((Q < lo - 1e-12) | (Q > hi + 1e-12))
    if bad.size:
        k, i = (int(v) for v in bad[0])
        raise UnreachablePoseError(
            f"{where(k)} ({elbow} elbow): joint {robot.joint_names[i]!r} "
            f"would be {Q[k, i]:.6g}, outside its limits [{lo[i]:.6g}, {hi[i]:.6g}]"
        )
    return finite_result(Q, "inverse_kinematics", "the joint solution", {"X": X}, robot)


def _shift_into(a: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Shift angles by whole turns into [lo, hi] where one fits (else leave them wrapped)."""
    a = np.asarray(_wrap(a), dtype=float)
    out = a.copy()
    placed = (a >= lo) & (a <= hi)
    for k in (1, -1, 2, -2):
        b = a + 2 * np.pi * k
        fit = ~placed & (b >= lo) & (b <= hi)
        out[fit] = b[fit]
        placed |= fit
    return out
