"""Estimation of the base parameters (and friction) from a measurement log.

The classical offline pipeline (Gautier and Khalil; Swevers et al. 1997):

1. **Filter.** The measured positions and the torques go through the same zero-phase low-
   pass filter, a Butterworth of order :data:`FILTER_ORDER` applied forwards and backwards
   (SciPy's ``sosfiltfilt``), whose cut-off is :data:`CUTOFF_FACTOR` times the excitation's
   bandwidth (its highest harmonic). The filter is what limits a noise-free identification
   (measured on the SCARA's one-period excitation: the largest relative error of a base
   parameter of 1e-2 or more is 1e-6 with a cut-off of 10 times the bandwidth, 4e-9 with 20,
   3e-10 with 40; of the flange's 8e-4 kg m^2 inertia, seen only through the reaction on
   joints 1 and 2, 1.5e-7 at 20), while the estimate's scatter under the default noise is
   the same at 10 and 20. The torque is held over each control period, and filtering it like
   the positions turns the staircase into the torque the plant integrated, except for a
   delay: the staircase of samples held over [t_k, t_k+1) is the band-limited signal through
   the samples delayed by half a period ``h / 2``, which the discrete filter does not know,
   and attenuated by ``sinc(w h / 2)``. Left alone, the delay turns the inertia of each
   joint into a negative viscous friction ``-B w^2 h / 2`` (1 % of joint 4's F_v at 1 kHz)
   and the droop costs 1.5e-6 of the inertias; :func:`held_torque` applies both to the
   filtered torque. The log is padded with its end values (the arm rests before and after).
2. **Differentiate.** Velocities and accelerations are fourth-order central differences of
   the filtered positions (truncation error ``(w h)^4 / 30`` and ``(w h)^4 / 90``).
3. **Decimate.** Every ``r``-th sample is kept, ``r`` such that the rows are about half a
   cut-off period apart (the filtered noise is then nearly uncorrelated from row to row),
   after dropping :data:`TRIM_PERIODS` cut-off periods at each end.
4. **Least squares** on the base parameters (the columns of
   :func:`scara.dynamics.base_parameters` of the regressor), and the Coulomb friction of
   each joint when asked: its column is ``sign(dq_j)`` through the same filter as the
   torque (the friction's jump at a reversal is smeared in the filtered torque; a sharp
   sign against it biased joint 3's 10 N by a quarter), and a joint's equations where it
   moves slower than :data:`SLOW` of its peak speed are left out (it may stick there). The
   residuals of an ordinary least squares give each joint's noise level ``sigma_j``;
   equations whose residual exceeds ``outlier_threshold sigma_j`` are dropped as outliers,
   and weighted least squares with weights ``1 / sigma_j`` gives the estimate and its
   covariance ``s^2 (W^T W)^-1`` (``s^2`` the weighted residual's variance), whence each
   estimate's standard deviation and relative standard deviation ``std / |estimate|``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.signal import butter, sosfiltfilt

from scara.core.errors import InputError
from scara.core.validate import as_scalar
from scara.model import dynamics as dyn
from scara.model.robot import Robot
from scara.motion.identification.measurement import MeasurementLog
from scara.motion.identification.regressor import base_regressor, coulomb_columns, stacked_regressor

CUTOFF_FACTOR = 20.0  # cut-off / excitation bandwidth
FILTER_ORDER = 4
TRIM_PERIODS = 3.0  # cut-off periods dropped at each end
OUTLIER_THRESHOLD = 4.0  # residual / sigma_j above which an equation is an outlier
MIN_ROWS = 10  # decimated samples a log must leave after the filter's ends are dropped
#: with Coulomb friction, equations of a joint slower than this fraction of its peak speed
#: are left out (where the joint may stick, its friction is not F_c sign(dq))
SLOW = 0.05
#: relative standard deviation below which a base parameter counts as well excited
WELL_EXCITED = 0.05


@dataclass
class Filtered:
    """The filtered, differentiated and decimated log: t (n,), q, dq, ddq, tau (n, nv), and
    ``sign_dq`` (n, nv), the sign of the velocity through the same filter (the Coulomb
    friction's regressor column, filtered like the torque it explains)."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    cutoff: float
    decimation: int
    sign_dq: np.ndarray


def _central(x: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Fourth-order central first and second differences of x (N, nv) [rows 2..N-3 valid]."""
    d1, d2 = np.zeros_like(x), np.zeros_like(x)
    a, b, c, d, e = x[:-4], x[1:-3], x[2:-2], x[3:-1], x[4:]
    d1[2:-2] = (a - 8.0 * b + 8.0 * d - e) / (12.0 * h)
    d2[2:-2] = (-a + 16.0 * b - 30.0 * c + 16.0 * d - e) / (12.0 * h * h)
    return d1, d2


def held_torque(x: np.ndarray) -> np.ndarray:
    """The torque the plant integrated, from the filtered samples x (N, nv) of a torque held
    over each period: the zero-order hold's response ``exp(-j w h / 2) sinc(w h / 2)``,
    i.e. x half a period earlier (cubic Lagrange interpolation between samples k-1 and k,
    error ``3 (w h)^4 / 128``), times the hold's droop ``sinc(w h / 2) = 1 - (w h)^2 / 24``
    (a second difference: ``y + (y_k+1 - 2 y_k + y_k-1) / 24``). The first two rows and the
    last are copied."""
    y = x.copy()
    y[2:-1] = (-x[:-3] + 9.0 * x[1:-2] + 9.0 * x[2:-1] - x[3:]) / 16.0
    z = y.copy()
    z[1:-1] = y[1:-1] + (y[2:] - 2.0 * y[1:-1] + y[:-2]) / 24.0
    return z


def log_needed(cutoff: float, dt: float) -> float:
    """The shortest log [s] :func:`filter_log` accepts at this cut-off [Hz] and step [s]."""
    r = max(1, int(1.0 / (2.0 * cutoff * dt)))
    trim = max(3, int(math.ceil(TRIM_PERIODS / (cutoff * dt))))
    return (2 * trim + MIN_ROWS * r) * dt


def filter_log(
    log: MeasurementLog,
    bandwidth: float,
    cutoff: float | None = None,
    decimation: int | None = None,
) -> Filtered:
    """Steps 1 to 3 of the module docstring.

    Args:
        bandwidth: the excitation's highest frequency [Hz].
        cutoff: [Hz] of the filter; default :data:`CUTOFF_FACTOR` times ``bandwidth``.
        decimation: keep every ``decimation``-th sample; default about half a cut-off period.

    Raises:
        InputError: a cut-off at or above the log's Nyquist frequency, or a log too short
            for the filter.
    """
    bandwidth = as_scalar(bandwidth, "bandwidth", positive=True)
    dt = log.dt
    fs = 1.0 / dt
    fc = CUTOFF_FACTOR * bandwidth if cutoff is None else as_scalar(cutoff, "cutoff", positive=True)
    if fc >= 0.5 * fs:
        raise InputError(
            f"the filter's cut-off {fc:g} Hz must be below the log's Nyquist frequency "
            f"{0.5 * fs:g} Hz (a faster log, or a slower excitation)"
        )
    r = max(1, int(fs / (2.0 * fc))) if decimation is None else int(decimation)
    trim = max(3, int(math.ceil(TRIM_PERIODS / (fc * dt))))
    if len(log.t) < 2 * trim + MIN_ROWS * r:
        raise InputError(
            f"the log is too short for a {fc:g} Hz filter: {len(log.t)} samples, at least "
            f"{2 * trim + MIN_ROWS * r} needed"
        )
    sos = butter(FILTER_ORDER, fc, fs=fs, output="sos")
    pad = min(len(log.t) - 1, 3 * trim)
    q = sosfiltfilt(sos, log.q, axis=0, padtype="constant", padlen=pad)
    tau = sosfiltfilt(sos, log.tau, axis=0, padtype="constant", padlen=pad)
    tau = held_torque(tau)
    dq, ddq = _central(q, dt)
    sign = sosfiltfilt(sos, np.sign(dq), axis=0, padtype="constant", padlen=pad)
    keep = np.arange(trim, len(log.t) - trim, r)
    return Filtered(log.t[keep], q[keep], dq[keep], ddq[keep], tau[keep], fc, r, sign[keep])


def base_names(robot: Robot, basis: dyn.BaseParameters) -> list[str]:
    """Each base parameter as the combination of standard parameters it is, e.g.
    ``joint3.m + joint4.m`` (:func:`scara.estimates.base_combinations`)."""
    from scara.model.estimates import base_combinations

    return base_combinations(basis, dyn.parameter_names(robot))


@dataclass
class Estimate:
    """Identified base parameters (then the Coulomb friction of each joint, if asked).

    Attributes:
        names: of the entries of ``theta`` (base combinations, then ``joint.Fc``).
        theta, std, rel_std: the estimate, its standard deviation and ``std / |theta|``.
        theta_ols: the ordinary least-squares estimate (before weights and outliers).
        sigma: (nv,) each joint's residual standard deviation [N m or N].
        residual_rms: (nv,) RMS of the final residual per joint, unweighted [N m or N].
        rows, outliers, slow: equations used, dropped as outliers, and left out as too slow
            for the Coulomb model (:data:`SLOW`; 0 without Coulomb friction).
        condition_number: of the (weighted) regressor the estimate solves.
        basis: the base parameters; ``coulomb``: whether friction columns were added.
        filtered: what the regression used.
        covariance: of ``theta``.
    """

    names: list[str]
    theta: np.ndarray
    std: np.ndarray
    rel_std: np.ndarray
    theta_ols: np.ndarray
    sigma: np.ndarray
    residual_rms: np.ndarray
    rows: int
    outliers: int
    condition_number: float
    basis: dyn.BaseParameters
    coulomb: bool
    slow: int = 0
    filtered: Filtered | None = field(default=None, repr=False)
    covariance: np.ndarray | None = field(default=None, repr=False)

    @property
    def base(self) -> np.ndarray:
        """The base parameters alone."""
        return self.theta[: self.basis.rank]

    @property
    def coulomb_friction(self) -> np.ndarray | None:
        return self.theta[self.basis.rank :] if self.coulomb else None

    def well_excited(self, threshold: float = WELL_EXCITED) -> np.ndarray:
        """Mask of the entries whose relative standard deviation is below ``threshold``."""
        return self.rel_std < threshold

    def torque(self, robot: Robot, q, dq, ddq, sign_dq=None) -> np.ndarray:
        """(N, nv) the torque the identified model predicts along (q, dq, ddq); ``sign_dq``
        (N, nv) replaces ``sign(dq)`` in the Coulomb term (e.g. :attr:`Filtered.sign_dq`,
        to compare with a filtered torque)."""
        W = base_regressor(stacked_regressor(robot, q, dq, ddq), self.basis)
        if self.coulomb:
            S = np.sign(np.asarray(dq)) if sign_dq is None else np.asarray(sign_dq)
            W = np.hstack([W, coulomb_columns(S)])
        return (W @ self.theta).reshape(-1, robot.model.nv)


def _lstsq(W: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.linalg.lstsq(W, y, rcond=None)[0]


def _regressor(robot: Robot, f: Filtered, basis: dyn.BaseParameters, coulomb: bool) -> np.ndarray:
    """The base regressor stacked over the filtered log (n nv, p), then the Coulomb columns
    (the filtered ``sign(dq)``) if ``coulomb``.

    Raises:
        InputError: the regressor is rank-deficient.
    """
    W = base_regressor(stacked_regressor(robot, f.q, f.dq, f.ddq), basis)
    if coulomb:
        W = np.hstack([W, coulomb_columns(f.sign_dq)])
    p = W.shape[1]
    rank = np.linalg.matrix_rank(W)
    if rank < p:
        raise InputError(
            f"the log excites {rank} of the {p} parameters: the regressor is rank-deficient "
            "(a richer excitation is needed)"
        )
    return W


def _joint_rms(r: np.ndarray, joint: np.ndarray, nv: int) -> np.ndarray:
    """(nv,) the RMS of each joint's entries of the stacked ``r`` (``joint`` their joints)."""
    return np.array([np.sqrt(np.mean(r[joint == j] ** 2)) for j in range(nv)])


def _sigmas(res: np.ndarray, keep: np.ndarray, y: np.ndarray, joint: np.ndarray,
            nv: int, p: int) -> np.ndarray:  # fmt: skip
    """(nv,) each joint's residual standard deviation over the kept equations (``p / nv``
    degrees of freedom taken per joint), at least 1e-15 of its torque's RMS (or of 1)."""
    s = np.zeros(nv)
    for j in range(nv):
        rj = res[keep & (joint == j)]
        dof = max(1.0, rj.size - p / nv)
        s[j] = math.sqrt(float(rj @ rj) / dof)
    scale = _joint_rms(y, joint, nv)
    return np.maximum(s, 1e-15 * np.maximum(scale, 1.0))


def _ordinary(W: np.ndarray, y: np.ndarray, dq: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(theta_ols, keep): ordinary least squares, on the equations of joints moving faster
    than :data:`SLOW` of their peak speed if ``dq`` (n, nv) is given (with Coulomb friction:
    near a reversal the plant may stick, and sign(dq) says nothing of its friction)."""
    if dq is None:
        return _lstsq(W, y), np.ones(y.size, bool)
    speed = np.abs(dq)
    keep = (speed > SLOW * speed.max(axis=0)).ravel()
    return _lstsq(W[keep], y[keep]), keep


def _noise(W: np.ndarray, y: np.ndarray, theta_ols: np.ndarray, keep: np.ndarray,
           joint: np.ndarray, nv: int, outlier_threshold: float) -> np.ndarray:  # fmt: skip
    """(nv,) sigma_j from the residuals of ``theta_ols``; if ``outlier_threshold`` is finite,
    the equations whose residual exceeds it times sigma_j are dropped from ``keep`` (in
    place) and sigma_j is that of a least squares on the rest."""
    p = W.shape[1]
    res = y - W @ theta_ols
    sigma = _sigmas(res, keep, y, joint, nv, p)
    if math.isfinite(outlier_threshold):
        keep &= np.abs(res) <= outlier_threshold * sigma[joint]
        theta_ols_kept = _lstsq(W[keep], y[keep])
        sigma = _sigmas(y - W @ theta_ols_kept, keep, y, joint, nv, p)
    return sigma


class _Fit(NamedTuple):
    """Weighted least squares on the kept equations.

    Attributes:
        theta, std, rel_std: the estimate, its standard deviation and ``std / |theta|``.
        covariance: ``s^2 (W^T W)^-1`` of the weighted regressor ``Ww``.
        Ww: the weighted regressor of the kept equations.
    """

    theta: np.ndarray
    std: np.ndarray
    rel_std: np.ndarray
    covariance: np.ndarray
    Ww: np.ndarray


def _weighted(W: np.ndarray, y: np.ndarray, keep: np.ndarray, w: np.ndarray) -> _Fit:
    """Least squares on the equations ``keep`` of ``W theta = y``, each weighted by ``w``."""
    p = W.shape[1]
    Ww, yw = W[keep] * w[keep, None], y[keep] * w[keep]
    theta = _lstsq(Ww, yw)
    rw = yw - Ww @ theta
    s2 = float(rw @ rw) / max(1, keep.sum() - p)
    cov = s2 * np.linalg.pinv(Ww.T @ Ww)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(divide="ignore"):
        rel = np.where(theta != 0, std / np.abs(theta), np.inf)
    return _Fit(theta, std, rel, cov, Ww)


def estimate(
    robot: Robot,
    log: MeasurementLog,
    bandwidth: float,
    basis: dyn.BaseParameters | None = None,
    coulomb: bool = False,
    weighted: bool = True,
    outlier_threshold: float = OUTLIER_THRESHOLD,
    cutoff: float | None = None,
) -> Estimate:
    """Identify the base parameters of ``robot``'s structure from ``log`` (module docstring).

    Args:
        robot: the nominal model: only its structure (kinematics, which parameters combine)
            is used, never its parameter values.
        bandwidth: the excitation's highest frequency [Hz] (sets the filter).
        coulomb: also identify each joint's Coulomb friction.
        weighted: weighted least squares with per-joint weights (else ordinary).
        outlier_threshold: residuals above this many sigma_j are dropped (inf: none).

    Raises:
        InputError: the log does not fit the robot, or the regressor is rank-deficient
            (the log does not excite every base parameter).
    """
    nv = robot.model.nv
    if log.q.shape[1] != nv:
        raise InputError(f"the log has {log.q.shape[1]} joints, the robot {nv}")
    basis = dyn.base_parameters(robot) if basis is None else basis
    f = filter_log(log, bandwidth, cutoff)
    W = _regressor(robot, f, basis, coulomb)
    y = f.tau.ravel()
    joint = np.tile(np.arange(nv), len(f.t))
    theta_ols, keep = _ordinary(W, y, f.dq if coulomb else None)
    slow = int((~keep).sum())
    sigma = _noise(W, y, theta_ols, keep, joint, nv, outlier_threshold)
    w = 1.0 / sigma[joint] if weighted else np.ones(y.size)
    fit = _weighted(W, y, keep, w)
    names = base_names(robot, basis) + ([f"{j}.Fc" for j in robot.joint_names] if coulomb else [])
    return Estimate(
        names=names,
        theta=fit.theta,
        std=fit.std,
        rel_std=fit.rel_std,
        theta_ols=theta_ols,
        sigma=sigma,
        residual_rms=_joint_rms(y - W @ fit.theta, joint, nv),
        rows=int(keep.sum()),
        outliers=int((~keep).sum()) - slow,
        slow=slow,
        condition_number=float(np.linalg.cond(fit.Ww)),
        basis=basis,
        coulomb=coulomb,
        filtered=f,
        covariance=fit.covariance,
    )
