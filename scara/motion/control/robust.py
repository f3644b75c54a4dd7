"""Robust control (Siciliano et al., sec. 8.5.3; seed section 6.2).

``u = B^(q) y + n^(q, dq)``, ``y = ddq_d + KD de + KP e + w`` with e = q_d - q, and the robust
term ``w = (rho / ||z||) z`` for ``||z|| >= eps``, ``(rho / eps) z`` inside the boundary
layer, ``z = D^T Q xi``, ``xi = [e, de]``, ``D = [0; I]``. Q solves the Lyapunov equation
``H^T Q + Q H = -P`` for the closed-loop error matrix ``H = [[0, I], [-KP, -KD]]``.

The choice of ``P = p I`` scales Q and so z linearly. With p = 1 and the seed gains,
z = 0.01 e + 0.0034 de: a hundredth of the error, so the boundary layer is wide in terms of
the error and a 3 kg payload leaves centimetre errors. Inside the layer w adds the linear
gains (rho / eps) Q21 and (rho / eps) Q22 to KP and KD; the sampled-data bound on that
effective KD caps p. The study uses p = 20 (:data:`DEFAULT_P`): the largest round value for
which the tightest layer (eps = 0.001) stays stable at 1 kHz with the gains doubled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.linalg import solve_continuous_lyapunov

from scara.core.errors import GainError
from scara.core.kernels import add_friction
from scara.model.native import NativeModel
from scara.model.native.calls import rnea
from scara.model.robot import Robot
from scara.motion.control.base import (
    CompiledLaw,
    JointSpaceController,
    check_acceleration_gains,
    diagonal_gain,
)
from scara.motion.control.computed_torque import computed_torque_acceleration
from scara.motion.control.tuning import bandwidth, either
from scara.motion.gains import gain_scalar

DEFAULT_P = 20.0
DEFAULT_GAINS = {"kp": 50.0, "kd": 150.0}


@njit(cache=True)
def robust_acceleration(k, R, q, dq, DtQ, kp, kd, rho, eps, z, y):
    """The robust law's acceleration at step k, into y; returns ||w||.

    ``y = ddq_d + (KP e + KD de) + w``, e = q_d - q, de = dq_d - dq: the computed-torque
    acceleration (:func:`scara.control.computed_torque.computed_torque_acceleration`) plus
    ``w = (rho / ||z||) z`` for ||z|| >= eps, else ``(rho / eps) z``, with
    ``z = D^T Q [e; de]`` (into the workspace z).

    Args:
        R: (N, 3 n) the reference on the grid, R[k] = [q_d, dq_d, ddq_d].
        DtQ: (n, 2 n) D^T Q.  kp, kd: (n,) diagonals of KP, KD.  rho, eps: the robust gain
            [rad/s^2 or m/s^2] and the boundary layer.  z, y: (n,) outputs.
    """
    n = q.size
    q_d, dq_d = R[k, :n], R[k, n : 2 * n]
    z_norm2 = 0.0
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += DtQ[i, j] * (q_d[j] - q[j])  # e_j
        for j in range(n):
            s += DtQ[i, n + j] * (dq_d[j] - dq[j])  # de_j
        z[i] = s
        z_norm2 += s * s
    z_norm = math.sqrt(z_norm2)
    gain = rho / max(z_norm, eps)  # w = gain z
    computed_torque_acceleration(k, R, q, dq, kp, kd, y)
    for i in range(n):
        y[i] = y[i] + gain * z[i]
    return rho * min(1.0, z_norm / eps)


@njit(cache=True)
def robust_law(k, q, dq, tau, ctx):
    """u = B^ y + n^ + friction: y from :func:`robust_acceleration` (||w|| logged), then
    RNEA (the compiled law, :class:`scara.control.base.CompiledLaw`)."""
    nat, h, R, DtQ, kp, kd, rho, eps, z, y, w_norm, F = ctx
    w_norm[k] = robust_acceleration(k, R, q, dq, DtQ, kp, kd, rho, eps, z, y)
    rnea(nat, h, q, dq, y, tau)
    add_friction(tau, dq, F)
    return 0


class RobustController(CompiledLaw, JointSpaceController):
    """Inverse dynamics on the model plus a robust term against model uncertainty."""

    name = "robust"
    title = "Robust control"
    law = staticmethod(robust_law)
    log_keys = ("w_norm",)

    def __init__(
        self,
        model: Robot,
        kp: float | np.ndarray | None = None,
        kd: float | np.ndarray | None = None,
        rho: float = 10.0,
        eps: float = 0.005,
        p: float | np.ndarray = DEFAULT_P,
        bandwidth_hz: float | None = None,
        damping: float | None = None,
    ) -> None:
        """Gains ``kp``, ``kd`` (default 50 and 150, the seed's), or from ``bandwidth_hz`` and
        ``damping`` (:meth:`scara.control.tuning.Bandwidth.acceleration_gains`)."""
        super().__init__(model)
        n = model.model.nv
        self.request = bandwidth(bandwidth_hz, damping, "robust controller")
        either({"kp": kp, "kd": kd}, self.request, "robust controller")
        if self.request is not None:
            kp, kd = self.request.acceleration_gains()
        kp, kd = (
            (DEFAULT_GAINS["kp"] if kp is None else kp),
            (DEFAULT_GAINS["kd"] if kd is None else kd),
        )
        self.kp = diagonal_gain(kp, n, "KP", arg="kp")
        self.kd = diagonal_gain(kd, n, "KD", arg="kd")
        self.rho = gain_scalar(rho, "rho", unit="[rad/s^2 or m/s^2]")
        if self.rho < 0:
            raise GainError(f"rho must be >= 0 [rad/s^2 or m/s^2], got {rho!r}")
        self.eps = gain_scalar(eps, "eps (boundary layer)")
        if self.eps <= 0:
            raise GainError(f"eps (boundary layer) must be > 0, got {eps!r}")
        pv = diagonal_gain(p, 2 * n, "P", arg="p")  # p I, or the diagonal of P: > 0
        self.P = np.diag(pv)
        I, Z = np.eye(n), np.zeros((n, n))
        self.H = np.block([[Z, I], [-np.diag(self.kp), -np.diag(self.kd)]])
        self.Q = solve_continuous_lyapunov(self.H.T, -self.P)
        self.Q = 0.5 * (self.Q + self.Q.T)
        if not (np.isfinite(self.Q).all() and np.linalg.eigvalsh(self.Q).min() > 0):
            raise GainError(
                f"robust controller: no positive definite Lyapunov solution Q for KP = "
                f"{self.kp.tolist()}, KD = {self.kd.tolist()} and p = {p!r} (gains too small "
                "or too far apart for double precision)"
            )
        self.DtQ = self.Q[n:, :]  # D^T Q: z = D^T Q [e; de]
        self.Q21, self.Q22 = self.DtQ[:, :n].copy(), self.DtQ[:, n:].copy()

    def effective_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """KP and KD plus the linear gains of w inside the boundary layer (diagonals)."""
        g = self.rho / self.eps
        return self.kp + g * np.diag(self.Q21), self.kd + g * np.diag(self.Q22)

    def check_gains(self) -> None:
        """The effective gains inside the boundary layer (:meth:`effective_gains`) in the
        sampled loop, with the sensors' delay and filter
        (:func:`scara.control.base.check_acceleration_gains`)."""
        kp_eff, kd_eff = self.effective_gains()
        check_acceleration_gains(kp_eff, kd_eff, self.dt, f"robust controller (eps = {self.eps:g})",
                                 self.sampled_loop())  # fmt: skip

    def _after_prepare(self) -> None:
        self.w_norm = np.zeros(len(self.t))
        # the compiled law's arguments: the reference stack R = [q_d, dq_d, ddq_d] and y
        self._R = np.hstack([self.q_d, self.dq_d, self.ddq_d])
        self._y = np.zeros(self.model.model.nv)
        self._z = np.zeros(self.model.model.nv)
        self._F = self.friction_model()
        DtQ = np.ascontiguousarray(self.DtQ)
        self._native = NativeModel(self.model)
        nat, h = self._native.nat, self._native.h
        self._ctx = (nat, h, self._R, DtQ, self.kp, self.kd, float(self.rho), float(self.eps),
                     self._z, self._y, self.w_norm, self._F)  # fmt: skip

    def logs(self) -> dict[str, np.ndarray]:
        return {"w_norm": self.w_norm}

    def columns_per_step(self) -> int:
        return super().columns_per_step() + 1  # w_norm

    def gains(self) -> dict[str, object]:
        return {
            "KP": self.kp.tolist(),
            "KD": self.kd.tolist(),
            "rho": self.rho,
            "eps": self.eps,
            "P": float(self.P[0, 0]),
            **(
                {}
                if self.request is None
                else {"bandwidth_hz": self.request.bandwidth_hz, "damping": self.request.damping}
            ),
        }

    @classmethod
    def log_columns(cls, nv: int) -> int:
        return 1  # w_norm

    @classmethod
    def metrics(cls, run) -> dict[str, object]:
        """How often z left the boundary layer (||w|| = rho): the robust term switching."""
        rho = float(run.gains.get("rho", 0.0))
        w = run.logs.get("w_norm")
        outside = float(np.mean(w >= rho * (1 - 1e-12))) if rho and w is not None else 0.0
        return {"outside_boundary_layer_fraction": outside}
