"""Chatter and saturation in words: when a run's torque reverses too often or rides its limit.

From a run's metrics (:func:`scara.study.control_metrics`):

* ``torque_sign_changes_per_s``: per joint, how often the applied torque changes sign per
  second, counted between samples beyond a dead band of :data:`DEAD_BAND` of the effort
  limit: a reversal is a swing of at least a fifth of the limit (the jitter that sensor
  noise drives through a stiff loop about a small torque does not count);
* ``time_at_limit_fraction``: per joint, the fraction of the samples at which the applied
  torque is at its effort limit (within 0.1 %).

A run **chatters** when some joint's torque changes sign more than
:data:`CHATTER_PER_S` times a second, and **rides its limit** when some joint is at its limit
more than :data:`AT_LIMIT_FRACTION` of the time. Measured on the demanding cycle (3.6 s,
noisy encoders, one period of delay): the path's own torque reverses about 2 times a second
per joint, the noise through the 8 Hz loops up to about 25 times at this band, while a
boundary layer too thin for the delay (robust, eps = 0.001) or the seed's adaptive KD on the
wrist swing between the limits 90 to 230 times a second. The report says so next to the
run's errors, and the ranking puts such runs after every run that does neither
(:func:`ranking`).
"""

from __future__ import annotations

from typing import Any

from scara.core.numbers import quantity
from scara.motion.reversals import REVERSAL_DEAD_BAND
from scara.views.text import md_text

DEAD_BAND = REVERSAL_DEAD_BAND  # [-] of the effort limit
CHATTER_PER_S = 50.0  # [1/s] sign changes of one joint's torque
AT_LIMIT_FRACTION = 0.05  # [-] of the run on one joint


def flags(m: dict[str, Any], joints: list[str] | None = None) -> list[str]:
    """The run's flags in words, e.g. ``chatters on joint4 (187 sign changes per s)``; empty
    when it does neither (or its metrics lack the counts)."""
    out = []
    changes = m.get("torque_sign_changes_per_s") or []
    limit = m.get("time_at_limit_fraction") or []
    names = joints or [f"joint{i + 1}" for i in range(max(len(changes), len(limit)))]
    bad = [(names[i], c) for i, c in enumerate(changes) if c > CHATTER_PER_S]
    if bad:
        text = ", ".join(f"{md_text(j)} ({c:.3g} sign changes per s)" for j, c in bad)
        out.append(f"chatters on {text}")
    rides = [(names[i], f) for i, f in enumerate(limit) if f > AT_LIMIT_FRACTION]
    if rides:
        text = ", ".join(f"{md_text(j)} ({quantity(100 * f)} % of the time)" for j, f in rides)
        out.append(f"rides its torque limit on {text}")
    return out


def sentence(name: str, m: dict[str, Any]) -> str:
    """``run adaptive chatters on ... and rides ...`` with the thresholds, or ""."""
    f = flags(m)
    if not f:
        return ""
    return (
        f"{md_text(name)} {' and '.join(f)} (thresholds: more than {CHATTER_PER_S:g} sign "
        f"changes of a joint's torque per s beyond {100 * DEAD_BAND:g} % of its limit; more "
        f"than {100 * AT_LIMIT_FRACTION:g} % of the run at the limit)."
    )


def ranking(control: dict[str, dict]) -> list[str]:
    """The runs by RMS position error, every run that chatters or rides its limit
    (:func:`flags`) after every run that does neither."""
    return sorted(control, key=lambda n: (bool(flags(control[n])),
                                          control[n]["rms_position_error_m"]))  # fmt: skip
