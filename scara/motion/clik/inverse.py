"""Jacobian-inverse CLIK (Siciliano et al., sec. 3.7.1): ``dq = J_A^-1 (xdot_d + K e)``."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from scara.core.kernels import damped_solve, matvec
from scara.model.native.calls import frame_jacobian
from scara.motion.clik.base import (
    LWA,
    ClikRun,
    Scheme,
    analytic_jacobian_rows,
    euler_step,
    log_step,
    pose_and_error,
    sin_theta2,
    variable_damping,
)
from scara.motion.gains import check_first_order_bound


@njit(cache=True)
def inverse_step(k, J6, H, S, R, K, constants, Q, DQ, DDQ, X, JH):
    """One step of ``dq = J_A^-1 (xdot_d + K e)``, then ``q += dt dq`` (explicit Euler).

    J6: the frame Jacobian at q; H: the end-effector placement; S = [q; dq], advanced in
    place; R[k] = [x_d, xdot_d, xddot_d]; K (4, 4); constants: a (1,) record
    (:data:`scara.clik.base.CONSTANTS`). Near the singularity (|sin th2| < sin_min) J_A^-1
    becomes the damped inverse J^T (J J^T + lambda^2 I)^-1 when damping (lambda0 [m]) is
    >= 0; else the step stops there and returns |sin th2| (-1 otherwise). Logs q, dq, the
    pose and J_A in row k.
    """
    c = constants[0]
    q, dq = S[0], S[1]
    x_d, xdot_d = R[k, 0:4], R[k, 4:8]
    J, x, e = np.empty((4, 4)), np.empty(4), np.empty(4)
    analytic_jacobian_rows(J6, J)
    pose_and_error(x_d, H, q, c.heading, x, e)
    s = sin_theta2(J, c.a1a2)
    lam2 = variable_damping(s, c.sin_min, c.damping)
    if lam2 < 0.0:
        return s
    Ke = np.empty(4)
    matvec(K, e, Ke)
    v = xdot_d + Ke
    dq_k = np.empty(4)
    damped_solve(J, lam2, v, dq_k)
    log_step(k, q, x, J, Q, X, JH)
    euler_step(k, c.dt, q, dq, dq_k, DQ)
    return -1.0


@njit(cache=True)
def inverse_law(k, ctx):
    """The compiled step (:attr:`scara.clik.base.Scheme.law`): the frame's Jacobian and
    placement from Pinocchio's ``computeFrameJacobian`` (as :meth:`Inverse.step`), then
    :func:`inverse_step`."""
    nat, h, J6, H, args = ctx
    frame_jacobian(nat, h, args[0][0], J6, H)
    return inverse_step(k, J6, H, *args)


class Inverse(Scheme):
    """dq = J_A^-1 (xdot_d + K e), default K = 100 I; the error decays as e' = -K e."""

    name = "inverse"
    default_gains = {"K": 100.0}
    law = staticmethod(inverse_law)

    def check_gains(self) -> None:
        check_first_order_bound(self.gains["K"], self.dt, "K")

    def bind(self, run: ClikRun) -> None:
        args = (run.S, run.R, self.gains["K"], self.constants(run)) + self.hot(run)
        self._hot = (self.model, self.data, run.S[0], self.fid, self.placement, args)
        nat = self.native()
        self._ctx = (nat.nat, nat.h, np.zeros((6, 4)), np.zeros((4, 4)), args)

    def step(self, k: int) -> float:
        m, d, q, fid, placement, args = self._hot
        J6 = pin.computeFrameJacobian(m, d, q, fid, LWA)  # also places the frame
        return inverse_step(k, J6, placement.homogeneous, *args)
