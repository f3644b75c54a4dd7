"""What the controller measures: encoders, noise, velocity estimation and delay.

Example::

    >>> import numpy as np
    >>> import scara
    >>> from scara import clik, simulation
    >>> from scara.control import ComputedTorqueController
    >>> from scara.sensors import SensorOptions
    >>> robot = scara.load_robot()
    >>> traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    >>> ref = clik.solve(robot, traj, "second_order", dt=1e-3, duration=0.5)
    >>> ctrl, sensors = ComputedTorqueController(robot), SensorOptions(counts=4096)
    >>> run = simulation.simulate(robot, ctrl, ref, duration=0.5, sensors=sensors)
    >>> r = 2 * np.pi / (4096 * np.abs(robot.gear_ratio))  # joint resolution [rad or m]
    >>> print((r * 1e6).round(1))  # [urad, urad, um, urad]
    [15.3 19.2  4.9 30.7]
    >>> bool(np.all(np.abs(run.q_meas - run.q) <= r / 2 + 1e-12))  # the nearest count
    True

Between the plant and the controller (:func:`scara.simulation.simulate`), at every control
step k, with all options off (the default) the controller reads the true state. Otherwise:

* **Encoder quantisation**: ``counts`` per motor revolution; the motor turns k_r times its
  joint, so the joint's resolution is ``r = 2 pi / (counts |k_r|)`` [rad, or m for a screw
  whose k_r is in rad/m] and the encoder reads ``r round(q / r)``.
* **Noise**: additive white Gaussian noise of standard deviation ``noise_std`` [rad or m]
  per joint on the position, from NumPy's generator seeded with ``seed`` (the same seed, the
  same noise).
* **Velocity**: with ``velocity_cutoff`` [Hz], the velocity is the finite difference of the
  measured position, ``(q_m,k - q_m,k-1) / dt``, through a first-order low-pass
  ``v_k = a v_k-1 + (1 - a) diff``, ``a = exp(-2 pi f_c dt)`` (started at the true initial
  velocity); without it, the true velocity (with the delay).
* **Delay**: ``delay`` whole control periods: at step k the controller reads the measurement
  of step k - delay (of step 0 before that).

The measured positions and velocities are logged in the run (``q_meas``, ``dq_meas``): what
a real controller would have logged.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np
from numba import njit

from scara.core.errors import InputError
from scara.core.validate import as_numbers, as_scalar
from scara.model.robot import Robot

#: [rad or m] the largest position noise an option may ask for (an encoder's noise is
#: micro-radians; 1 rad is already no measurement at all)
MAX_NOISE_STD = 1.0

#: Rows of the sensors' constants (nv columns): joint resolution (0: none), noise standard
#: deviation, and in row 2, column 0 the filter coefficient a (-1: true velocity).
SENSOR_ROWS = ("resolution", "noise_std", "filter")


@dataclass(frozen=True)
class SensorOptions:
    """The sensor model (see the module docstring); every option off by default.

    Attributes:
        counts: encoder counts per motor revolution (None: no quantisation).
        noise_std: position noise [rad or m], one number or one per joint (0: none).
        seed: seed of the noise generator.
        velocity_cutoff: [Hz] filtered finite-difference velocity (None: the true one).
        delay: whole control periods between measurement and use.
    """

    counts: int | None = None
    noise_std: float | tuple[float, ...] = 0.0
    seed: int = 0
    velocity_cutoff: float | None = None
    delay: int = 0

    def __post_init__(self) -> None:
        """Each option checked on its own (the robot's checks, e.g. one noise per joint,
        come in :meth:`arrays`).

        Raises:
            InputError: names the option and the value.
        """
        if self.counts is not None:
            _whole(self.counts, "counts", 1, 2**40)
        std = as_numbers(self.noise_std, None, "sensor option noise_std")
        if std.ndim > 1 or std.size == 0 or np.any(std < 0) or np.any(std > MAX_NOISE_STD):
            raise InputError(
                f"sensor option noise_std must be one number or one per joint, each in "
                f"[0, {MAX_NOISE_STD:g}] rad or m, got {self.noise_std!r}"
            )
        _whole(self.seed, "seed", 0, 2**128)
        _whole(self.delay, "delay", 0, 2**62)
        if self.velocity_cutoff is not None:
            f = as_scalar(self.velocity_cutoff, "sensor option velocity_cutoff", positive=True,
                          unit="Hz")  # fmt: skip
            if f > 1e12:
                raise InputError(f"sensor option velocity_cutoff = {f:g} Hz is beyond 1e12 Hz")

    @property
    def active(self) -> bool:
        """Whether the controller reads anything but the true state."""
        noise = np.any(np.asarray(self.noise_std, dtype=float) != 0.0)
        return bool(
            self.counts is not None or noise or self.velocity_cutoff is not None or self.delay
        )

    def arrays(self, robot: Robot, n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(C, NOISE): the constants (:data:`SENSOR_ROWS`, nv columns) and the noise of each
        step (n, nv), drawn here from the seeded generator.

        Raises:
            InputError: a value out of range (names the option).
        """
        nv = robot.model.nv
        C = np.zeros((len(SENSOR_ROWS), nv))
        if self.counts is not None:
            C[0] = 2.0 * math.pi / (int(self.counts) * np.abs(robot.gear_ratio))
        std = np.atleast_1d(np.asarray(self.noise_std, dtype=float))
        std = np.full(nv, float(std[0])) if std.size == 1 else std
        if std.shape != (nv,):
            raise InputError(
                f"sensor option noise_std must be one number or {nv} (one per joint), got "
                f"{self.noise_std!r}"
            )
        C[1] = std
        if self.delay >= n:
            raise InputError(
                f"sensor option delay = {self.delay} is longer than the run ({n} steps)"
            )
        C[2, 0] = -1.0
        if self.velocity_cutoff is not None:
            C[2, 0] = math.exp(-2.0 * math.pi * float(self.velocity_cutoff) * dt)
        noise = np.zeros((n, nv))
        if np.any(std > 0):
            noise = np.random.default_rng(self.seed).standard_normal((n, nv)) * std
        return C, noise

    def describe(self) -> dict[str, object]:
        return {
            "counts": self.counts,
            "noise_std": self.noise_std,
            "seed": int(self.seed),
            "velocity_cutoff": self.velocity_cutoff,
            "delay": int(self.delay),
        }


def _whole(v: object, key: str, lo: int, hi: int) -> int:
    """A whole-number option (also a NumPy integer; not a bool) in [lo, hi]."""
    if isinstance(v, bool | np.bool_) or not isinstance(v, numbers.Integral) or not lo <= v <= hi:
        bound = f"in [{lo}, {hi}]" if hi <= 2**40 else f">= {lo}"
        raise InputError(f"sensor option {key} must be a whole number {bound}, got {v!r}")
    return int(v)


@njit(cache=True)
def sense(k, Q, DQ, C, NOISE, QM, DQM, dt, delay):
    """The measurement of step k into QM[k], DQM[k]; returns the row the controller reads,
    max(0, k - delay).

    ``q_m = r round(q / r) + noise`` (r = 0: no quantisation); the velocity is the true one
    (C[2, 0] < 0) or ``a v_k-1 + (1 - a) (q_m,k - q_m,k-1) / dt`` (a = C[2, 0]), started at
    the true velocity at k = 0.
    """
    a = C[2, 0]
    for i in range(Q.shape[1]):
        r = C[0, i]
        q = Q[k, i]
        qm = r * np.round(q / r) if r > 0.0 else q
        qm = qm + NOISE[k, i]
        QM[k, i] = qm
        if a < 0.0 or k == 0:
            DQM[k, i] = DQ[k, i]
        else:
            DQM[k, i] = a * DQM[k - 1, i] + (1.0 - a) * (qm - QM[k - 1, i]) / dt
    j = k - delay
    return j if j > 0 else 0
