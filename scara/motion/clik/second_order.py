"""Second-order CLIK (Siciliano et al., sec. 3.7.3), and the acceleration law it shares with
operational-space control (sec. 8.6.2):

``ddq = J_A^-1 (xddot_d + KD edot + KP e - Jdot_A dq)``, ``edot = xdot_d - J_A dq``.

The step holds ddq_k over [t_k, t_k+1) and integrates it exactly:
``q_{k+1} = q_k + dt dq_k + dt^2/2 ddq_k``, ``dq_{k+1} = dq_k + dt ddq_k``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from scara.core.kernels import damped_solve_into
from scara.model.native.calls import frame_jacobians
from scara.motion.clik.base import (
    LWA,
    ROWS,
    ClikRun,
    Scheme,
    analytic_jacobian_rows,
    log_step,
    pose_and_error,
    sin_theta2,
    variable_damping,
)
from scara.motion.gains import check_second_order_bound

#: The scratch of :func:`second_order_acceleration`: columns 0-5 the solve's workspace
#: (:func:`scara.core.kernels.damped_solve_into`), 6 edot, 7 the right-hand side.
WORK_SHAPE = (4, 8)


@njit(cache=True)
def second_order_acceleration(J, Jdot6, dq, e, xdot_d, xddot_d, KP, KD, bias, lam2, ddq, work):
    """``ddq = J_A^-1 (xddot_d + KD edot + KP e + bias - Jdot_A dq)``, edot = xdot_d - J_A dq.

    The one place this law is written: the second-order CLIK step (bias = 0) and the
    operational-space controller (bias = KI integral(e)) call it.

    Args:
        J: (4, 4) J_A.  Jdot6: (6, 4) the frame Jacobian's time variation (its rows
            :data:`~scara.clik.base.ROWS` are Jdot_A).  dq: (4,) joint velocity.
        e: (4,) pose error x_d - x (orientation wrapped).  xdot_d, xddot_d: (4,) reference.
        KP, KD: (4, 4) gains.  bias: (4,) an extra acceleration term.
        lam2: lambda^2 of the damped inverse J^T (J J^T + lambda^2 I)^-1; 0 for J_A^-1.
        ddq: (4,) the result.  work: (4, 8) scratch (:data:`WORK_SHAPE`): edot, the right-hand
            side and the solve's workspace, so that nothing is allocated.
    """
    for i in range(4):
        J_dq = 0.0
        for j in range(4):
            J_dq += J[i, j] * dq[j]
        work[i, 6] = xdot_d[i] - J_dq  # edot
    for i in range(4):
        KD_edot, KP_e, Jdot_dq = 0.0, 0.0, 0.0
        for j in range(4):
            KD_edot += KD[i, j] * work[j, 6]
            KP_e += KP[i, j] * e[j]
            Jdot_dq += Jdot6[ROWS[i], j] * dq[j]
        work[i, 7] = xddot_d[i] + KD_edot + KP_e + bias[i] - Jdot_dq  # the right-hand side
    damped_solve_into(J, lam2, work[:, 7], ddq, work)


@njit(cache=True)
def second_order_step(k, J6, Jdot6, H, S, R, KP, KD, constants, Q, DQ, DDQ, X, JH):
    """One step of :func:`second_order_acceleration` (bias 0), integrated exactly over dt.

    Jdot6: the frame Jacobian's time variation at (q, dq); other arguments as
    :func:`scara.clik.inverse.inverse_step`. Logs q, dq, ddq, the pose and J_A in row k.
    """
    c = constants[0]
    dt = c.dt
    q, dq = S[0], S[1]
    J, x, e = np.empty((4, 4)), np.empty(4), np.empty(4)
    analytic_jacobian_rows(J6, J)
    pose_and_error(R[k, 0:4], H, q, c.heading, x, e)
    s = sin_theta2(J, c.a1a2)
    lam2 = variable_damping(s, c.sin_min, c.damping)
    if lam2 < 0.0:
        return s
    ddq = np.empty(4)
    second_order_acceleration(J, Jdot6, dq, e, R[k, 4:8], R[k, 8:12], KP, KD, np.zeros(4),
                              lam2, ddq, np.empty(WORK_SHAPE))  # fmt: skip
    log_step(k, q, x, J, Q, X, JH)
    for i in range(4):
        DDQ[k, i] = ddq[i]
        DQ[k, i] = dq[i]
        q[i] = q[i] + dt * dq[i] + (0.5 * dt * dt) * ddq[i]
        dq[i] = dq[i] + dt * ddq[i]
    return -1.0


@njit(cache=True)
def second_order_law(k, ctx):
    """The compiled step: the frame's Jacobian, its time variation and its placement in one
    Pinocchio pass through the shim (as :meth:`SecondOrder.step`), then
    :func:`second_order_step`."""
    nat, h, J6, Jdot6, H, args = ctx
    S = args[0]
    frame_jacobians(nat, h, S[0], S[1], J6, Jdot6, H)
    return second_order_step(k, J6, Jdot6, H, *args)


class SecondOrder(Scheme):
    """ddq = J_A^-1 (xddot_d + KD edot + KP e - Jdot_A dq), defaults KP = 50 I, KD = 150 I."""

    name = "second_order"
    default_gains = {"KP": 50.0, "KD": 150.0}
    second_order = True
    law = staticmethod(second_order_law)

    def check_gains(self) -> None:
        check_second_order_bound(self.gains["KP"], self.gains["KD"], self.dt)

    def bind(self, run: ClikRun) -> None:
        args = (run.S, run.R, self.gains["KP"], self.gains["KD"], self.constants(run))
        self._hot = (self.model, self.data, run.S[0], run.S[1], self.fid, self.placement,
                     args + self.hot(run))  # fmt: skip
        nat = self.native()
        self._ctx = (nat.nat, nat.h, np.zeros((6, 4)), np.zeros((6, 4)), np.zeros((4, 4)),
                     args + self.hot(run))  # fmt: skip

    def step(self, k: int) -> float:
        m, d, q, dq, fid, placement, args = self._hot
        # joint Jacobians and their time variation in one pass, then the frame's
        pin.computeJointJacobiansTimeVariation(m, d, q, dq)
        J6 = pin.getFrameJacobian(m, d, fid, LWA)  # also places the frame
        Jdot6 = pin.getFrameJacobianTimeVariation(m, d, fid, LWA)
        return second_order_step(k, J6, Jdot6, placement.homogeneous, *args)
