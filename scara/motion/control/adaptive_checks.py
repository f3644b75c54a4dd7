"""The Slotine-Li controller's sampled-data checks (:mod:`scara.control.adaptive`): the loop
with Lambda (:func:`check_slotine_li_gains`) and the adaptation gain
(:func:`check_adaptation_gain`), both with the sensors' delay and velocity filter when the
run has them (:class:`~scara.control.base.SampledLoop`).
"""

from __future__ import annotations

import numpy as np

from scara.core.errors import GainError
from scara.model.robot import Robot
from scara.motion.control.base import STABILITY_MARGIN, SampledLoop, check_acceleration_gains
from scara.motion.gains import sampled_loop_radius, stability_edge

#: Reference samples at which :func:`check_adaptation_gain` evaluates the regressor.
ADAPTATION_SAMPLES = 256


def check_adaptation_gain(
    model: Robot, gamma, kd, dt: float, q_d, dq_d, ddq_d, lam=None, b_min=None, loop=None
) -> None:
    """The adaptation's sampled-data stability estimate along the reference.

    Linearised with Y frozen and z = Y pi~, one control step of the closed loop
    (``B sigma' = -KD sigma - z`` with the torque held, ``z' = Y K_pi^-1 Y^T sigma`` by
    explicit Euler) is, per joint with a = (Y K_pi^-1 Y^T)_ii and b = B_ii,

        sigma+ = (1 - dt KD / b) sigma - (dt / b) z,     z+ = z + dt a sigma,

    whose eigenvalues' product is 1 - dt KD / b + dt^2 a / b: the pair leaves the unit
    circle when dt a = KD, whatever b (the other Jury condition is the check of KD alone).
    a is largest where the regressor is (gravity on the quill: 2 g^2 gamma, the two masses
    on it); it is taken at :data:`ADAPTATION_SAMPLES` samples of the reference, and
    ``dt a`` must stay below KD with the gains' margin. On the seed path the estimate is
    gamma = 6444 (quill), and simulation oscillates from between 6600 and 7000 on.

    With the sensors' delay or velocity filter (``loop``, a
    :class:`~scara.control.base.SampledLoop`; then ``lam`` and ``b_min`` are needed) the
    pair above is not the loop any more: the torque and the update read sigma as measured.
    The check is then the whole discrete loop per joint, :func:`scara.gains.sampled_loop_matrix`
    with e'' = -(KD / b + Lambda) e'_m - (KD Lambda / b) e_m - z / b and
    z+ = z + dt a (e'_m + Lambda e_m), b = B_ii at its smallest, its spectral radius < 1
    with a times the margin; the largest gamma is found by bisection. With one period of
    delay and the 100 Hz filter the seed path's bound drops from 6444 to about 4000.

    Raises:
        GainError: names the joint, the estimate and the largest gamma that passes.
    """
    from scara.model.dynamics import regressor

    gamma, kd = np.asarray(gamma, dtype=float), np.asarray(kd, dtype=float)
    n = len(q_d)
    a = np.zeros(len(kd))
    for k in np.unique(np.linspace(0, n - 1, min(n, ADAPTATION_SAMPLES)).astype(int)):
        Y = regressor(model, q_d[k], dq_d[k], dq_d[k], ddq_d[k])
        with np.errstate(over="ignore", invalid="ignore"):
            a = np.maximum(a, (Y * Y) @ gamma)
    loop = loop or SampledLoop()
    with np.errstate(over="ignore", invalid="ignore"):
        if loop == SampledLoop():
            ratio = STABILITY_MARGIN * dt * a / kd  # < 1 to pass
        else:
            ratio = STABILITY_MARGIN / adaptation_edges(a, kd, lam, b_min, dt, loop)
    bad = np.flatnonzero(~(ratio < 1.0))
    if bad.size:
        i = int(bad[np.argmax(ratio[bad])]) if np.isfinite(ratio[bad]).all() else int(bad[0])
        scale = 1.0 / ratio[i] if np.isfinite(ratio[i]) and ratio[i] > 0 else 0.0
        largest = (
            f"the largest gamma that passes is {float(gamma[0]) * scale:.4g}"
            if np.all(gamma == gamma[0])
            else f"scale K_pi^-1 by at most {scale:.3g}"
        )
        raise GainError(
            f"adaptive controller: K_pi^-1 (gamma) = {_gains_text(gamma)} is beyond the "
            f"adaptation's sampled-data estimate{loop.describe()} on joint "
            f"{model.joint_names[i]!r}: dt (Y K_pi^-1 Y^T)_ii = {dt * a[i]:.4g} along the "
            f"reference against KD = {kd[i]:g} (unstable from {1.0 / ratio[i] * STABILITY_MARGIN:.3g} "
            f"times this gamma); with the {STABILITY_MARGIN:g}x margin {largest}"
        )


def adaptation_edges(a, kd, lam, b_min, dt: float, loop: SampledLoop) -> np.ndarray:
    """Per joint, the factor on ``a`` = (Y K_pi^-1 Y^T)_ii at which the discrete loop with
    the sensors (:func:`scara.gains.sampled_loop_matrix`, b = ``b_min``) turns unstable
    (inf where dt a < 1e-9 KD: no adaptation to speak of on that joint)."""
    out = np.full(len(kd), np.inf)
    for i in range(len(kd)):
        b, d, lm = float(b_min[i]), float(kd[i]), float(lam[i])
        if not dt * a[i] > 1e-9 * d:  # no adaptation to speak of: its root rounds to 1
            continue

        def radius(s: float, i=i, b=b, d=d, lm=lm) -> float:
            return sampled_loop_radius(d * lm / b, d / b + lm, dt, loop.delay, loop.filter_a,
                                       s * float(a[i]), lm, 1.0 / b)  # fmt: skip

        out[i] = stability_edge(radius)
    return out


def _gains_text(g: np.ndarray) -> str:
    return f"{g[0]:g}" if np.all(g == g[0]) else f"{g.min():g} to {g.max():g}"


def check_slotine_li_gains(lam, kd, b_min, dt: float, loop: SampledLoop | None = None) -> None:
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
        loop,
    )
