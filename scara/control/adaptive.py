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
from numba import njit

from scara.control.base import (
    STABILITY_MARGIN,
    JointSpaceController,
    check_acceleration_gains,
    diagonal_gain,
)
from scara.dynamics import (
    parameters,
    polarisation_arguments,
    polarised_regressor,
    regressor_terms,
    smallest_diagonal_inertia,
)
from scara.errors import GainError, InputError
from scara.robot import Robot
from scara.validate import as_numbers

DEFAULT_GAMMA = 10.0

#: Rows of the Slotine-Li workspace W (nv columns): the references, sigma, and the arguments
#: of the two regressors (:func:`scara.dynamics.polarisation_arguments`).
SLOTINE_LI_ROWS = ("dq_r", "ddq_r", "sigma", "v_plus", "v_minus", "half_ddq_r")


@njit(cache=True)
def slotine_li_references(k, R, q, dq, lam, W):
    """``dq_r = dq_d + Lambda e``, ``ddq_r = ddq_d + Lambda de``, ``sigma = dq_r - dq`` at
    step k (e = q_d - q, de = dq_d - dq), and the regressors' arguments, into the rows of W
    (:data:`SLOTINE_LI_ROWS`). R: (N, 3 n), R[k] = [q_d, dq_d, ddq_d]; lam: (n,) Lambda."""
    n = q.size
    q_d, dq_d, ddq_d = R[k, :n], R[k, n : 2 * n], R[k, 2 * n :]
    dq_r, ddq_r, sigma = W[0], W[1], W[2]
    for i in range(n):
        dq_r[i] = dq_d[i] + lam[i] * (q_d[i] - q[i])
        ddq_r[i] = ddq_d[i] + lam[i] * (dq_d[i] - dq[i])
        sigma[i] = dq_r[i] - dq[i]
    polarisation_arguments(dq, dq_r, ddq_r, W[3], W[4], W[5])


@njit(cache=True)
def slotine_li_update(k, Yp, Ym, W, kd, P, pi_log, Y):
    """``u = Y pi^ + KD sigma`` (returned) and ``pi^ += dt K_pi^-1 Y^T sigma``.

    Y = Y(q, dq, dq_r, ddq_r) is polarised from the two Pinocchio regressors Yp, Ym into the
    workspace Y (:func:`scara.dynamics.polarised_regressor`); W holds dq_r, ddq_r, sigma
    (:func:`slotine_li_references`); kd: (n,) KD; P = [pi^; dt K_pi^-1] (2, n_par), pi^
    updated in place by explicit Euler and logged (before the update) in pi_log[k].
    """
    dq_r, ddq_r, sigma = W[0], W[1], W[2]
    polarised_regressor(Yp, Ym, dq_r, ddq_r, Y)
    nv, npar = Y.shape
    pi_hat, dt_gamma = P[0], P[1]
    pi_log[k] = pi_hat
    u = np.empty(nv)
    for i in range(nv):
        s = 0.0
        for j in range(npar):
            s += Y[i, j] * pi_hat[j]
        u[i] = s + kd[i] * sigma[i]
    for j in range(npar):
        g = 0.0  # (Y^T sigma)_j
        for i in range(nv):
            g += Y[i, j] * sigma[i]
        pi_hat[j] = pi_hat[j] + dt_gamma[j] * g
    return u


class AdaptiveController(JointSpaceController):
    """Slotine-Li adaptive controller; records the parameter estimates pi^(t)."""

    name = "adaptive"
    title = "Adaptive control (Slotine-Li)"
    log_keys = ("pi_hat",)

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
        check_slotine_li_gains(self.lam, self.kd, self.b_min, self.dt)
        n, n_par = self.model.model.nv, len(self.pi0)
        # the compiled law's arguments: the reference stack R = [q_d, dq_d, ddq_d], the
        # workspace W (rows SLOTINE_LI_ROWS), P = [pi^; dt K_pi^-1] and the regressor Y
        self._R = np.hstack([self.q_d, self.dq_d, self.ddq_d])
        self._W = np.zeros((len(SLOTINE_LI_ROWS), n))
        self._P = np.vstack([self.pi0, self.dt * self.gamma])
        self.pi_hat = self._P[0]  # the current estimate (a view, updated in place)
        self.pi_log = np.zeros((len(self.t), n_par))
        self._Y = np.zeros((n, n_par))
        W = self._W
        # what a step touches, in one tuple: one attribute lookup per step (v_plus, v_minus
        # and ddq_r / 2 are rows of W, the regressors' arguments)
        self._hot = (self.model.model, self.data, self._R, self.lam, self.kd, W, W[3], W[4],
                     W[5], np.zeros(n), self._P, self.pi_log, self._Y)  # fmt: skip

    def torque(self, k: int, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """u = Y pi^ + KD sigma, pi^ updated: :func:`slotine_li_references`, the two
        Pinocchio regressors, then :func:`slotine_li_update`."""
        m, d, R, lam, kd, W, v_plus, v_minus, half_ddq_r, zero, P, pi_log, Y = self._hot
        slotine_li_references(k, R, q, dq, lam, W)
        Yp, Ym = regressor_terms(m, d, q, v_plus, v_minus, half_ddq_r, zero)
        return slotine_li_update(k, Yp, Ym, W, kd, P, pi_log, Y)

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

    @classmethod
    def log_columns(cls, nv: int) -> int:
        return 12 * nv  # pi_hat: 10 inertial parameters, armature and friction per joint

    @classmethod
    def figures(cls, runs: dict, model: Robot, prefix: str) -> list[tuple[str, str, object]]:
        from scara import plots
        from scara.dynamics import parameter_names

        out = super().figures(runs, model, prefix)
        names = parameter_names(model)
        for name, run in runs.items():
            file = f"{prefix}_parameters.png" if len(runs) == 1 else f"{name}_parameters.png"
            caption = f"{cls.title}: parameter estimates" + ("" if len(runs) == 1 else f", {name}")
            out.append((file, caption, plots.parameter_estimate_figure(run, names)))
        return out

    @classmethod
    def report(cls, runs: dict[str, dict], summary: dict) -> list[str]:
        out = []
        payload = summary.get("study", {}).get("payload_kg", 0.0)
        why = " as the estimates take up the payload" if payload else ""
        for name, m in runs.items():
            thirds = m["max_position_error_by_third_m"]
            who = "" if len(runs) == 1 else f" ({name})"
            out += [
                f"**Conclusion{who}.** The maximum position error falls from {thirds[0]:.3g} m in "
                f"the first third of the run to {thirds[-1]:.3g} m in the last{why}.",
                "",
            ]
        return out


def check_slotine_li_gains(lam, kd, b_min, dt: float) -> None:
    """The Slotine-Li loop's sampled-data stability estimate at ``dt``, with Lambda.

    With the model matched, ``B (ddq_r - ddq) + KD sigma = 0`` (Coriolis terms left out), and
    ``sigma = e' + Lambda e``, ``ddq_r = ddq_d + Lambda e'``: per joint ``e'' + (KD / B_ii +
    Lambda) e' + (KD Lambda / B_ii) e = 0``. Its effective acceleration-level gains, at the
    smallest diagonal inertia B_ii (the largest gains), go through the robust controller's
    check (:func:`scara.control.base.check_acceleration_gains`: the torque held over ``dt``,
    the same margin). The check of KD alone comes first in :meth:`AdaptiveController.prepare`;
    this one adds Lambda, which otherwise shows only as a diverging run.

    Raises:
        GainError: names the joint's effective gains and the largest stable value.
    """
    lam, kd, b = (np.asarray(v, dtype=float) for v in (lam, kd, b_min))
    with np.errstate(over="ignore", invalid="ignore"):
        kp_eff = kd * lam / b
        kd_eff = kd / b + lam
    check_acceleration_gains(
        kp_eff,
        kd_eff,
        dt,
        "adaptive controller (effective gains KD Lambda / B_ii, KD / B_ii + Lambda)",
    )
