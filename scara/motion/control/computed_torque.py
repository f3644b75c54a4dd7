"""Computed-torque control: inverse dynamics with PD in joint space (Siciliano et al.,
sec. 8.5.2).

``u = B^(q) y + n^(q, dq)``, ``y = ddq_d + KD de + KP e`` with e = q_d - q, de = dq_d - dq,
B^ and n^ (Coriolis, gravity, the rotors' viscous friction) of the controllers' model.
With a perfect model the loop is linear and decoupled, ``e'' + KD e' + KP e = 0``; what the
model misses (the payload) enters as a disturbance the PD alone must reject. It is the
robust controller without its robust term (:mod:`scara.control.robust` builds on
:func:`computed_torque_acceleration`), and so the baseline of the study's comparisons: the
seed study runs it with the robust runs' KP and KD.

Gains: acceleration-level, per joint [1/s^2] and [1/s]; the sampled loop with the
acceleration held over dt must stay stable with every gain 25 % larger
(:func:`scara.control.base.check_acceleration_gains`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from scara.core.kernels import add_friction
from scara.model.native import NativeModel
from scara.model.native.calls import rnea
from scara.model.robot import Robot
from scara.motion.control.base import CompiledLaw, JointPDController, check_acceleration_gains
from scara.motion.control.tuning import bandwidth, either

DEFAULT_GAINS = {"kp": 50.0, "kd": 150.0}


@njit(cache=True)
def computed_torque_acceleration(k, R, q, dq, kp, kd, y):
    """``y = ddq_d + (KP e + KD de)`` at step k, into y (e = q_d - q, de = dq_d - dq).

    Args:
        R: (N, 3 n) the reference on the grid, R[k] = [q_d, dq_d, ddq_d].
        kp, kd: (n,) the diagonals of KP [1/s^2] and KD [1/s].
    """
    n = q.size
    for i in range(n):
        e, de = R[k, i] - q[i], R[k, n + i] - dq[i]
        y[i] = R[k, 2 * n + i] + (kp[i] * e + kd[i] * de)


@njit(cache=True)
def computed_torque_law(k, q, dq, tau, ctx):
    """u = B^ y + n^ + friction: y from :func:`computed_torque_acceleration`, then RNEA
    (the compiled law, :class:`scara.control.base.CompiledLaw`)."""
    nat, h, R, kp, kd, y, F = ctx
    computed_torque_acceleration(k, R, q, dq, kp, kd, y)
    rnea(nat, h, q, dq, y, tau)
    add_friction(tau, dq, F)
    return 0


class ComputedTorqueController(CompiledLaw, JointPDController):
    """Inverse dynamics on the model with a PD on the joint error."""

    name = "computed_torque"
    title = "Computed-torque control"
    law = staticmethod(computed_torque_law)

    def __init__(
        self,
        model: Robot,
        kp: float | np.ndarray | None = None,
        kd: float | np.ndarray | None = None,
        bandwidth_hz: float | None = None,
        damping: float | None = None,
    ) -> None:
        """Gains ``kp``, ``kd`` (default :data:`DEFAULT_GAINS`), or from ``bandwidth_hz`` and
        ``damping`` (:meth:`scara.control.tuning.Bandwidth.acceleration_gains`)."""
        who = "computed-torque controller"
        request = bandwidth(bandwidth_hz, damping, who)
        either({"kp": kp, "kd": kd}, request, who)
        if request is not None:
            kp, kd = request.acceleration_gains()
        super().__init__(model, DEFAULT_GAINS["kp"] if kp is None else kp,
                         DEFAULT_GAINS["kd"] if kd is None else kd)  # fmt: skip
        self.request = request

    def check_gains(self) -> None:
        """The sampled loop e'' = -KD de - KP e, with the sensors' delay and filter
        (:func:`scara.control.base.check_acceleration_gains`)."""
        check_acceleration_gains(self.kp, self.kd, self.dt, "computed-torque controller",
                                 self.sampled_loop())  # fmt: skip

    def _after_prepare(self) -> None:
        self._R = np.hstack([self.q_d, self.dq_d, self.ddq_d])
        self._y = np.zeros(self.model.model.nv)
        self._F = self.friction_model()
        self._native = NativeModel(self.model)
        nat, h = self._native.nat, self._native.h
        self._ctx = (nat, h, self._R, self.kp, self.kd, self._y, self._F)
