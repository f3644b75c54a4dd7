"""Timing laws u(t) in [0, 1] for path primitives (Siciliano et al., sec. 4.3).

Both are SciPy clamped cubic splines, the equivalent of MATLAB's ``spline()`` with null end
slopes:

* :class:`RestToRest`: per primitive, the cubic through (t0, 0) and (t1, 1) with zero
  slope at both ends, u = 3 tau^2 - 2 tau^3 with tau = (t - t0)/(t1 - t0).
* :class:`GlobalSpline`: one clamped spline S(t) through the cumulative path measure at the
  knot times of the whole path; primitive i uses u = (S(t) - S_i)/(S_{i+1} - S_i) on its
  window, so the arm keeps moving through waypoints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from scara.core.errors import ScenarioError


@dataclass(frozen=True)
class RestToRest:
    """Cubic rest-to-rest law on [t0, t1]: u = 0 before, 1 after, null slopes at both ends."""

    t0: float  # [s]
    t1: float  # [s]

    def __post_init__(self) -> None:
        if not self.t1 > self.t0:
            raise ScenarioError(f"timing window [{self.t0}, {self.t1}] s is empty")
        object.__setattr__(
            self, "_spline", CubicSpline([self.t0, self.t1], [0.0, 1.0], bc_type="clamped")
        )

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """u, du/dt [1/s], d2u/dt2 [1/s^2] at the times ``t`` (N,)."""
        inside = (t > self.t0) & (t < self.t1)
        spline: CubicSpline = self._spline  # type: ignore[attr-defined]
        u = np.where(t >= self.t1, 1.0, 0.0)
        du = np.zeros_like(t)
        ddu = np.zeros_like(t)
        ti = t[inside]
        u[inside] = spline(ti)
        du[inside] = spline(ti, 1)
        ddu[inside] = spline(ti, 2)
        return u, du, ddu


@dataclass(frozen=True)
class GlobalSpline:
    """Window [t0, t1] of one clamped spline S(t) through the path's knots (S0 -> S1)."""

    spline: CubicSpline
    t0: float
    t1: float
    s0: float
    s1: float

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        inside = (t >= self.t0) & (t < self.t1)  # half-open: the knot belongs to the next
        scale = 1.0 / (self.s1 - self.s0)
        u = np.where(t >= self.t1, 1.0, 0.0)
        du = np.zeros_like(t)
        ddu = np.zeros_like(t)
        ti = t[inside]
        u[inside] = (self.spline(ti) - self.s0) * scale
        du[inside] = self.spline(ti, 1) * scale
        ddu[inside] = self.spline(ti, 2) * scale
        return u, du, ddu


def global_spline_laws(knot_times: np.ndarray, measures: np.ndarray) -> list[GlobalSpline]:
    """One :class:`GlobalSpline` window per primitive, from knot times and segment measures.

    Raises:
        ScenarioError: the spline is not monotone (the arm would move backwards on the path).
    """
    s = np.concatenate([[0.0], np.cumsum(measures)])
    if not np.all(np.diff(knot_times) > 0) or not np.all(np.diff(s) > 0):
        i = int(np.argmax(~(np.diff(knot_times) > 0) | ~(np.diff(s) > 0)))
        raise ScenarioError(
            f"segment {i + 1} is too short against the others: its time window "
            f"[{knot_times[i]:.17g}, {knot_times[i + 1]:.17g}] s is empty in floating point"
        )
    spline = CubicSpline(knot_times, s, bc_type="clamped")
    fine = np.linspace(knot_times[0], knot_times[-1], 20 * len(knot_times) + 1)
    if np.any(spline(fine, 1) < -1e-12):
        t_bad = float(fine[np.argmax(spline(fine, 1) < -1e-12)])
        raise ScenarioError(
            f"the global timing spline runs backwards near t = {t_bad:.3f} s; "
            "use timing = 'per_segment' or even out the segment durations"
        )
    return [
        GlobalSpline(
            spline, float(knot_times[i]), float(knot_times[i + 1]), float(s[i]), float(s[i + 1])
        )
        for i in range(len(measures))
    ]
