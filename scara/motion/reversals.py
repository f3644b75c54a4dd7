"""Chatter and saturation of a run's torque, per joint, as numbers.

:func:`torque_reversals` counts how often each joint's applied torque changes sign per
second, between samples beyond :data:`REVERSAL_DEAD_BAND` of its effort limit (a reversal is
then a swing of at least a fifth of the limit), and the fraction of the samples at the limit.
The report's words on them (thresholds, ranking) are the presentation layer's
(:mod:`scara.views.chatter`).
"""

from __future__ import annotations

import numpy as np

#: [-] of the effort limit: torque within it has no sign
REVERSAL_DEAD_BAND = 0.1


def torque_reversals(run) -> dict[str, list[float]]:
    """Chatter and saturation per joint: ``torque_sign_changes_per_s``, the applied torque's
    sign changes per second counted between samples beyond :data:`REVERSAL_DEAD_BAND` of the
    effort limit, and ``time_at_limit_fraction``, the fraction of samples with the applied
    torque at its limit (within 0.1 %)."""
    tau, limit = np.asarray(run.tau), np.asarray(run.effort_limit, dtype=float)
    span = float(run.t[-1] - run.t[0]) or 1.0
    changes = []
    for i in range(tau.shape[1]):
        s = np.sign(tau[:, i])[np.abs(tau[:, i]) > REVERSAL_DEAD_BAND * limit[i]]
        changes.append(float(np.count_nonzero(s[1:] != s[:-1])) / span)
    at_limit = np.mean(np.abs(tau) >= (1.0 - 1e-3) * limit, axis=0)
    return {
        "torque_sign_changes_per_s": changes,
        "time_at_limit_fraction": [float(v) for v in at_limit],
    }
