"""Jacobian-transpose CLIK (Siciliano et al., sec. 3.7.2): ``dq = J_A^T K e``."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from scara.core.kernels import matvec, transpose_matvec
from scara.model.native.calls import frame_jacobian
from scara.motion.clik.base import (
    LWA,
    ClikRun,
    Scheme,
    analytic_jacobian_rows,
    euler_step,
    log_step,
    pose_and_error,
)
from scara.motion.gains import check_first_order_bound


@njit(cache=True)
def transpose_step(k, J6, H, S, R, K, constants, Q, DQ, DDQ, X, JH):
    """One step of ``dq = J_A^T K e``, then ``q += dt dq`` (explicit Euler).

    No inverse, so no singularity stops it (the error is then only bounded along J_A's
    range). Arguments as :func:`scara.clik.inverse.inverse_step`; returns -1.
    """
    c = constants[0]
    q, dq = S[0], S[1]
    J, x, e = np.empty((4, 4)), np.empty(4), np.empty(4)
    analytic_jacobian_rows(J6, J)
    pose_and_error(R[k, 0:4], H, q, c.heading, x, e)
    Ke = np.empty(4)
    matvec(K, e, Ke)
    dq_k = np.empty(4)
    transpose_matvec(J, Ke, dq_k)
    log_step(k, q, x, J, Q, X, JH)
    euler_step(k, c.dt, q, dq, dq_k, DQ)
    return -1.0


@njit(cache=True)
def transpose_law(k, ctx):
    """The compiled step: ``computeFrameJacobian`` through the shim, then
    :func:`transpose_step` (as :meth:`Transpose.step`)."""
    nat, h, J6, H, args = ctx
    frame_jacobian(nat, h, args[0][0], J6, H)
    return transpose_step(k, J6, H, *args)


class Transpose(Scheme):
    """dq = J_A^T K e, default K = I (Lyapunov: V = e^T K e / 2 decreases for constant x_d)."""

    name = "transpose"
    default_gains = {"K": 1.0}
    law = staticmethod(transpose_law)

    def check_gains(self) -> None:
        # error map I - dt J J^T K: bound ||J||^2 by its Frobenius norm
        geo = self.geo
        jmax2 = (geo.a1 + geo.a2) ** 2 + geo.a2**2 + 1.0 + 3.0
        note = f"with ||J_A||^2 <= {jmax2:.3g}"
        check_first_order_bound(self.gains["K"], self.dt * jmax2, "K", note=note)

    def bind(self, run: ClikRun) -> None:
        args = (run.S, run.R, self.gains["K"], self.constants(run)) + self.hot(run)
        self._hot = (self.model, self.data, run.S[0], self.fid, self.placement, args)
        nat = self.native()
        self._ctx = (nat.nat, nat.h, np.zeros((6, 4)), np.zeros((4, 4)), args)

    def step(self, k: int) -> float:
        m, d, q, fid, placement, args = self._hot
        J6 = pin.computeFrameJacobian(m, d, q, fid, LWA)  # also places the frame
        return transpose_step(k, J6, placement.homogeneous, *args)
