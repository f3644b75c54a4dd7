"""Gains from a bandwidth and a damping: the closed loop a person asks for, on the arm's own
inertia.

``gains = { bandwidth_hz = 8, damping = 1 }`` in a study file (or the keywords of a
controller) asks for the error loop ``e'' + 2 zeta omega e' + omega^2 e = 0`` on every joint
or axis, omega = 2 pi bandwidth_hz (the natural frequency) and zeta the damping:

* acceleration-level laws (computed torque, robust, operational space: the model's B^
  multiplies the acceleration): ``KP = omega^2``, ``KD = 2 zeta omega``; the
  operational-space law adds a third pole at -omega for its integral,
  ``(s^2 + 2 zeta omega s + omega^2)(s + omega)``: ``KD = (2 zeta + 1) omega``,
  ``KP = (2 zeta + 1) omega^2``, ``KI = omega^3`` (zeta = 1: the seed's triple pole);
* torque-level laws (PD with gravity compensation): ``KP_i = B_i omega^2``,
  ``KD_i = 2 zeta omega B_i``, with B_i the mean of B_ii(q) along the reference
  (:func:`path_inertia`);
* Slotine-Li: its loop ``e'' + (KD / B + Lambda) e' + (KD Lambda / B) e = 0`` has the real
  poles -Lambda and -KD / B, so zeta >= 1: ``Lambda = omega (zeta - sqrt(zeta^2 - 1))``,
  ``KD_i = B_i omega (zeta + sqrt(zeta^2 - 1))``.

The gains then go through the controller's sampled-data checks (with the sensors' delay and
filter) like any other: a bandwidth beyond them is refused, with the edge named.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from scara.core.errors import GainError
from scara.model.dynamics import mass_matrix
from scara.model.robot import Robot
from scara.motion.gains import gain_scalar

#: The bandwidth and damping of the arm-fitted defaults (PD with gravity compensation and
#: Slotine-Li, whose gains are torque-level): [Hz], [-].
DEFAULT_BANDWIDTH_HZ = 5.0
DEFAULT_DAMPING = 1.0

#: Reference samples at which :func:`path_inertia` evaluates B(q).
PATH_SAMPLES = 64


class Bandwidth(NamedTuple):
    """A requested closed loop: natural frequency and damping."""

    bandwidth_hz: float  # [Hz]
    damping: float  # [-]

    @property
    def omega(self) -> float:
        """[rad/s] 2 pi bandwidth_hz."""
        return 2.0 * math.pi * self.bandwidth_hz

    def acceleration_gains(self) -> tuple[float, float]:
        """(KP, KD) = (omega^2, 2 zeta omega) [1/s^2], [1/s]."""
        w = self.omega
        return w * w, 2.0 * self.damping * w

    def integral_gains(self) -> tuple[float, float, float]:
        """(KP, KD, KI) of ``(s^2 + 2 zeta omega s + omega^2)(s + omega)``."""
        w, c = self.omega, 2.0 * self.damping + 1.0
        return c * w * w, c * w, w**3

    def real_poles(self, who: str) -> tuple[float, float]:
        """(slow, fast) roots of s^2 + 2 zeta omega s + omega^2, zeta >= 1 (else GainError)."""
        if self.damping < 1.0:
            raise GainError(
                f"{who}: damping = {self.damping:g} is not reachable, its loop has two real "
                "poles (damping >= 1)"
            )
        w, r = self.omega, math.sqrt(self.damping**2 - 1.0)
        return w * (self.damping - r), w * (self.damping + r)

    def describe(self) -> str:
        return f"bandwidth {self.bandwidth_hz:g} Hz, damping {self.damping:g}"


def bandwidth(bandwidth_hz: object, damping: object, who: str) -> Bandwidth | None:
    """The checked request, or None when neither is given (damping alone: GainError)."""
    if bandwidth_hz is None:
        if damping is not None:
            raise GainError(f"{who}: damping needs a bandwidth_hz")
        return None
    f = gain_scalar(bandwidth_hz, "bandwidth_hz", positive=True, unit="[Hz]")
    z = 1.0 if damping is None else gain_scalar(damping, "damping", positive=True)
    if f > 1e6 or z > 1e6:
        raise GainError(f"{who}: bandwidth_hz = {f:g} Hz and damping = {z:g} must be <= 1e6")
    return Bandwidth(f, z)


def either(explicit: dict[str, object], request: Bandwidth | None, who: str) -> None:
    """Refuse explicit gains given together with a bandwidth (one or the other)."""
    given = [k for k, v in explicit.items() if v is not None]
    if request is not None and given:
        raise GainError(
            f"{who}: give either {', '.join(given)} or bandwidth_hz and damping, not both"
        )


def path_inertia(model: Robot, q_d: np.ndarray) -> np.ndarray:
    """The mean of each B_ii(q) [kg m^2 or kg] at :data:`PATH_SAMPLES` samples of the joint
    reference q_d (N, nv): the inertia the torque-level gains are scaled by."""
    n = len(q_d)
    ks = np.unique(np.linspace(0, n - 1, min(n, PATH_SAMPLES)).astype(int))
    return np.mean([np.diag(mass_matrix(model, q_d[k])) for k in ks], axis=0)
