"""Adaptive control, Slotine-Li (Siciliano et al., sec. 8.5.4; seed section 6.3).

``dq_r = dq_d + Lambda e``, ``sigma = dq_r - dq``,
``u = Y(q, dq, dq_r, ddq_r) pi^ + KD sigma``, ``d(pi^)/dt = K_pi^-1 Y^T sigma``,
with Y the regressor of :func:`scara.dynamics.regressor` and pi^ integrated by explicit
Euler at the control rate.

Choice of K_pi (:data:`DEFAULT_GAMMA`, K_pi^-1 = gamma I): for a mass-like parameter whose
regressor entry is gravity g, the estimate obeys d(m^)/dt = gamma g^2 (m - m^) / KD, a first
order lag with time constant KD / (gamma g^2). With KD = 1250 and gamma = 10 it is 1.3 s,
short against the 60 s path and long against the 1 ms step, so the discrete update stays
smooth. The sampled loop on joint i goes unstable near KD dt / B_ii = 2; KD is refused above
that estimate divided by the margin, with B_ii the smallest diagonal inertia over the joint
range.
"""

from __future__ import annotations

import numpy as np

from scara import _kernels
from scara.control.base import STABILITY_MARGIN, JointSpaceController, diagonal_gain
from scara.dynamics import POLAR_C, mass_matrix, parameters, regressor_terms
from scara.errors import GainError, InputError
from scara.robot import Robot
from scara.validate import as_numbers

DEFAULT_GAMMA = 10.0


def smallest_diagonal_inertia(model: Robot, n_samples: int = 200, seed: int = 0) -> np.ndarray:
    """min over sampled configurations of each B_ii (armature included) [kg m^2 or kg]."""
    rng = np.random.default_rng(seed)
    qs = rng.uniform(model.q_lower, model.q_upper, size=(n_samples, model.nq))
    qs[0] = np.where(model.joint_kind_array() == "P", model.q_lower, 0.0)
    return np.min([np.diag(mass_matrix(model, q)) for q in qs], axis=0)


class AdaptiveController(JointSpaceController):
    """Slotine-Li adaptive controller; records the parameter estimates pi^(t)."""

    name = "adaptive"

    def __init__(
        self,
        model: Robot,
        lam: float | np.ndarray = 1.0,
        kd: float | np.ndarray = 1250.0,
        gamma: float | np.ndarray = DEFAULT_GAMMA,
        pi0: np.ndarray | None = None,
    ) -> None:
        super().__init__(model)
        n = model.model.nv
        self.lam = diagonal_gain(lam, n, "Lambda", arg="lam")
        self.kd = diagonal_gain(kd, n, "KD", arg="kd")
        n_par = len(parameters(model))
        try:
            self.pi0 = (
                parameters(model)
                if pi0 is None
                else as_numbers(pi0, (n_par,), "pi0 (scara.dynamics.parameters)").copy()
            )
        except InputError as exc:
            raise GainError(str(exc)) from None
        self.gamma = diagonal_gain(gamma, len(self.pi0), "K_pi^-1", arg="gamma")
        self.b_min = smallest_diagonal_inertia(model)

    def _after_prepare(self) -> None:
        limit = 2.0 / STABILITY_MARGIN
        ratio = self.kd * self.dt / self.b_min
        bad = np.flatnonzero(ratio >= limit)
        if bad.size:
            i = int(bad[0])
            raise GainError(
                f"adaptive controller: KD = {self.kd[i]:g} on joint {self.model.joint_names[i]!r} "
                f"is beyond the sampled-data estimate KD dt / B_ii = {ratio[i]:.3g} (unstable near 2, "
                f"B_ii >= {self.b_min[i]:.4g}); with the {STABILITY_MARGIN:g}x margin the largest "
                f"stable KD is {limit * self.b_min[i] / self.dt:.4g}"
            )
        n, n_par = self.model.model.nv, len(self.pi0)
        # data of the compiled law (scara._kernels): references R = [q_d, dq_d, ddq_d],
        # workspace W (rows SLOTINE_LI_ROWS), P = [pi^; dt K_pi^-1]
        self._R = np.hstack([self.q_d, self.dq_d, self.ddq_d])
        self._W = np.zeros((len(_kernels.SLOTINE_LI_ROWS), n))
        self._W[6], self._W[7] = self.lam, self.kd
        self._P = np.vstack([self.pi0, self.dt * self.gamma])
        self.pi_hat = self._P[0]  # the current estimate (a view, updated in place)
        self.pi_log = np.zeros((len(self.t), n_par))
        self._zero = np.zeros(n)
        W = self._W
        # what a step touches, in one tuple: one attribute lookup per step (v_plus, v_minus
        # and ddq_r / 2 are rows of W, the regressors' arguments)
        self._hot = (self.model.model, self.data, self._R, W, W[3], W[4], W[5], self._zero,
                     self._P, self.pi_log)  # fmt: skip

    def torque(self, k: int, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        m, d, R, W, v_plus, v_minus, half_ddq_r, zero, P, pi_log = self._hot
        _kernels.slotine_li_references(k, q, dq, R, W, POLAR_C)
        Yp, Ym = regressor_terms(m, d, q, v_plus, v_minus, half_ddq_r, zero)
        return _kernels.slotine_li_update(k, Yp, Ym, W, P, pi_log)

    def logs(self) -> dict[str, np.ndarray]:
        return {"pi_hat": self.pi_log}

    def columns_per_step(self) -> int:
        return super().columns_per_step() + len(self.pi0)  # pi_log

    def gains(self) -> dict[str, object]:
        return {
            "Lambda": self.lam.tolist(),
            "KD": self.kd.tolist(),
            "K_pi_inv": float(self.gamma[0]),
        }
