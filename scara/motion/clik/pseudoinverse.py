"""Pseudoinverse CLIK with x relaxed and a null-space velocity that climbs the gradient of
one or two objectives (Siciliano et al., sec. 3.5.1 and 3.7.1).

J = rows (y, z, phi) of J_A (3 x 4, one degree of redundancy), ``J^+ = J^T (J J^T)^-1``,
``dq = J^+ (xdot_d + K e) + (I - J^+ J) dq_0`` with
``dq_0 = k0 (dw_m/dq)^T + k_range (dw_r/dq)^T``:

* ``w_m = sqrt(det(J J^T))``, the reduced manipulability (eq. 3.56). Its gradient is analytic:
  ``dw_m/dq_i = w_m tr(J^+ dJ/dq_i)``, with dJ/dq_i from Pinocchio's Jacobian time variation
  along the unit velocity e_i (only the joints that move a joint axis or the frame origin
  contribute: th1, th2 on the SCARA).
* ``w_r = -1/(2n) sum_i ((q_i - qbar_i) / (q_iM - q_im))^2``, the distance from the joint
  limits (eq. 3.58), qbar_i the middle of joint i's URDF range [q_im, q_iM] and n = 4; its
  gradient ``dw_r/dq_i = -(q_i - qbar_i) / (n (q_iM - q_im)^2)`` (a joint whose range is not
  finite contributes 0).

``k0 > 0, k_range = 0`` (the default) climbs the manipulability alone, ``k0 = 0, k_range > 0``
keeps the joints near the middle of their ranges, both > 0 weight the two.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numba import njit

from scara.core.errors import ScaraError
from scara.core.kernels import det3, gram, solve, solve_vector, transpose_matvec
from scara.model import kinematics as kin
from scara.model.native.calls import frame_jacobian, frame_jacobians
from scara.model.robot import Robot
from scara.motion.clik.base import (
    LWA,
    ROWS,
    ClikRun,
    Scheme,
    analytic_jacobian_rows,
    euler_step,
    log_step,
    pose_and_error,
    variable_damping,
)
from scara.motion.gains import check_first_order_bound


@njit(cache=True)
def manipulability_gradient(Jr, A, w, D1, D2, moving, g):
    """g = dw/dq for w = sqrt(det(Jr Jr^T)), A = Jr Jr^T.

    ``dw/dq_i = w tr(J^+ dJ/dq_i)``, J^+ = Jr^T A^-1, so tr(J^+ dJ_i) is the sum of the
    entries of (A^-1 Jr) * dJ_i; D1, D2 are the 6-D partials dJ/dq_i for the (at most two)
    joints i in ``moving``; the others contribute 0.
    """
    AinvJ = solve(A, Jr)  # (J J^T)^-1 J = (J^+)^T
    for i in range(g.size):
        g[i] = 0.0
    for m in range(moving.size):
        Dm = D1 if m == 0 else D2
        s = 0.0
        for r in range(3):
            for j in range(4):
                s += AinvJ[r, j] * Dm[ROWS[r + 1], j]
        g[moving[m]] = w * s


@njit(cache=True)
def joint_range_objective(q, limits):
    """w = -1/(2n) sum_i ((q_i - qbar_i) / (q_iM - q_im))^2, Siciliano eq. 3.58: the distance
    from the joint limits (0 with every joint mid-range, -1/8 with all n at a limit).

    ``limits`` (2, n) = [q_m; q_M], the lower and upper limits; qbar_i = (q_im + q_iM) / 2;
    n = q.size. A joint whose range q_iM - q_im is not finite (or not > 0) contributes 0.
    """
    n = q.size
    w = 0.0
    for i in range(n):
        lo, hi = limits[0, i], limits[1, i]
        span = hi - lo
        if math.isfinite(span) and span > 0.0:
            u = (q[i] - (0.5 * lo + 0.5 * hi)) / span
            w -= u * u
    return w / (2.0 * n)


@njit(cache=True)
def joint_range_gradient(q, limits, g):
    """g = dw/dq of :func:`joint_range_objective` (Siciliano eq. 3.58):

    ``dw/dq_i = -(q_i - qbar_i) / (n (q_iM - q_im)^2)``, qbar_i = (q_im + q_iM) / 2, n = q.size,
    ``limits`` (2, n) = [q_m; q_M]; 0 for a joint whose range is not finite (or not > 0).
    """
    n = q.size
    for i in range(n):
        lo, hi = limits[0, i], limits[1, i]
        span = hi - lo
        if math.isfinite(span) and span > 0.0:
            g[i] = -(q[i] - (0.5 * lo + 0.5 * hi)) / (n * span * span)
        else:
            g[i] = 0.0


@njit(cache=True)
def pseudoinverse_step(k, J6, H, D1, D2, moving, S, R, K, constants, Q, DQ, DDQ, X, JH):
    """:func:`pseudoinverse_range_step` with the manipulability objective alone (k_range = 0)."""
    return pseudoinverse_range_step(
        k, J6, H, D1, D2, moving, S, R, K, constants, Q, DQ, DDQ, X, JH, 0.0, np.zeros((2, 4))
    )


@njit(cache=True)
def pseudoinverse_range_step(
    k, J6, H, D1, D2, moving, S, R, K, constants, Q, DQ, DDQ, X, JH, k_range, limits
):
    """One step of ``dq = J^+ (xdot_d + K e) + (I - J^+ J) g``,
    ``g = k0 (dw_m/dq)^T + k_range (dw_r/dq)^T`` (w_m the reduced manipulability, w_r the
    joint-range distance of eq. 3.58 with the joint limits ``limits`` (2, 4) = [q_m; q_M]),
    then ``q += dt dq`` (explicit Euler); J = rows (y, z, phi) of J_A, e and xdot_d those rows.

    Written as ``dq = J^T (J J^T)^-1 (xdot_d + K e - J g) + g``, the same velocity without
    forming J^+. D1, D2: the Jacobian partials for the joints in ``moving`` (read only when
    k0 > 0); K (3, 3). An objective whose weight is 0 is not evaluated (k_range = 0 is the
    manipulability scheme to the bit). The singularity measure is w_m / (a1 + a2) (``reach``):
    below sin_min the damped inverse J^T (J J^T + lambda^2 I)^-1 is used when damping >= 0,
    else the step stops there and returns it (-1 otherwise). Other arguments as
    :func:`scara.clik.inverse.inverse_step`.
    """
    c = constants[0]
    q, dq = S[0], S[1]
    J, x, e = np.empty((4, 4)), np.empty(4), np.empty(4)
    analytic_jacobian_rows(J6, J)
    pose_and_error(R[k, 0:4], H, q, c.heading, x, e)
    Jr = J[1:]
    A = gram(Jr)  # J J^T
    w = math.sqrt(max(0.0, det3(A)))
    lam2 = variable_damping(w / c.reach, c.sin_min, c.damping)
    if lam2 < 0.0:
        return w / c.reach
    g = np.zeros(4)  # k0 (dw_m/dq)^T + k_range (dw_r/dq)^T
    if c.k0 > 0.0:
        manipulability_gradient(Jr, A, w, D1, D2, moving, g)
        for i in range(4):
            g[i] = c.k0 * g[i]
    if k_range > 0.0:
        gr = np.empty(4)
        joint_range_gradient(q, limits, gr)
        for i in range(4):
            g[i] += k_range * gr[i]
    v = np.empty(3)  # xdot_d + K e - J g
    for i in range(3):
        Ke, Jg = 0.0, 0.0
        for j in range(3):
            Ke += K[i, j] * e[1 + j]
        for j in range(4):
            Jg += Jr[i, j] * g[j]
        v[i] = R[k, 5 + i] + Ke - Jg
    for i in range(3):
        A[i, i] += lam2
    dq_k = np.empty(4)
    transpose_matvec(Jr, solve_vector(A, v), dq_k)
    for j in range(4):
        dq_k[j] += g[j]
    log_step(k, q, x, J, Q, X, JH)
    euler_step(k, c.dt, q, dq, dq_k, DQ)
    return -1.0


@njit(cache=True)
def pseudoinverse_law(k, ctx):
    """The compiled step (as :meth:`Pseudoinverse.step`): ``computeFrameJacobian`` through
    the shim, the Jacobian's partials along the unit velocities of the joints in ``moving``
    (``computeJointJacobiansTimeVariation``; D[m] stays 0 for a missing one), then
    :func:`pseudoinverse_range_step`."""
    nat, h, J6, H, basis, D, scratch, args = ctx
    moving, S = args[0], args[1]
    q = S[0]
    frame_jacobian(nat, h, q, J6, H)
    J_unused, H_unused = scratch
    for m in range(moving.size):
        frame_jacobians(nat, h, q, basis[moving[m]], J_unused, D[m], H_unused)
    return pseudoinverse_range_step(k, J6, H, D[0], D[1], *args)


class Pseudoinverse(Scheme):
    """x relaxed, (y, z, phi) tracked; the null space climbs the manipulability gradient
    (weight k0) and the joint-range distance's (weight k_range, the robot's URDF limits).
    Default K = I, k0 = 1, k_range = 0."""

    name = "pseudoinverse"
    default_gains = {"K": 1.0, "k0": 1.0, "k_range": 0.0}
    task_size = 3
    tracked = (1, 2, 3)
    law = staticmethod(pseudoinverse_law)

    def __init__(
        self,
        robot: Robot,
        gains: dict[str, np.ndarray],
        k0: float,
        dt: float,
        sin_min: float,
        damping: float | None,
        k_range: float = 0.0,
    ) -> None:
        super().__init__(robot, gains, k0, dt, sin_min, damping)
        self.k_range = float(k_range)

    def check_gains(self) -> None:
        check_first_order_bound(self.gains["K"], self.dt, "K")

    def bind(self, run: ClikRun) -> None:
        # the Jacobian partials only feed the manipulability gradient: none without it
        self.joints = _gradient_joints(self.robot) if self.k0 > 0.0 else ()
        moving = np.array(self.joints, dtype=np.int64)
        limits = _limits(self.robot)
        args = (moving, run.S, run.R, self.gains["K"], self.constants(run)) + self.hot(run)
        args += (self.k_range, limits)
        self._hot = (self.model, self.data, run.S[0], self.fid, self.placement, self.joints,
                     args)  # fmt: skip
        nat = self.native()
        scratch = (np.zeros((6, 4)), np.zeros((4, 4)))
        self._ctx = (nat.nat, nat.h, np.zeros((6, 4)), np.zeros((4, 4)), np.eye(4),
                     np.zeros((2, 6, 4)), scratch, args)  # fmt: skip

    def step(self, k: int) -> float:
        m, d, q, fid, placement, joints, args = self._hot
        J6 = pin.computeFrameJacobian(m, d, q, fid, LWA)  # also places the frame
        D1, D2 = _jacobian_partials(m, d, q, fid, joints)
        return pseudoinverse_range_step(k, J6, placement.homogeneous, D1, D2, *args)


def reduced_manipulability(robot: Robot, q: np.ndarray) -> float:
    """w = sqrt(det(J J^T)) of the rows (y, z, phi) of J_A."""
    Jr = kin.analytic_jacobian(robot, q)[1:]
    return float(np.sqrt(max(0.0, np.linalg.det(Jr @ Jr.T))))


def reduced_manipulability_gradient(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(4,) analytic gradient dw/dq of :func:`reduced_manipulability`
    (:func:`manipulability_gradient`, the function the scheme's step uses)."""
    q = np.ascontiguousarray(kin._check_q(robot, q))
    m, d, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    Jr = np.ascontiguousarray(pin.computeFrameJacobian(m, d, q, fid, LWA)[kin.ROWS][1:])
    A = Jr @ Jr.T
    w = math.sqrt(max(0.0, float(np.linalg.det(A))))
    joints = _gradient_joints(robot)
    D1, D2 = _jacobian_partials(m, d, q, fid, joints)
    grad = np.zeros(4)
    manipulability_gradient(Jr, A, w, D1, D2, np.array(joints, dtype=np.int64), grad)
    return grad


def joint_range_distance(robot: Robot, q: np.ndarray) -> float:
    """w = -1/(2n) sum_i ((q_i - qbar_i) / (q_iM - q_im))^2 (Siciliano eq. 3.58) with the
    robot's URDF limits (:func:`joint_range_objective`; 0 at mid-range, a joint with infinite
    limits contributes nothing)."""
    q = np.ascontiguousarray(kin._check_q(robot, q))
    return float(joint_range_objective(q, _limits(robot)))


def joint_range_distance_gradient(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(4,) analytic gradient dw/dq of :func:`joint_range_distance`
    (:func:`joint_range_gradient`, the function the scheme's step uses)."""
    q = np.ascontiguousarray(kin._check_q(robot, q))
    grad = np.zeros(4)
    joint_range_gradient(q, _limits(robot), grad)
    return grad


def _limits(robot: Robot) -> np.ndarray:
    """(2, nq) [q_lower; q_upper], the joint limits as the compiled functions take them."""
    return np.ascontiguousarray(np.vstack([robot.q_lower, robot.q_upper]), dtype=float)


_BASIS = [np.ascontiguousarray(v) for v in np.eye(4)]
_NO_PARTIAL = np.zeros((6, 4))


def _moving_partials(robot: Robot) -> tuple[int, ...]:
    """Joints i with dJ_A/dq_i not identically zero (cached per robot).

    Probed at three seeded random configurations; a partial derivative of the (analytic)
    Jacobian that vanishes there vanishes identically (for the SCARA: d3 and th4 move no
    joint axis and leave the frame origin on the th4 axis).
    """
    cached = getattr(robot, "_moving_partials", None)
    if cached is not None:
        return cached
    m, d = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    moving = set()
    for _ in range(3):
        q = rng.uniform(robot.q_lower, robot.q_upper)
        for i in range(4):
            pin.computeJointJacobiansTimeVariation(m, d, q, _BASIS[i])
            dJ = pin.getFrameJacobianTimeVariation(m, d, robot.ee_frame_id, LWA)
            if np.abs(dJ[kin.ROWS]).max() > 1e-12:
                moving.add(i)
    robot._moving_partials = tuple(sorted(moving))  # type: ignore[attr-defined]
    return robot._moving_partials  # type: ignore[attr-defined]


def _gradient_joints(robot: Robot) -> tuple[int, ...]:
    """The (at most two) joints whose Jacobian partials the manipulability gradient needs."""
    joints = _moving_partials(robot)
    if len(joints) > 2:
        raise ScaraError(f"the manipulability gradient supports 2 moving joints, got {joints}")
    return joints


def _jacobian_partials(m, d, q, fid, joints) -> tuple[np.ndarray, np.ndarray]:
    """The 6-D frame Jacobian partials dJ/dq_i for the joints i (zeros for a missing one)."""
    out = [_NO_PARTIAL, _NO_PARTIAL]
    for i, j in enumerate(joints):
        pin.computeJointJacobiansTimeVariation(m, d, q, _BASIS[j])
        out[i] = pin.getFrameJacobianTimeVariation(m, d, fid, LWA)
    return out[0], out[1]
