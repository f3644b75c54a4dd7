"""The sampled operational-space trajectory: a superposition of timed primitive motions.

Each primitive i moves the pose by ``p_i(u_i(t)) - p_i(0)`` with its own timing law u_i(t)
(0 before its window, 1 after). The trajectory is the start pose plus the sum of these
displacements. Without blends the windows are adjacent, so each waypoint is reached exactly
at its knot time. A via-point blend at a waypoint starts the next primitive ``dt_blend``
before the previous one ends; the two motions superpose and the arm passes near the via
point without stopping (Siciliano et al., sec. 4.3.2). Derivatives are analytic.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from scara.core.errors import ScenarioError, UnreachablePoseError
from scara.core.validate import as_numbers, as_scalar, check_memory
from scara.motion.trajectory.primitives import Primitive

# [bytes] held per sample by check_feasible: times, x/xdot/xddot and their working copies,
# the inverse-kinematics solutions and their intermediates, the singularity distances
FEASIBILITY_BYTES_PER_SAMPLE = 50 * 8


class TimingLaw(Protocol):
    """Path parameter u(t) of one primitive: u = 0 before t0; u = 1, du = ddu = 0 from t1 on."""

    t0: float
    t1: float

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


class TrajectorySample(NamedTuple):
    """Desired pose and its derivatives, each ``[x, y, z, phi]``: (4,) or (N, 4)."""

    x: np.ndarray  # [m, m, m, rad]
    xdot: np.ndarray  # [m/s, m/s, m/s, rad/s]
    xddot: np.ndarray  # [m/s^2, m/s^2, m/s^2, rad/s^2]


@dataclass(frozen=True)
class Feasibility:
    """Result of :meth:`Trajectory.check_feasible`.

    Attributes:
        min_singularity_distance: smallest singular value of the planar Jacobian along the
            path [m/rad] (0 at a singularity).
        time_of_min: when it occurs [s].
        min_abs_sin_th2: the same closeness as |sin th2| [-].
        n_samples: how many samples were checked.
    """

    min_singularity_distance: float
    time_of_min: float
    min_abs_sin_th2: float
    n_samples: int


class Trajectory:
    """Operational-space trajectory ``[x, y, z, phi](t)`` on [0, duration]."""

    def __init__(
        self,
        primitives: Sequence[Primitive],
        laws: Sequence[TimingLaw],
        knot_times: np.ndarray,
        blended: Sequence[int] = (),
        name: str = "trajectory",
        elbow: str = "positive",
    ) -> None:
        if len(primitives) != len(laws) or not primitives:
            raise ScenarioError("a trajectory needs one timing law per primitive, and at least one")
        self.primitives = list(primitives)
        self.laws = list(laws)
        self.knot_times = np.asarray(knot_times, dtype=float)  # [s] waypoint k nominally at t_k
        self.blended = tuple(blended)  # 0-based indices of blended waypoints
        self.name = name
        self.elbow = elbow
        self.start = np.asarray(primitives[0].start, dtype=float)
        self._p0 = np.stack([p.evaluate(np.zeros(1))[0][0] for p in self.primitives])

    @property
    def duration(self) -> float:
        """Total time [s]."""
        return float(self.knot_times[-1])

    @property
    def waypoints(self) -> np.ndarray:
        """(K, 4) waypoints: the start of each primitive and the end of the last."""
        return np.stack([p.start for p in self.primitives] + [self.primitives[-1].end])

    def sample(self, t: float | np.ndarray) -> TrajectorySample:
        """x, xdot, xddot at the time ``t`` (scalar -> (4,), array (N,) -> (N, 4)).

        Times outside [0, duration] are clamped: the arm rests at the start or the end.

        Raises:
            InputError: ``t`` is not a finite real number or a 1-D sequence of them (a
                string, a boolean, a 2-D array, NaN).
        """
        scalar = isinstance(t, numbers.Real | np.number) or (
            isinstance(t, np.ndarray) and t.ndim == 0
        )
        if scalar:
            tt = as_numbers(np.reshape(np.asarray(t), (1,)) if isinstance(t, np.ndarray) else [t],
                            (1,), "t (the sample time)")  # fmt: skip
        else:
            tt = as_numbers(t, (None,), "t (the sample times)")
        order = None
        if tt.size > 1 and np.any(tt[1:] < tt[:-1]):  # work on sorted times, undo at the end
            order = np.argsort(tt, kind="stable")
            tt = tt[order]
        x = np.broadcast_to(self.start, (tt.shape[0], 4)).copy()
        xd = np.zeros_like(x)
        xdd = np.zeros_like(x)
        for prim, law, p0 in zip(self.primitives, self.laws, self._p0):
            # the law moves only on [t0, t1): evaluate it there; from t1 on the primitive is done
            i0, i1 = np.searchsorted(tt, (law.t0, law.t1), side="left")
            x[i1:] += prim.end - p0
            if i1 == i0:
                continue
            u, du, ddu = law.evaluate(tt[i0:i1])
            moving = (u > 0.0) | (du != 0.0)
            xw, xdw, xddw = x[i0:i1], xd[i0:i1], xdd[i0:i1]
            if np.any(moving):
                p, dp, ddp = prim.evaluate(u[moving])
                dum, ddum = du[moving, None], ddu[moving, None]
                xw[moving] += p - p0
                xdw[moving] += dp * dum
                xddw[moving] += ddp * dum**2 + dp * ddum
        if order is not None:
            x[order], xd[order], xdd[order] = x.copy(), xd.copy(), xdd.copy()
        if scalar:
            return TrajectorySample(x[0], xd[0], xdd[0])
        return TrajectorySample(x, xd, xdd)

    def segment_at(self, t: float) -> int:
        """Index of the primitive whose window contains ``t`` (the later one in a blend)."""
        for i in range(len(self.laws) - 1, -1, -1):
            if t >= self.laws[i].t0:
                return i
        return 0

    def describe_segment(self, i: int) -> str:
        p = self.primitives[i]
        return f"segment {i + 1} ({p.name}, waypoints {i + 1} -> {i + 2})"

    def _check_joint_speeds(self, robot: object, times: np.ndarray, Q: np.ndarray) -> None:
        """Refuse a path whose joints must move faster than their velocity limits on average."""
        if len(times) < 2:
            return
        vlim = np.asarray(getattr(robot, "velocity_limit", np.full(Q.shape[1], np.inf)))
        if vlim.shape != (Q.shape[1],):
            return
        dQ = np.diff(Q, axis=0)
        for i in range(Q.shape[1]):
            if robot.joint_kind(i) == "R":  # type: ignore[attr-defined]
                dQ[:, i] = (dQ[:, i] + np.pi) % (2.0 * np.pi) - np.pi
        speed = np.abs(dQ) / np.diff(times)[:, None]
        over = speed > vlim
        if np.any(over):
            k, i = (int(v) for v in np.argwhere(over)[0])
            unit = "rad/s" if robot.joint_kind(i) == "R" else "m/s"  # type: ignore[attr-defined]
            t = float(times[k])
            raise ScenarioError(
                f"{self.name}: too fast at t = {t:.3f} s in "
                f"{self.describe_segment(self.segment_at(t))}: joint "
                f"{robot.joint_names[i]!r} must move at least {speed[k, i]:.4g} {unit} on "  # type: ignore[attr-defined]
                f"average, above its velocity limit of {vlim[i]:g} {unit} (make the path "
                "slower: a longer duration)"
            )

    def check_feasible(self, robot: object, dt: float = 0.01) -> Feasibility:
        """Check every sample against the workspace annulus, the joint limits and the joint
        velocity limits.

        Each sample goes through the closed-form inverse kinematics with this trajectory's
        elbow choice. A joint's mean speed between two samples (its displacement over the
        interval, whole turns taken out) is a lower bound of its peak speed there: a path
        whose mean speed already exceeds a joint's velocity limit is refused.

        Raises:
            ScenarioError: names the first offending time and segment.
            InputError: ``dt`` is not a finite number > 0.
            ResourceError: the samples would not fit in memory (checked before any work).
        """
        from scara.model import kinematics as kin

        dt = as_scalar(dt, "dt", positive=True, unit="s")
        n_float = self.duration / dt + 1.0
        check_memory(
            n_float * FEASIBILITY_BYTES_PER_SAMPLE,
            f"the feasibility check of {self.name} ({n_float:.3g} samples of {dt:g} s)",
        )
        n = int(np.ceil(self.duration / dt)) + 1
        times = np.linspace(0.0, self.duration, n)
        xs = self.sample(times).x
        try:
            Q = kin.inverse_kinematics_many(robot, xs, self.elbow)  # type: ignore[arg-type]
        except UnreachablePoseError:
            for t, x in zip(times, xs):  # find the first offending sample for the message
                try:
                    kin.inverse_kinematics(robot, x, self.elbow)  # type: ignore[arg-type]
                except UnreachablePoseError as exc:
                    raise ScenarioError(
                        f"{self.name}: infeasible at t = {t:.3f} s in "
                        f"{self.describe_segment(self.segment_at(t))}: {exc}"
                    ) from None
            raise
        self._check_joint_speeds(robot, times, Q)
        dist = kin.singularity_distances(robot, Q)  # type: ignore[arg-type]
        k = int(np.argmin(dist))
        best, t_best, sin_min = (
            float(dist[k]),
            float(times[k]),
            float(np.abs(np.sin(Q[:, 1])).min()),
        )
        return Feasibility(float(best), t_best, float(sin_min), n)
