"""The identification experiment: the excitation run on the plant in closed loop, and the log
a real controller would keep.

The plant runs under the computed-torque controller on the nominal model
(:class:`scara.control.computed_torque.ComputedTorqueController`), with the plant's actuator
saturation and the sensor model of :mod:`scara.sensors` between them (encoder quantisation,
position noise, a filtered velocity, a delay). What is logged, at the control rate, is what
an arm's controller has: the measured joint positions and the torque from the motor
currents, i.e. the applied torque with additive white noise. :class:`MeasurementLog` holds
nothing else, so the estimator never sees the simulator's true state; a log of a real arm
(:meth:`MeasurementLog.from_arrays`) goes through the same estimator.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from scara.core.errors import InputError
from scara.core.validate import as_numbers, as_scalar
from scara.model.robot import Robot
from scara.motion.runfile import load_npz, save_npz
from scara.motion.sensors import SensorOptions

#: Gains of the tracking controller during the experiment [1/s^2, 1/s]: critically damped
#: at 20 rad/s, stiff enough that an unknown 3 kg payload moves the quill by about 1 cm.
EXPERIMENT_GAINS = {"kp": 400.0, "kd": 40.0}


@dataclass(frozen=True)
class MeasurementOptions:
    """What the experiment measures, and how badly.

    Attributes:
        counts: encoder counts per motor revolution (None: no quantisation).
        position_noise: white noise on the measured positions [rad or m].
        torque_noise: white noise on the torque from the motor currents, as a fraction of
            each joint's effort limit.
        velocity_cutoff: [Hz] of the controller's filtered-difference velocity.
        delay: control periods between measurement and torque.
        seed: of the position and torque noise.
    """

    counts: int | None = 4096
    position_noise: float = 5e-6
    torque_noise: float = 0.002
    velocity_cutoff: float | None = 100.0
    delay: int = 1
    seed: int = 0

    def scaled(self, scale: float) -> MeasurementOptions:
        """The options with both noise levels times ``scale`` (0: no noise)."""
        s = as_scalar(scale, "noise scale")
        if s < 0:
            raise InputError(f"the noise scale must be >= 0, got {s:g}")
        return dataclasses.replace(
            self, position_noise=self.position_noise * s, torque_noise=self.torque_noise * s
        )

    def sensors(self, seed_offset: int = 0) -> SensorOptions:
        return SensorOptions(counts=self.counts, noise_std=self.position_noise,
                             seed=self.seed + seed_offset, velocity_cutoff=self.velocity_cutoff,
                             delay=self.delay)  # fmt: skip

    def describe(self) -> dict[str, object]:
        return dataclasses.asdict(self)


@dataclass
class MeasurementLog:
    """What was logged: ``t`` (N,) [s] on a uniform grid, measured ``q`` (N, nv) [rad or m]
    and ``tau`` (N, nv) [N m or N], the torque held over [t_k, t_k+1) as measured."""

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    @classmethod
    def from_arrays(cls, t, q, tau, info: dict | None = None) -> MeasurementLog:
        """A log from arrays (e.g. a real arm's), checked: finite, one row per time, a
        uniform grid of at least 100 samples.

        Raises:
            InputError: the arrays do not fit together, hold a non-finite number, or the
                grid is not uniform.
        """
        t = as_numbers(t, (None,), "the log's t")
        n = len(t)
        q = as_numbers(q, (n, None), "the log's q")
        tau = as_numbers(tau, (n, q.shape[1]), "the log's tau")
        if n < 100:
            raise InputError(f"a log needs at least 100 samples, got {n}")
        if not 1 <= q.shape[1] <= 64:
            raise InputError(f"the log's q must have 1 to 64 joints (columns), got {q.shape[1]}")
        steps = np.diff(t)
        if not (np.all(steps > 0) and np.ptp(steps) <= 1e-6 * steps.mean()):
            raise InputError(
                "the log's t must be a uniform grid (the filter and the differences need one); "
                f"its steps range over [{steps.min():.6g}, {steps.max():.6g}] s"
            )
        return cls(t, q, tau, dict(info or {}))

    def save(self, path: str | Path) -> Path:
        import json

        return save_npz(path, {"t": self.t, "q": self.q, "tau": self.tau,
                               "meta": np.array(json.dumps(self.info))})  # fmt: skip

    @classmethod
    def load(cls, path: str | Path) -> MeasurementLog:
        import json

        a = load_npz(path, ("t", "q", "tau"))
        info = json.loads(str(a["meta"])) if "meta" in a else {}
        return cls.from_arrays(a["t"], a["q"], a["tau"], info)


def measure(
    plant: Robot,
    model: Robot,
    reference,
    options: MeasurementOptions | None = None,
    gains: dict[str, float] | None = None,
    name: str = "excitation",
    seed_offset: int = 0,
):
    """Run ``reference`` (a joint reference, e.g. :meth:`FourierExcitation.reference`) on
    ``plant`` under computed torque on ``model``, and log it.

    Returns:
        (log, run): the :class:`MeasurementLog` and the whole run (a
        :class:`scara.simulation.SimResult`, for run files and replays).
    """
    from scara.motion.control.computed_torque import ComputedTorqueController
    from scara.motion.simulation import simulate

    opts = MeasurementOptions() if options is None else options
    ctrl = ComputedTorqueController(model, **(gains or EXPERIMENT_GAINS))
    sensors = opts.sensors(seed_offset)
    dt = float(reference.t[1] - reference.t[0])
    run = simulate(plant, ctrl, reference, dt=dt, progress=False, name=name, sensors=sensors)
    q = run.q_meas if run.q_meas is not None else run.q.copy()
    tau = run.tau.copy()
    if opts.torque_noise > 0:
        rng = np.random.default_rng([opts.seed + seed_offset, 1])
        tau = tau + rng.standard_normal(tau.shape) * (opts.torque_noise * plant.effort_limit)
    cmd = run.tau if run.tau_cmd is None else run.tau_cmd
    info = {
        "measurement": opts.describe(),
        "saturated_steps": np.sum(np.abs(cmd) > plant.effort_limit, axis=0).tolist(),
        "joint_limit_steps": run.joint_limit_steps.tolist(),
    }
    return MeasurementLog(run.t.copy(), q, tau, info), run
