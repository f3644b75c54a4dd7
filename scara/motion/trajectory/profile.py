"""A tabulated timing: the path speed s'(s) at points of the path measure (a time-optimal
profile), and the trajectory it makes of the planner's primitives.

Between two points s_k, s_k+1 the path acceleration is constant (s'^2 linear in s, the
profile TOPP-RA computes), so the interval lasts ``2 (s_k+1 - s_k) / (s'_k + s'_k+1)`` and
s(t) is a quadratic there. Primitive i covers [S_i, S_i+1] of the measure
(``m_i = sqrt(L_i^2 + (orientation_length dphi_i)^2)``, as :mod:`.scenario` splits time);
its timing law is ``u(t) = (s(t) - S_i) / m_i``. A scenario file names it with
``timing = "tabulated"`` and a ``[profile]`` table of ``s`` and ``sd`` (:func:`scenario_text`
writes one).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from scara.core.errors import ScenarioError
from scara.motion.trajectory.primitives import Arc, Primitive
from scara.motion.trajectory.trajectory import Trajectory

MAX_POINTS = 200_000  # points of a tabulated profile


class SpeedProfile:
    """s'(s) at the points ``s`` (increasing) [m] and ``sd`` (>= 0) [m/s], rest to rest.

    Raises:
        ScenarioError: shapes differ, ``s`` does not increase, an ``sd`` is negative or not
            finite, the ends are not at rest, or two consecutive points are both at rest.
    """

    def __init__(self, s_points: Sequence[float] | np.ndarray,
                 sd_points: Sequence[float] | np.ndarray) -> None:  # fmt: skip
        s, sd = np.asarray(s_points, dtype=float), np.asarray(sd_points, dtype=float)
        if s.ndim != 1 or s.shape != sd.shape or len(s) < 2 or len(s) > MAX_POINTS:
            raise ScenarioError(f"profile: s and sd must be two lists of the same length, 2 to "
                                f"{MAX_POINTS}, got {s.shape} and {sd.shape}")  # fmt: skip
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(sd))):
            raise ScenarioError("profile: s and sd must be finite numbers")
        if np.any(np.diff(s) <= 0.0):
            k = int(np.argmax(np.diff(s) <= 0.0))
            raise ScenarioError(f"profile: s must increase, s[{k}] = {s[k]:g} >= s[{k + 1}]")
        if np.any(sd < 0.0) or sd[0] != 0.0 or sd[-1] != 0.0:
            raise ScenarioError("profile: sd must be >= 0, and 0 at both ends (rest to rest)")
        mean = sd[:-1] + sd[1:]
        if np.any(mean <= 0.0):
            k = int(np.argmax(mean <= 0.0))
            raise ScenarioError(f"profile: the arm would stop for ever between s = {s[k]:g} m "
                                f"and {s[k + 1]:g} m (sd is 0 at both)")  # fmt: skip
        self.s, self.sd = s, sd
        ds = np.diff(s)
        self.t = np.concatenate([[0.0], np.cumsum(2.0 * ds / mean)])  # [s]
        self.sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds)  # [m/s^2] per interval

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def time_at(self, s: np.ndarray) -> np.ndarray:
        """t(s) [s] (s increases with t)."""
        return np.interp(s, self.s, self.t)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s(t) [m], s'(t) [m/s], s''(t) [m/s^2] at the times ``t`` (clamped to the profile)."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.sdd) - 1)
        dt = t - self.t[i]
        s = self.s[i] + self.sd[i] * dt + 0.5 * self.sdd[i] * dt**2
        return s, np.maximum(self.sd[i] + self.sdd[i] * dt, 0.0), self.sdd[i].copy()

    def trajectory(self, primitives: Sequence[Primitive], orientation_length: float = 0.1,
                   name: str = "tabulated", elbow: str = "positive") -> Trajectory:  # fmt: skip
        """The primitives timed by this profile.

        Raises:
            ScenarioError: the profile does not span the primitives' measure, or misses an
                end of a primitive.
        """
        m = np.array([math.hypot(p.length, orientation_length * (p.end[3] - p.start[3]))
                      for p in primitives])  # fmt: skip
        bounds = np.concatenate([[0.0], np.cumsum(m)])
        if abs(self.s[0]) > 1e-9 or abs(self.s[-1] - bounds[-1]) > 1e-9 * max(1.0, bounds[-1]):
            raise ScenarioError(f"profile: s must run from 0 to the path's measure "
                                f"{bounds[-1]:.9g} m, got {self.s[0]:.9g} to {self.s[-1]:.9g}")  # fmt: skip
        laws = [ProfileLaw(self, float(bounds[i]), float(m[i])) for i in range(len(m))]
        knots = np.concatenate([[0.0], [law.t1 for law in laws]])
        return Trajectory(primitives, laws, knots, name=name, elbow=elbow)


class ProfileLaw:
    """A primitive's timing law u(t) = (s(t) - s0) / m on its window [t0, t1]."""

    def __init__(self, profile: SpeedProfile, s0: float, m: float) -> None:
        self._profile, self._s0, self._m = profile, s0, m
        self.t0, self.t1 = (float(v) for v in profile.time_at(np.array([s0, s0 + m])))

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        inside = (t >= self.t0) & (t < self.t1)
        u = np.where(t >= self.t1, 1.0, 0.0)
        du, ddu = np.zeros_like(t), np.zeros_like(t)
        s, sd, sdd = self._profile.sample(t[inside])
        u[inside] = np.clip((s - self._s0) / self._m, 0.0, 1.0)
        du[inside], ddu[inside] = sd / self._m, sdd / self._m
        return u, du, ddu


def _numbers(v: Sequence[float] | np.ndarray) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def scenario_text(name: str, primitives: Sequence[Primitive], profile: SpeedProfile,
                  elbow: str = "positive", orientation_length: float = 0.1,
                  comment: str = "") -> str:  # fmt: skip
    """A scenario file (TOML) of the primitives timed by ``profile``: ``scara.trajectory.load``
    reads it back, and a study file can name it as its ``study.path``."""
    wps = [primitives[0].start] + [p.end for p in primitives]
    lines = [f"# {line}" for line in comment.splitlines()] + [
        f"name = {_quoted(name)}", 'timing = "tabulated"',
        f"orientation_length = {float(orientation_length)!r}", f'elbow = "{elbow}"',
        "waypoints = [", *[f"  {_numbers(w)}," for w in wps], "]", "segments = [",
    ]  # fmt: skip
    for k, p in enumerate(primitives, start=1):
        if isinstance(p, Arc):
            lines.append(f'  {{type = "arc", from = {k}, to = {k + 1}, center = '
                         f"{_numbers(p.center)}, normal = {_numbers(p.normal)}, "
                         f'direction = "{p.direction}"}},')  # fmt: skip
        else:
            lines.append(f'  {{type = "line", from = {k}, to = {k + 1}}},')
    lines += ["]", "", "[profile]  # path speed sd [m/s] at path positions s [m]",
              f"s = {_numbers(profile.s)}", f"sd = {_numbers(profile.sd)}", ""]  # fmt: skip
    return "\n".join(lines)


def _quoted(text: str) -> str:
    import json

    return json.dumps(text)  # a TOML basic string: JSON's escapes are TOML's
