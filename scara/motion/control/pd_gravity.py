"""PD control with gravity compensation (Siciliano et al., sec. 8.5.1).

``u = KP e + KD de + g^(q)`` with e = q_d - q, de = dq_d - dq and g^ the gravity of the
controllers' model. For a constant q_d (de = -dq) it is the textbook regulator, whose
equilibrium q = q_d is globally asymptotically stable with a Lyapunov function of energy
type; along a trajectory it is the simplest tracking law: no model of the inertia, Coriolis
or friction, so its error grows with the reference's speed and acceleration, and a load
the model misses leaves a steady error ``KP^-1 g_load`` (3 kg on the quill and
KP = 2000 N/m: 1.5 cm).

Gains: torque-level, per joint [N m/rad or N/m] and [N m s/rad or N s/m] (a scalar means
the same on every joint). Per joint the loop is ``B_ii e'' + KD e' + KP e = 0`` to first
order; the sampled-data check uses the acceleration-level gains KP / B_ii and KD / B_ii at
the smallest diagonal inertia over the joint range
(:func:`scara.dynamics.smallest_diagonal_inertia`), with the torque held over dt and every
gain 25 % larger (:func:`scara.control.base.check_acceleration_gains`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from scara.core.errors import GainError
from scara.model.dynamics import smallest_diagonal_inertia
from scara.model.native import NativeModel
from scara.model.native.calls import gravity
from scara.model.robot import Robot
from scara.motion.control.base import CompiledLaw, JointPDController, check_acceleration_gains
from scara.motion.control.tuning import (
    DEFAULT_BANDWIDTH_HZ,
    DEFAULT_DAMPING,
    Bandwidth,
    bandwidth,
    either,
    path_inertia,
)

#: Without gains the controller takes them from :data:`scara.control.tuning.DEFAULT_BANDWIDTH_HZ`
#: and its damping on the arm's own inertia along the path; these were the defaults before
#: (the seed study's gains are explicit, per joint).
SEED_GAINS = {"kp": 1000.0, "kd": 200.0}


@njit(cache=True)
def pd_gravity_torque(k, R, q, dq, kp, kd, g, tau):
    """``tau = (KP e + KD de) + g`` at step k, into tau (e = q_d - q, de = dq_d - dq).

    Args:
        R: (N, 2 n) the reference on the grid, R[k] = [q_d, dq_d].
        kp, kd: (n,) the diagonals of KP and KD.  g: (n,) gravity g^(q) of the model.
    """
    n = q.size
    for i in range(n):
        e, de = R[k, i] - q[i], R[k, n + i] - dq[i]
        tau[i] = (kp[i] * e + kd[i] * de) + g[i]


@njit(cache=True)
def pd_gravity_law(k, q, dq, tau, ctx):
    """u = KP e + KD de + g^(q): g^ from Pinocchio, then :func:`pd_gravity_torque` (the
    compiled law, :class:`scara.control.base.CompiledLaw`)."""
    nat, h, R, kp, kd, g = ctx
    gravity(nat, h, q, g)
    pd_gravity_torque(k, R, q, dq, kp, kd, g, tau)
    return 0


class PDGravityController(CompiledLaw, JointPDController):
    """PD on the joint error plus the model's gravity torque."""

    name = "pd_gravity"
    title = "PD control with gravity compensation"
    law = staticmethod(pd_gravity_law)

    def __init__(
        self,
        model: Robot,
        kp: float | np.ndarray | None = None,
        kd: float | np.ndarray | None = None,
        bandwidth_hz: float | None = None,
        damping: float | None = None,
    ) -> None:
        """Gains ``kp`` and ``kd`` [torque per rad or m, per rad/s or m/s], both or neither;
        otherwise (neither, or ``bandwidth_hz`` and ``damping``) KP_i = B_i omega^2,
        KD_i = 2 zeta omega B_i on the mean inertia along the reference, set in
        :meth:`prepare` (:mod:`scara.control.tuning`; default
        :data:`~scara.control.tuning.DEFAULT_BANDWIDTH_HZ`, damping 1)."""
        who = "PD with gravity compensation"
        request = bandwidth(bandwidth_hz, damping, who)
        either({"kp": kp, "kd": kd}, request, who)
        if (kp is None) != (kd is None):
            raise GainError(f"{who}: give both kp and kd, or neither (a bandwidth then)")
        if kp is None and request is None:
            request = Bandwidth(DEFAULT_BANDWIDTH_HZ, DEFAULT_DAMPING)
        super().__init__(model, 1.0 if kp is None else kp, 1.0 if kd is None else kd)
        self.request = request
        self._tuned = request is None
        self.b_min = smallest_diagonal_inertia(model)

    def prepare(self, reference: object, t: np.ndarray) -> None:
        """:meth:`JointPDController.prepare`; a refusal of the gains (checked as KP / B_ii,
        KD / B_ii, in 1/s^2 and 1/s) is said in the units of the ``kp`` and ``kd`` the user
        wrote (N m/rad and N m s/rad, N/m and N s/m for a prismatic joint)."""
        from scara.core.errors import GainError

        try:
            super().prepare(reference, t)
        except GainError as exc:
            if getattr(exc, "kd_max", None) is None:
                raise
            raise GainError(self._refusal(exc.axis, exc.kd_max, exc.dt, exc.margin)) from None

    def _refusal(self, i: int, kd_max: float, dt: float, margin: float) -> str:
        """The gains of joint ``i`` beyond the sampled-data estimate, in the user's units:
        the largest stable ``kd`` is ``kd_max`` (1/s, KD / B_ii) times B_ii."""
        prismatic = self.model.joint_kind(i) == "P"
        kp_unit, kd_unit, b_unit = ("N/m", "N s/m", "kg") if prismatic else (
            "N m/rad", "N m s/rad", "kg m^2")  # fmt: skip
        b, p, d = float(self.b_min[i]), float(self.kp[i]), float(self.kd[i])
        return (
            f"PD with gravity compensation: on joint {i + 1} ({self.model.joint_names[i]}) the "
            f"gains kp = {p:g} {kp_unit}, kd = {d:g} {kd_unit} are beyond the sampled-data "
            f"stability estimate at dt = {dt:g} s{self.sampled_loop().describe()} (kd dt / B_ii "
            f"= {d * dt / b:.3g}, at the joint's smallest inertia B_ii = {b:.4g} {b_unit}); "
            f"with a "
            f"{margin:g}x margin the largest stable kd is {kd_max * b:.4g} {kd_unit}"
        )

    def tune_gains(self) -> None:
        """With a bandwidth: KP_i = B_i omega^2, KD_i = 2 zeta omega B_i, B_i the mean B_ii
        along the reference (:func:`scara.control.tuning.path_inertia`)."""
        if self.request is not None:
            b = path_inertia(self.model, self.q_d)
            kp, kd = self.request.acceleration_gains()
            self.kp, self.kd = kp * b, kd * b
            self._tuned = True

    def gains(self) -> dict[str, object]:
        if self._tuned:
            return super().gains()
        return {"bandwidth_hz": self.request.bandwidth_hz, "damping": self.request.damping}

    def check_gains(self) -> None:
        """The acceleration-level gains KP / B_ii, KD / B_ii at the smallest B_ii, with the
        sensors' delay and filter (:func:`scara.control.base.check_acceleration_gains`)."""
        check_acceleration_gains(
            self.kp / self.b_min,
            self.kd / self.b_min,
            self.dt,
            "PD with gravity compensation (gains KP / B_ii, KD / B_ii at the smallest B_ii)",
            self.sampled_loop(),
        )

    def _after_prepare(self) -> None:
        self._R = np.hstack([self.q_d, self.dq_d])
        self._native = NativeModel(self.model)
        nat, h = self._native.nat, self._native.h
        self._ctx = (nat, h, self._R, self.kp, self.kd, np.zeros(self.model.model.nv))
