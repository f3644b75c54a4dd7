"""The geometric path of a time-optimal timing: planner primitives chained by their length,
and the joint path that the closed-form inverse kinematics gives along them.

The path parameter ``s`` is the path measure of the planner (:mod:`scara.trajectory`):
primitive i covers ``m_i = sqrt(L_i^2 + (l_phi dphi_i)^2)`` of it [m], with L_i its length
and dphi_i its turn of the tool weighted by ``orientation_length`` l_phi [m/rad]. Along it

    x(s) = p_i(u),  u = (s - S_i) / m_i,
    q(s) = IK(x(s)),  q' = J_A^-1 x',  q'' = J_A^-1 (x'' - J_A' q')

with ``J_A' = dJ_A/ds`` the Jacobian's derivative along ``q'`` (Siciliano et al., eq. 3.73
with time replaced by s): the joint path is exact, not a fit.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from scara.core.errors import ScenarioError, SingularityError
from scara.model import forward
from scara.model import kinematics as kin
from scara.model.robot import Robot
from scara.motion.trajectory.primitives import Primitive

SIN_MIN = 1e-3  # |sin th2| below which the joint path is refused (a singular Jacobian)
CACHED = 16  # joint paths kept per path (a grid and its sides, for every arm timed on it)
CORNER_TOL = 1e-6  # [rad] a turn of the tangent above which two primitives meet at a corner


class JointPath:
    """A chain of primitives by path measure, and its joint path on ``robot``.

    Args:
        robot: the arm (its kinematics; the dynamics are the timing's business).
        primitives: consecutive :class:`~scara.trajectory.Line` / ``Arc`` (each ends where
            the next starts).
        elbow: the inverse-kinematics branch (``"positive"``: th2 > 0).
        orientation_length: l_phi [m/rad], the weight of the tool's turn in the measure.
    """

    def __init__(self, robot: Robot, primitives: Sequence[Primitive], elbow: str = "positive",
                 orientation_length: float = 0.1) -> None:  # fmt: skip
        if not primitives:
            raise ScenarioError("a path needs at least one segment")
        self.robot = robot
        self.primitives = list(primitives)
        self.elbow = elbow
        self.orientation_length = float(orientation_length)
        m = [np.hypot(p.length, orientation_length * (p.end[3] - p.start[3])) for p in primitives]
        self.measures = np.asarray(m, dtype=float)  # [m] per primitive
        if not np.all(self.measures > 0.0):
            i = int(np.argmin(self.measures > 0.0))
            raise ScenarioError(f"{self.primitives[i].name}: has no length (no motion)")
        self.bounds = np.concatenate([[0.0], np.cumsum(self.measures)])  # S_i [m]
        self._cache: dict[tuple[str, bytes], tuple[np.ndarray, ...]] = {}

    @property
    def length(self) -> float:
        """The whole path measure [m]."""
        return float(self.bounds[-1])

    def segment_of(self, s: np.ndarray, side: str = "right") -> np.ndarray:
        """Index of the primitive that holds each ``s``: a boundary belongs to the next
        primitive (``side="right"``) or to the one before (``"left"``)."""
        i = np.searchsorted(self.bounds, s, side="left" if side == "left" else "right") - 1
        return np.clip(i, 0, len(self.primitives) - 1)

    def poses(self, s: np.ndarray, side: str = "right") -> tuple[np.ndarray, ...]:
        """x(s), x'(s), x''(s), each (N, 4), at the path positions ``s`` (N,) [m]; at a
        boundary between primitives, the derivatives of the one on ``side``."""
        s = np.asarray(s, dtype=float)
        seg = self.segment_of(s, side)
        x, xs, xss = (np.empty((len(s), 4)) for _ in range(3))
        for i in np.unique(seg):
            k = seg == i
            m = self.measures[i]
            u = np.clip((s[k] - self.bounds[i]) / m, 0.0, 1.0)
            p, dp, ddp = self.primitives[i].evaluate(u)
            x[k], xs[k], xss[k] = p, dp / m, ddp / m**2
        return x, xs, xss

    def corners(self) -> list[int]:
        """Indices k (1..n-1) of the joints between primitives k-1 and k where the tangent
        turns (a corner: the arm must stop there)."""
        out = []
        for k in range(1, len(self.primitives)):
            _, a, _ = self.poses(np.array([self.bounds[k]]), "left")
            _, b, _ = self.poses(np.array([self.bounds[k]]), "right")
            na, nb = np.linalg.norm(a), np.linalg.norm(b)
            cos = float(a[0] @ b[0]) / (na * nb)
            if np.arccos(np.clip(cos, -1.0, 1.0)) > CORNER_TOL:
                out.append(k)
        return out

    def joints(self, s: np.ndarray, side: str = "right") -> tuple[np.ndarray, ...]:
        """q(s), q'(s), q''(s), each (N, nq), by the closed-form inverse kinematics (at a
        boundary between primitives, the derivatives of the one on ``side``: q' jumps at a
        corner, q'' where the curvature changes, from a line to an arc).

        Raises:
            UnreachablePoseError: a pose of the path is outside the workspace or the joint
                limits (names it).
            SingularityError: the path passes within |sin th2| < :data:`SIN_MIN` of a
                singularity, where q' is unbounded.
        """
        s = np.asarray(s, dtype=float)
        key = (side, s.tobytes())
        if key in self._cache:
            return self._cache[key]
        x, xs, xss = self.poses(s, side)
        Q = kin.inverse_kinematics_many(self.robot, x, self.elbow)
        Qs, Qss = np.empty_like(Q), np.empty_like(Q)
        for k, q in enumerate(Q):
            if abs(np.sin(q[1])) < SIN_MIN:
                raise SingularityError(
                    f"the path passes through a singularity at s = {s[k]:.4g} m, pose "
                    f"{np.round(x[k], 4).tolist()} (|sin th2| = {abs(np.sin(q[1])):.2g} < "
                    f"{SIN_MIN:g}): the arm is stretched or folded there"
                )
            J = forward._jacobian(self.robot, q)
            Qs[k] = np.linalg.solve(J, xs[k])
            dJ = kin.analytic_jacobian_dot(self.robot, q, Qs[k])
            Qss[k] = np.linalg.solve(J, xss[k] - dJ @ Qs[k])
        out = (Q, Qs, Qss)
        if len(self._cache) >= CACHED:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = out
        return out
