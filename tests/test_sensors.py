"""The sensor model (scara.sensors) against signals whose measurement is known by hand.

Quantisation: a ramp reads as multiples of the joint resolution r = 2 pi / (counts |k_r|),
never more than r / 2 away (to 1e-15). Velocity: a ramp of slope c from rest reads through
the first-order filter as c (1 - a^k), a = exp(-2 pi f_c dt) (to 1e-9 relative). Delay: the
controller of a closed-loop run sees at step k the measurement of step k - d exactly. Noise:
the same seed gives the same noise, its standard deviation is the one asked for (to 5 % on
40,000 samples).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scara.control import ConstantTorque
from scara.errors import InputError
from scara.sensors import SensorOptions, sense

import scara
from scara import dynamics as dyn
from scara import simulation

Q0 = np.array([0.0, 0.5, 0.8, 0.0])


@pytest.fixture(scope="module")
def arm() -> scara.Robot:
    return scara.load_robot()


def _measure(arm, opts: SensorOptions, Q: np.ndarray, DQ: np.ndarray, dt: float):
    n = len(Q)
    C, noise = opts.arrays(arm, n, dt)
    QM, DQM = np.zeros_like(Q), np.zeros_like(Q)
    rows = [sense(k, Q, DQ, C, noise, QM, DQM, dt, opts.delay) for k in range(n)]
    return QM, DQM, rows


def test_quantisation_reads_multiples_of_the_joint_resolution(arm) -> None:
    n, dt = 2000, 1e-3
    Q = np.linspace(-0.3, 0.4, n)[:, None] * np.ones(4)
    QM, _, _ = _measure(arm, SensorOptions(counts=16), Q, np.zeros_like(Q), dt)
    r = 2 * math.pi / (16 * np.abs(arm.gear_ratio))
    steps = QM / r
    assert np.allclose(steps, np.round(steps), atol=1e-9)
    assert np.all(np.abs(QM - Q) <= r / 2 + 1e-15)
    assert len(np.unique(QM[:, 0])) == pytest.approx(0.7 / r[0], abs=2)  # one level per r


def test_filtered_velocity_of_a_ramp_is_the_first_order_step_response(arm) -> None:
    n, dt, c, fc = 500, 1e-3, 0.2, 50.0
    t = np.arange(n) * dt
    Q = (c * t)[:, None] * np.ones(4)
    DQ = np.zeros_like(Q)  # the filter starts at rest (the true velocity at k = 0)
    _, DQM, _ = _measure(arm, SensorOptions(velocity_cutoff=fc), Q, DQ, dt)
    a = math.exp(-2 * math.pi * fc * dt)
    expected = c * (1 - a ** np.arange(n))
    np.testing.assert_allclose(DQM[:, 0], expected, rtol=1e-9, atol=1e-12)


def test_without_a_filter_the_velocity_is_the_true_one_delayed(arm) -> None:
    n, dt = 50, 1e-3
    rng = np.random.default_rng(1)
    Q, DQ = rng.normal(size=(n, 4)), rng.normal(size=(n, 4))
    QM, DQM, rows = _measure(arm, SensorOptions(delay=3), Q, DQ, dt)
    assert np.array_equal(QM, Q) and np.array_equal(DQM, DQ)
    assert rows == [0, 0, 0, 0] + list(range(1, n - 3))


class Recorder(ConstantTorque):
    """Holds a constant torque and records the state it is given at each step."""

    def prepare(self, reference, t) -> None:
        super().prepare(reference, t)
        self.seen = np.zeros((len(t), 2, 4))

    def torque(self, k, q, dq):
        self.seen[k] = q, dq
        return self.tau


def test_the_controller_of_a_run_sees_the_delayed_quantised_noisy_measurement(arm) -> None:
    """A joint pushed from rest (gravity held, 5 N m on joint 1): the controller's input at
    step k is the logged measurement of step k - 2, and the measurement differs from the
    true state by quantisation and noise."""
    tau = dyn.gravity(arm, Q0) + np.array([5.0, 0.0, 0.0, 0.0])
    ctrl = Recorder(arm, tau, q0=Q0)
    opts = SensorOptions(counts=4096, noise_std=1e-4, seed=7, velocity_cutoff=100.0, delay=2)
    run = simulation.simulate(arm, ctrl, None, duration=0.2, sensors=opts)
    for k in range(len(run.t)):
        j = max(0, k - 2)
        assert np.array_equal(ctrl.seen[k, 0], run.q_meas[j]), k
        assert np.array_equal(ctrl.seen[k, 1], run.dq_meas[j]), k
    assert 0 < np.abs(run.q_meas - run.q).max() < 1e-3
    assert run.sensors["delay"] == 2


def test_the_noise_is_reproducible_from_its_seed_and_has_its_std(arm) -> None:
    n, dt = 10_000, 1e-3
    Q = np.zeros((n, 4))
    first, _, _ = _measure(arm, SensorOptions(noise_std=(1e-4, 2e-4, 1e-5, 0.0), seed=11), Q, Q, dt)
    again, _, _ = _measure(arm, SensorOptions(noise_std=(1e-4, 2e-4, 1e-5, 0.0), seed=11), Q, Q, dt)
    other, _, _ = _measure(arm, SensorOptions(noise_std=(1e-4, 2e-4, 1e-5, 0.0), seed=12), Q, Q, dt)
    assert np.array_equal(first, again) and not np.array_equal(first, other)
    np.testing.assert_allclose(first.std(axis=0)[:3], [1e-4, 2e-4, 1e-5], rtol=0.05)
    assert np.all(first[:, 3] == 0.0)


def test_sensors_off_leave_the_run_unchanged(arm) -> None:
    tau = dyn.gravity(arm, Q0) + np.array([5.0, 0.0, 0.0, 0.0])
    plain = simulation.simulate(arm, ConstantTorque(arm, tau, q0=Q0), None, duration=0.1)
    off = simulation.simulate(
        arm, ConstantTorque(arm, tau, q0=Q0), None, duration=0.1, sensors=SensorOptions()
    )
    assert np.array_equal(plain.q, off.q) and off.q_meas is None and off.sensors == {}


@pytest.mark.parametrize(
    "options, message",
    [
        ({"counts": 0}, r"counts must be a whole number in \[1, "),
        ({"counts": 2.5}, "counts must be a whole number"),
        ({"counts": np.bool_(True)}, "counts must be a whole number"),
        ({"noise_std": -1.0}, r"noise_std must be one number or one per joint, each in \[0, 1\]"),
        ({"noise_std": 1e300}, r"noise_std must be .* each in \[0, 1\]"),
        ({"noise_std": "abc"}, "noise_std must be numbers, got str"),
        ({"noise_std": 1e-6j}, "noise_std must be real numbers, got complex"),
        ({"noise_std": (1e-3, 2e-3)}, r"noise_std must be one number or 4 \(one per joint\)"),
        ({"delay": -1}, "delay must be a whole number >= 0"),
        ({"delay": 10**6}, "longer than the run"),
        ({"velocity_cutoff": 0.0}, "velocity_cutoff must be > 0 Hz"),
        ({"velocity_cutoff": "fast"}, "velocity_cutoff must be a number"),
        ({"noise_std": 1e-3, "seed": -2}, "seed must be a whole number"),
    ],
)
def test_bad_sensor_options_are_one_line_errors(arm, options, message) -> None:
    """Refused when built (each option alone) or when the run starts (against the arm)."""
    ctrl = ConstantTorque(arm, dyn.gravity(arm, Q0), q0=Q0)
    with pytest.raises(InputError, match=message) as info:
        opts = SensorOptions(**options)
        simulation.simulate(arm, ctrl, None, duration=0.01, sensors=opts)
    assert "\n" not in str(info.value)


def test_numpy_scalars_are_sensor_options_too(arm) -> None:
    opts = SensorOptions(counts=np.int64(4096), velocity_cutoff=np.float32(100.0), delay=np.int8(1))
    assert opts.active
