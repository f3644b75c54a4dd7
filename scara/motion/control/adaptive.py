"""Adaptive control, Slotine-Li (Siciliano et al., sec. 8.5.4; seed section 6.3).

``dq_r = dq_d + Lambda e``, ``sigma = dq_r - dq``,
``u = Y(q, dq, dq_r, ddq_r) pi^ + KD sigma``, ``d(pi^)/dt = K_pi^-1 Y^T sigma``,
with Y the regressor of :func:`scara.dynamics.regressor` and pi^ integrated by explicit
Euler at the control rate.

Choice of K_pi (:data:`DEFAULT_GAMMA`, K_pi^-1 = gamma I). With the plant's parameters pi
and the error pi~ = pi^ - pi, the plant ``B ddq + C dq + F_v dq + g = u`` and
``Y pi = B ddq_r + C dq_r + F_v dq_r + g`` give the closed loop

    B sigma' + (C + F_v + KD) sigma = -Y pi~,        pi~' = K_pi^-1 Y^T sigma.

sigma settles in B_ii / KD (at most 15 ms along the seed path), fast against the
adaptation, so on the adaptation's time scale sigma ~ -(KD + F_v)^-1 Y pi~. The torque sees
pi~ only through the base parameters (:func:`scara.dynamics.base_parameters`: ``Y pi = Y_b pi_b`` with
``pi_b = pi[independent] + beta pi[dependent]``, ``Y_b = Y[:, independent]``,
``Y[:, dependent] = Y_b beta``), and the law moves them as

    pi~_b' = gamma (I + beta beta^T) Y_b^T sigma
           ~ -gamma (I + beta beta^T) Y_b^T (KD + F_v)^-1 Y_b pi~_b,

closed in pi~_b: the base errors decay with the rates of this matrix averaged along the path
(:func:`estimate_study` computes each one's own time constant, the others held right), and
the other coordinates pi[dependent] only follow (pi~_dep' = gamma beta^T Y_b^T sigma), by a
change fixed by the gains, not by the data. The payload is a point mass on the last body (at
the flange, the origin of joint 4's frame), so it changes one base parameter, m3 + m4 (the
quill's and the flange's masses have the same column of Y): its row of beta holds a 1 for
m4, hence the factor 1 + 1 = 2, and its column is g + ddq_r3 on the quill (the arm's rows add
little), so its time constant is

    tau(m3 + m4) ~ (KD + F_v3) / (2 gamma g^2) = 1251 / (2 * 10 * 9.81^2) = 0.650 s,

not KD / (gamma g^2) = 1.3 s (that is one mass alone: here both masses adapt, at the same
rate). Keeping sigma's own dynamics, the quill's loop is B_33 s^2 + (KD + F_v3) s +
2 gamma g^2 = 0, whose slow root, with the plant's B_33 = 5 + 4 + 1.97 = 10.97 kg, is
-1 / 0.641 s. Measured in the seed run (``scara study``, run "adaptive", K_pi^-1 = 10 I):
the error of m^3 + m^4 decays from -3 kg with a log-slope time constant of 0.641 s (fit over
0.5 to 3 s), stays within 1/e of its start from t = 0.648 s on (the start lags by sigma's
build-up, B_33 / KD = 9 ms) and within 10 % from 1.48 s on; the study's predicted own time
constant along the run is 0.650 s. m^3 and m^4 end at 6.5 and 2.5 kg against the true 5 and
4 kg: only their sum is identifiable, and the split is the gains' (half each). The time
constant is short against the 60 s path and long against the 1 ms step, so the discrete
update stays smooth. The other 14 base parameters are excited by the path too, but at these
gains their own time constants are 600 s and longer: they do not adapt within a run.

The sampled loop on joint i goes unstable near KD dt / B_ii = 2; KD is refused above
that estimate divided by the margin, with B_ii the smallest diagonal inertia over the joint
range. The adaptation has its own sampled-data bound, dt (Y K_pi^-1 Y^T)_ii < KD_i
(:func:`check_adaptation_gain`): about gamma = 6440 on the seed path, where the quill's
loop starts to oscillate between 6600 and 7000 in simulation.

Study hooks (:meth:`AdaptiveController.metrics`, :meth:`~AdaptiveController.report`,
:meth:`~AdaptiveController.figures`): the estimates against the plant's true parameters (the
run records its plant), projected onto the base parameters (:func:`estimate_study`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from scara.core.errors import GainError, InputError
from scara.core.validate import as_numbers
from scara.model.dynamics import (
    parameters,
    polarisation_arguments,
    polarised_regressor,
    smallest_diagonal_inertia,
)
from scara.model.native import NativeModel
from scara.model.native.calls import regressor as joint_torque_regressor
from scara.model.robot import Robot
from scara.motion.control.adaptive_checks import (  # noqa: F401 (adaptation_edges: public here)
    adaptation_edges,
    check_adaptation_gain,
    check_slotine_li_gains,
)
from scara.motion.control.base import (
    STABILITY_MARGIN,
    CompiledLaw,
    JointSpaceController,
    diagonal_gain,
)
from scara.motion.control.tuning import (
    DEFAULT_BANDWIDTH_HZ,
    DEFAULT_DAMPING,
    Bandwidth,
    bandwidth,
    either,
    path_inertia,
)

DEFAULT_GAMMA = 10.0

#: Rows of the Slotine-Li workspace W (nv columns): the references, sigma, and the arguments
#: of the two regressors (:func:`scara.dynamics.polarisation_arguments`).
#: Row ``limit``: the actuators' effort limits the adaptation freezes at (0: never); row
#: ``project``, column 0: the smallest pseudo-inertia eigenvalue the estimates are projected
#: onto after each update (0: no projection, :func:`project_physical`); row ``u``: the
#: torque :func:`slotine_li_update` returns (a row, so that the loop allocates nothing).
SLOTINE_LI_ROWS = ("dq_r", "ddq_r", "sigma", "v_plus", "v_minus", "half_ddq_r", "limit",
                   "project", "u")  # fmt: skip

#: [kg m^2, kg m, kg] the smallest eigenvalue of a pseudo-inertia the projection keeps
PROJECTION_FLOOR = 1e-6

#: The seed's gains, the defaults of each when the other is given (lam or kd): with neither,
#: both come from a bandwidth (:mod:`scara.control.tuning`).
SEED_GAINS = {"lam": 1.0, "kd": 1250.0}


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
def adaptive_law(k, q, dq, tau, ctx):
    """u = Y pi^ + KD sigma, pi^ updated: :func:`slotine_li_references`, the two Pinocchio
    regressors (:func:`scara.dynamics.regressor_terms`, through the shim), then
    :func:`slotine_li_update` (the compiled law, :class:`scara.control.base.CompiledLaw`;
    TT, the plant's applied and commanded torque, for the freeze under saturation)."""
    nat, h, R, lam, kd, W, zero, P, pi_log, Y, Yp, Ym, TT = ctx
    slotine_li_references(k, R, q, dq, lam, W)
    joint_torque_regressor(nat, h, q, W[3], W[5], Yp)
    joint_torque_regressor(nat, h, q, W[4], zero, Ym)
    u = slotine_li_update(k, Yp, Ym, W, kd, P, pi_log, Y, TT)
    for i in range(tau.size):
        tau[i] = u[i]
    return 0


@njit(cache=True)
def slotine_li_update(k, Yp, Ym, W, kd, P, pi_log, Y, TT):
    """``u = Y pi^ + KD sigma`` (into W's row ``u``, returned) and
    ``pi^ += dt K_pi^-1 Y^T sigma``, unless the actuators saturate.

    Y = Y(q, dq, dq_r, ddq_r) is polarised from the two Pinocchio regressors Yp, Ym into the
    workspace Y (:func:`scara.dynamics.polarised_regressor`); W holds dq_r, ddq_r, sigma
    (:func:`slotine_li_references`); kd: (n,) KD; P = [pi^; dt K_pi^-1] (2, n_par), pi^
    updated in place by explicit Euler and logged (before the update) in pi_log[k].

    The adaptation freezes (pi^ held) at a step whose torque u exceeds an effort limit (W's
    row ``limit``, where > 0) on some joint, or after a step the plant applied otherwise
    than commanded (TT: (2, N, n) the plant's applied and commanded torque, row k - 1;
    ignored beyond its rows): a saturated actuator does not apply Y pi^, so sigma there
    says nothing of pi~, and integrating it winds the estimates up. With W[7, 0] > 0 the
    updated estimate is projected onto physically consistent parameters
    (:func:`project_physical`, W[7, 0] the floor of the pseudo-inertias' eigenvalues).
    """
    dq_r, ddq_r, sigma = W[0], W[1], W[2]
    polarised_regressor(Yp, Ym, dq_r, ddq_r, Y)
    nv, npar = Y.shape
    pi_hat, dt_gamma = P[0], P[1]
    pi_log[k] = pi_hat
    u = W[8]
    for i in range(nv):
        s = 0.0
        for j in range(npar):
            s += Y[i, j] * pi_hat[j]
        u[i] = s + kd[i] * sigma[i]
    limit = W[6]
    for i in range(nv):
        if limit[i] > 0.0 and abs(u[i]) > limit[i]:
            return u
        if 0 < k <= TT.shape[1] and TT[0, k - 1, i] != TT[1, k - 1, i]:
            return u
    for j in range(npar):
        g = 0.0  # (Y^T sigma)_j
        for i in range(nv):
            g += Y[i, j] * sigma[i]
        pi_hat[j] = pi_hat[j] + dt_gamma[j] * g
    if W[7, 0] > 0.0:
        project_physical(pi_hat, nv, W[7, 0])
    return u


@njit(cache=True)
def project_physical(pi, nv, floor):
    """Project pi (in place) onto physically consistent parameters: each body's
    pseudo-inertia ``J = [[tr(I)/2 1 - I, h], [h^T, m]]`` (:func:`scara.identification.
    consistency.pseudo_inertia`; ``[m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]``) onto the positive
    definite matrices with eigenvalues >= ``floor`` (the nearest in the Frobenius norm of J:
    its eigenvalues clipped), and the armatures and viscous frictions (the last 2 nv) onto
    >= 0. Back from J: m = J_33, h = J[:3, 3], I = tr(S) 1 - S with S = J[:3, :3]."""
    nb = (pi.size - 2 * nv) // 10
    J = np.empty((4, 4))
    for b in range(nb):
        p = pi[10 * b : 10 * b + 10]
        tr = 0.5 * (p[4] + p[6] + p[9])
        J[0, 0], J[1, 1], J[2, 2] = tr - p[4], tr - p[6], tr - p[9]
        J[0, 1] = J[1, 0] = -p[5]
        J[0, 2] = J[2, 0] = -p[7]
        J[1, 2] = J[2, 1] = -p[8]
        for i in range(3):
            J[i, 3] = J[3, i] = p[1 + i]
        J[3, 3] = p[0]
        lam, V = np.linalg.eigh(J)
        if lam[0] >= floor:
            continue
        for i in range(4):
            lam[i] = max(lam[i], floor)
        Jp = (V * lam) @ V.T
        s = Jp[0, 0] + Jp[1, 1] + Jp[2, 2]
        p[0] = Jp[3, 3]
        for i in range(3):
            p[1 + i] = Jp[i, 3]
        p[4], p[6], p[9] = s - Jp[0, 0], s - Jp[1, 1], s - Jp[2, 2]
        p[5], p[7], p[8] = -Jp[0, 1], -Jp[0, 2], -Jp[1, 2]
    for j in range(pi.size - 2 * nv, pi.size):
        pi[j] = max(pi[j], 0.0)


class AdaptiveController(CompiledLaw, JointSpaceController):
    """Slotine-Li adaptive controller; records the parameter estimates pi^(t)."""

    name = "adaptive"
    title = "Adaptive control (Slotine-Li)"
    law = staticmethod(adaptive_law)
    log_keys = ("pi_hat",)

    def __init__(
        self,
        model: Robot,
        lam: float | np.ndarray | None = None,
        kd: float | np.ndarray | None = None,
        gamma: float | np.ndarray = DEFAULT_GAMMA,
        pi0: np.ndarray | None = None,
        antiwindup: bool = True,
        bandwidth_hz: float | None = None,
        damping: float | None = None,
        project: bool = False,
    ) -> None:
        """Gains ``lam`` (Lambda [1/s]) and ``kd`` (KD, torque-level), a missing one taking
        :data:`SEED_GAINS`; with neither, from ``bandwidth_hz`` and ``damping`` (default
        :data:`scara.control.tuning.DEFAULT_BANDWIDTH_HZ`, damping 1): Lambda the slow pole,
        KD_i = B_i times the fast one, B_i the mean B_ii along the reference, set in
        :meth:`prepare`. ``antiwindup``: freeze the adaptation while the actuators saturate
        (:func:`slotine_li_update`). ``project``: keep the estimates physically consistent
        (positive masses, positive definite inertias, armature and friction >= 0) by
        projecting them after every update (:func:`project_physical`)."""
        super().__init__(model)
        n = model.model.nv
        who = "adaptive controller"
        request = bandwidth(bandwidth_hz, damping, who)
        either({"lam": lam, "kd": kd}, request, who)
        if lam is None and kd is None and request is None:
            request = Bandwidth(DEFAULT_BANDWIDTH_HZ, DEFAULT_DAMPING)
        if request is not None:
            request.real_poles(who)  # damping >= 1, said now
        self.request = request
        self._tuned = request is None
        lam = SEED_GAINS["lam"] if lam is None else lam
        kd = SEED_GAINS["kd"] if kd is None else kd
        self.lam = diagonal_gain(lam, n, "Lambda", arg="lam")
        self.kd = diagonal_gain(kd, n, "KD", arg="kd")
        if not isinstance(antiwindup, bool | np.bool_):
            raise GainError(f"antiwindup must be true or false, got {antiwindup!r}")
        self.antiwindup = bool(antiwindup)
        if not isinstance(project, bool | np.bool_):
            raise GainError(f"project must be true or false, got {project!r}")
        self.project = bool(project)
        self._plant_log = np.zeros((2, 0, n))  # until the simulator binds its own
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

    def prepare(self, reference: object, t: np.ndarray) -> None:
        super().prepare(reference, t)
        self._W[7, 0] = PROJECTION_FLOOR if self.project else 0.0

    def tune_gains(self) -> None:
        """With a bandwidth: Lambda = the slow pole, KD_i = B_i times the fast one
        (:meth:`scara.control.tuning.Bandwidth.real_poles`, B_i along the reference)."""
        if self.request is not None:
            slow, fast = self.request.real_poles("adaptive controller")
            n = self.model.model.nv
            self.lam = np.full(n, slow)
            self.kd = fast * path_inertia(self.model, self.q_d)
            self._tuned = True

    def check_gains(self) -> None:
        """KD alone (KD dt / B_ii), the effective gains with Lambda
        (:func:`check_slotine_li_gains`) and the adaptation gain
        (:func:`check_adaptation_gain`), the last two with the sensors' delay and filter."""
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
        loop = self.sampled_loop()
        check_slotine_li_gains(self.lam, self.kd, self.b_min, self.dt, loop)
        check_adaptation_gain(self.model, self.gamma, self.kd, self.dt, self.q_d, self.dq_d,
                              self.ddq_d, self.lam, self.b_min, loop)  # fmt: skip

    def _after_prepare(self) -> None:
        n, n_par = self.model.model.nv, len(self.pi0)
        # the compiled law's arguments: the reference stack R = [q_d, dq_d, ddq_d], the
        # workspace W (rows SLOTINE_LI_ROWS), P = [pi^; dt K_pi^-1] and the regressor Y
        self._R = np.hstack([self.q_d, self.dq_d, self.ddq_d])
        self._W = np.zeros((len(SLOTINE_LI_ROWS), n))
        self._P = np.vstack([self.pi0, self.dt * self.gamma])
        self.pi_hat = self._P[0]  # the current estimate (a view, updated in place)
        self.pi_log = np.zeros((len(self.t), n_par))
        self._Y = np.zeros((n, n_par))
        self._native = NativeModel(self.model)
        nat, h, n_in = self._native.nat, self._native.h, 10 * self.model.model.njoints - 10
        self._ctx = (nat, h, self._R, self.lam, self.kd, self._W, np.zeros(n), self._P,
                     self.pi_log, self._Y, np.zeros((n, n_in)), np.zeros((n, n_in)),
                     self._plant_log)  # fmt: skip

    def bind_plant_log(self, torques: np.ndarray) -> None:
        """The plant's log of applied and commanded torque (2, N, nv), and the effort limits:
        with ``antiwindup`` the adaptation freezes while they saturate."""
        if self.antiwindup:
            self._plant_log = torques
            self._W[6] = self.model.effort_limit
            self._ctx = (*self._ctx[:-1], torques)

    def logs(self) -> dict[str, np.ndarray]:
        return {"pi_hat": self.pi_log}

    def columns_per_step(self) -> int:
        return super().columns_per_step() + len(self.pi0)  # pi_log

    def gains(self) -> dict[str, object]:
        out: dict[str, object] = {"K_pi_inv": float(self.gamma[0]), "antiwindup": self.antiwindup}
        if self.project:
            out["project"] = True
        if self._tuned:
            out = {"Lambda": self.lam.tolist(), "KD": self.kd.tolist(), **out}
        if self.request is not None:
            out.update(bandwidth_hz=self.request.bandwidth_hz, damping=self.request.damping)
        return out

    @classmethod
    def log_columns(cls, nv: int) -> int:
        return 12 * nv  # pi_hat: 10 inertial parameters, armature and friction per joint

    @classmethod
    def metrics(cls, run) -> dict[str, object]:
        """The estimates against the plant's true parameters
        (:meth:`scara.estimates.EstimateStudy.metrics`:
        flat, finite numbers); none when the run does not record its plant or pi^."""
        from scara.model.estimates import estimate_study

        study = estimate_study(run)
        if study is None:
            return {}
        return {**study.metrics(), "pi_projected": int(bool(run.gains.get("project", False)))}
