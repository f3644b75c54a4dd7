"""The result of a time-optimal timing: s(t) piece by piece, the trajectory it makes, and
which limit holds the arm back where.

Between two grid points s_k, s_k+1 the path acceleration is constant (TOPP-RA's profile:
s'^2 is linear in s there), so the interval lasts ``2 (s_k+1 - s_k) / (s'_k + s'_k+1)`` and
s(t) is a quadratic in it: the timing is exact at the grid, not a fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scara.core.errors import TimingError
from scara.motion.timing_optimal.constraints import TorqueRows
from scara.motion.timing_optimal.path import JointPath
from scara.motion.trajectory.profile import SpeedProfile
from scara.motion.trajectory.trajectory import Trajectory

ACTIVE = 0.99  # a limit is active at a grid point where its fraction is at least this


@dataclass(frozen=True)
class Piece:
    """One rest-to-rest piece of the timing.

    Attributes:
        s: (N,) grid along the path measure [m].  sd: (N,) s' there [m/s].
        sdd: (N-1,) s'' on each interval [m/s^2].  t: (N,) time at the grid points [s].
        rows: the torque's coefficients at the grid points, from the left and from the
            right (they differ where q'' jumps).  Qs: (N, nq) |q'(s)| there, the larger side.
    """

    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    t: np.ndarray
    rows: list[TorqueRows]
    Qs: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @classmethod
    def from_profile(cls, s: np.ndarray, sd: np.ndarray, t0: float, rows: list[TorqueRows],
                     Qs: np.ndarray) -> Piece:  # fmt: skip
        ds = np.diff(s)
        mean = sd[:-1] + sd[1:]
        if np.any(mean <= 0.0):
            k = int(np.argmax(mean <= 0.0))
            raise TimingError(f"the optimal profile stops inside the path at s = {s[k]:.4g} m")
        t = t0 + np.concatenate([[0.0], np.cumsum(2.0 * ds / mean)])
        sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds)
        return cls(s, sd, sdd, t, rows, Qs)

    def torque(self) -> np.ndarray:
        """(N, nq) the full model's torque at the grid points [N m or N] (viscous friction
        exactly), with s'' of the interval that starts there (of the last, at the end)."""
        u = np.concatenate([self.sdd, self.sdd[-1:]])[:, None]
        sd = self.sd[:, None]
        sides = [r.a * u + r.b * sd**2 + r.c + r.V * sd for r in self.rows]
        return np.where(np.abs(sides[0]) >= np.abs(sides[1]), sides[0], sides[1])

    def speed(self) -> np.ndarray:
        """(N, nq) joint speeds |q' s'| at the grid points [rad/s or m/s]."""
        return np.abs(self.Qs) * self.sd[:, None]


@dataclass
class OptimalTiming:
    """The time-optimal timing of a path (:func:`~.solve.time_optimal`).

    Attributes:
        path: the joint path.  pieces: its rest-to-rest pieces, in order.
        effort_limit, velocity_limit: (nq,) the limits it holds.
        acceleration_limit: (nq,) or None.
    """

    path: JointPath
    pieces: list[Piece]
    effort_limit: np.ndarray
    velocity_limit: np.ndarray
    acceleration_limit: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """The whole time [s]."""
        return float(self.pieces[-1].t[-1])

    def grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s, s', t at every grid point of every piece (a piece's end and the next one's
        start both appear)."""
        return tuple(np.concatenate([getattr(p, k) for p in self.pieces]) for k in ("s", "sd", "t"))  # type: ignore[return-value]

    def time_at(self, s: np.ndarray) -> np.ndarray:
        """t(s) [s] at path positions (s increases along the path, so t is its inverse)."""
        gs, _, gt = self.grid()
        return np.interp(s, gs, gt)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s(t) [m], s'(t) [m/s], s''(t) [m/s^2] at the times ``t`` (clamped to the cycle)."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        s, sd, sdd = (np.empty_like(t) for _ in range(3))
        for j, p in enumerate(self.pieces):
            last = j == len(self.pieces) - 1
            k = (t >= p.t[0]) & ((t < p.t[-1]) | last)
            i = np.clip(np.searchsorted(p.t, t[k], side="right") - 1, 0, len(p.sdd) - 1)
            dt = t[k] - p.t[i]
            s[k] = p.s[i] + p.sd[i] * dt + 0.5 * p.sdd[i] * dt**2
            sd[k] = np.maximum(p.sd[i] + p.sdd[i] * dt, 0.0)
            sdd[k] = p.sdd[i]
        return s, sd, sdd

    def joint_motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, dq, ddq (N, nq) along the timing at the times ``t``: q(s), q' s', q'' s'^2 + q' s''."""
        s, sd, sdd = self.sample(t)
        Q, Qs, Qss = self.path.joints(np.clip(s, 0.0, self.path.length))
        return Q, Qs * sd[:, None], Qss * sd[:, None] ** 2 + Qs * sdd[:, None]

    def profile(self) -> SpeedProfile:
        """The timing as a tabulated path speed (the pieces' grids joined at their rests)."""
        s = np.concatenate([p.s[: None if k == len(self.pieces) - 1 else -1]
                            for k, p in enumerate(self.pieces)])  # fmt: skip
        sd = np.concatenate([p.sd[: None if k == len(self.pieces) - 1 else -1]
                             for k, p in enumerate(self.pieces)])  # fmt: skip
        sd[0] = sd[-1] = 0.0
        return SpeedProfile(s, sd)

    def trajectory(self, name: str = "time_optimal") -> Trajectory:
        """The timing as a :class:`~scara.trajectory.Trajectory` of the planner's primitives,
        for CLIK, the controllers and the figures."""
        path = self.path
        return self.profile().trajectory(path.primitives, path.orientation_length, name=name,
                                         elbow=path.elbow)  # fmt: skip

    def scaled(self, factor: float) -> OptimalTiming:
        """The same path at ``factor`` times the time (t -> factor t: 1.1 is 10 % slower)."""
        pieces = [Piece(p.s, p.sd / factor, p.sdd / factor**2, p.t * factor, p.rows, p.Qs)
                  for p in self.pieces]  # fmt: skip
        return OptimalTiming(self.path, pieces, self.effort_limit, self.velocity_limit,
                             self.acceleration_limit)  # fmt: skip


def torque_limit_curve(piece: Piece, effort: np.ndarray, x_cap: float = 1e3) -> np.ndarray:
    """(N,) the largest s' [m/s] at each grid point at which some s'' keeps every joint's
    torque (the full model, viscous friction exactly) within ``effort``: the torque's maximum
    velocity curve of the phase plane, by bisection on x = s'^2 up to ``x_cap``."""
    lo, hi = np.zeros(len(piece.s)), np.full(len(piece.s), x_cap)

    def feasible(x: np.ndarray) -> np.ndarray:
        ok = np.ones(len(x), dtype=bool)
        u_lo, u_hi = np.full(len(x), -np.inf), np.full(len(x), np.inf)
        for r in piece.rows:
            rest = r.b * x[:, None] + r.c + r.V * np.sqrt(x)[:, None]
            up, down = (effort - rest), (-effort - rest)
            with np.errstate(divide="ignore", invalid="ignore"):
                b1, b2 = down / r.a, up / r.a
            pos, neg, zero = r.a > 1e-12, r.a < -1e-12, np.abs(r.a) <= 1e-12
            u_lo = np.maximum(u_lo, np.where(pos, b1, np.where(neg, b2, -np.inf)).max(axis=1))
            u_hi = np.minimum(u_hi, np.where(pos, b2, np.where(neg, b1, np.inf)).min(axis=1))
            ok &= ~np.any(zero & ((up < 0) | (down > 0)), axis=1)
        return ok & (u_lo <= u_hi)

    top = feasible(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        good = feasible(mid)
        lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
    return np.sqrt(np.where(top, x_cap, lo))
