"""Chatter and saturation as numbers (scara.motion.reversals) and in words
(scara.views.chatter), on torques whose counts are known by construction."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from scara.motion.reversals import REVERSAL_DEAD_BAND, torque_reversals
from scara.views import chatter

LIMIT = np.array([200.0, 100.0, 300.0, 20.0])


def run_of(tau: np.ndarray, dt: float = 1e-3) -> SimpleNamespace:
    return SimpleNamespace(t=np.arange(len(tau)) * dt, tau=tau, effort_limit=LIMIT)


def test_a_square_wave_reverses_twice_per_period_and_noise_below_the_band_not_at_all() -> None:
    rng = np.random.default_rng(0)
    n = 2001  # 2 s at 1 kHz
    t = np.arange(n) * 1e-3
    tau = np.zeros((n, 4))
    tau[:, 0] = 0.5 * LIMIT[0] * np.sign(np.sin(2 * np.pi * 40.0 * t + 0.1))  # 40 Hz
    tau[:, 1] = 0.9 * REVERSAL_DEAD_BAND * LIMIT[1] * rng.choice([-1.0, 1.0], n)  # in the band
    tau[:, 2] = 0.3 * LIMIT[2] * np.sin(2 * np.pi * 1.0 * t + 0.1)  # smooth, 1 Hz
    tau[:, 3] = LIMIT[3]  # at the limit throughout
    tau[n // 2 :, 3] = 0.5 * LIMIT[3]  # half of the run
    m = torque_reversals(run_of(tau))
    changes = m["torque_sign_changes_per_s"]
    assert changes[0] == pytest.approx(80.0, abs=1.0)  # 160 reversals in 2 s
    assert changes[1] == 0.0
    assert changes[2] == pytest.approx(2.0, abs=0.5)
    assert m["time_at_limit_fraction"] == pytest.approx([0.0, 0.0, 0.0, 1000 / 2001], abs=1e-12)


def test_the_words_name_the_joint_and_the_thresholds_and_the_ranking_puts_flagged_runs_last():
    clean = {"rms_position_error_m": 2e-3, "torque_sign_changes_per_s": [2.0, 2.0, 2.0, 2.0],
             "time_at_limit_fraction": [0.0] * 4}  # fmt: skip
    chattering = {**clean, "rms_position_error_m": 1e-3,
                  "torque_sign_changes_per_s": [2.0, 2.0, 2.0, 187.0]}  # fmt: skip
    riding = {**clean, "rms_position_error_m": 5e-4, "time_at_limit_fraction": [0, 0, 0, 0.48]}
    assert chatter.flags(clean) == []
    assert chatter.flags(chattering) == ["chatters on joint4 (187 sign changes per s)"]
    assert chatter.flags(riding)[0].startswith("rides its torque limit on joint4 (48")
    text = chatter.sentence("adaptive", chattering)
    assert f"more than {chatter.CHATTER_PER_S:g} sign changes" in text
    assert f"more than {100 * chatter.AT_LIMIT_FRACTION:g} % of the run" in text
    order = chatter.ranking({"a": riding, "b": clean, "c": chattering})
    assert order == ["b", "a", "c"]  # the clean run first, however small the others' errors
