"""Path primitives in operational space: position in R^3 and orientation phi.

A primitive maps a path parameter u in [0, 1] to a pose ``[x, y, z, phi]``, with analytic
first and second derivatives with respect to u. phi is interpolated linearly in u, so it
follows the same timing law as the position (Siciliano et al., sec. 4.4).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scara.core.errors import ScenarioError

ARC_RADIUS_TOL = 1e-6  # [m] allowed |r_start - r_end| and out-of-plane distance of an arc


@dataclass(frozen=True)
class Line:
    """Straight segment from ``start`` to ``end`` (each ``[x, y, z, phi]``)."""

    start: np.ndarray
    end: np.ndarray
    name: str = "line"

    @property
    def length(self) -> float:
        """Length of the position path [m]."""
        return float(np.linalg.norm(self.end[:3] - self.start[:3]))

    def evaluate(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose, d(pose)/du and d2(pose)/du2 at the parameters ``u`` (N,), each (N, 4)."""
        u = np.asarray(u, dtype=float)[:, None]
        delta = (self.end - self.start)[None, :]
        return (
            self.start + u * delta,
            np.broadcast_to(delta, (u.shape[0], 4)),
            np.zeros((u.shape[0], 4)),
        )


@dataclass(frozen=True)
class Arc:
    """Circular arc from ``start`` to ``end`` about ``center`` in the plane normal to ``normal``.

    The arc turns counter-clockwise about ``normal`` for ``direction="ccw"`` and clockwise
    for ``"cw"``; its sweep is the angle from start to end in that sense, in (0, 2 pi).

    Raises:
        ScenarioError: start and end are not equidistant from the centre, or not in the plane
            through the centre normal to ``normal`` (tolerance :data:`ARC_RADIUS_TOL`).
    """

    start: np.ndarray
    end: np.ndarray
    center: np.ndarray
    normal: np.ndarray
    direction: str = "ccw"
    name: str = "arc"
    radius: float = field(init=False)
    sweep: float = field(init=False)
    _e1: np.ndarray = field(init=False, repr=False)
    _e2: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.direction not in ("ccw", "cw"):
            raise ScenarioError(
                f"{self.name}: direction must be 'ccw' or 'cw', got {self.direction!r}"
            )
        n = np.asarray(self.normal, dtype=float)
        with np.errstate(over="ignore", invalid="ignore"):  # huge coordinates: refused below
            return self._setup(n)

    def _setup(self, n: np.ndarray) -> None:
        norm = float(np.linalg.norm(n))
        if norm == 0 or not np.isfinite(norm):
            raise ScenarioError(
                f"{self.name}: the plane normal {n.tolist()} must be a finite non-zero vector"
            )
        n = n / norm
        a, b = self.start[:3] - self.center, self.end[:3] - self.center
        ra, rb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
        if not (np.isfinite(ra) and np.isfinite(rb)):
            raise ScenarioError(
                f"{self.name}: the radii from the centre {self.center.tolist()} are not finite"
            )
        if abs(ra - rb) > ARC_RADIUS_TOL or ra == 0.0:
            raise ScenarioError(
                f"{self.name}: start and end are not equidistant from the centre "
                f"{np.round(self.center, 6).tolist()}: radii {ra:.6g} m and {rb:.6g} m "
                f"(tolerance {ARC_RADIUS_TOL:g} m)"
            )
        for label, v in (("start", a), ("end", b)):
            if abs(float(v @ n)) > ARC_RADIUS_TOL:
                raise ScenarioError(
                    f"{self.name}: the {label} point is {float(v @ n):.3g} m off the arc's plane"
                )
        sense = 1.0 if self.direction == "ccw" else -1.0
        e1 = a / ra
        e2 = sense * np.cross(n, e1)
        sweep = float(np.mod(np.arctan2(b @ e2, b @ e1), 2 * np.pi))
        if sweep == 0.0:
            raise ScenarioError(f"{self.name}: start and end coincide")
        object.__setattr__(self, "radius", ra)
        object.__setattr__(self, "sweep", sweep)
        object.__setattr__(self, "_e1", e1)
        object.__setattr__(self, "_e2", e2)

    @property
    def length(self) -> float:
        return self.radius * self.sweep

    def evaluate(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = np.asarray(u, dtype=float)
        a = self.sweep * u
        c, s = np.cos(a)[:, None], np.sin(a)[:, None]
        r, w = self.radius, self.sweep
        dphi = self.end[3] - self.start[3]
        p = np.empty((u.shape[0], 4))
        dp = np.empty_like(p)
        ddp = np.zeros_like(p)
        p[:, :3] = self.center + r * (c * self._e1 + s * self._e2)
        dp[:, :3] = r * w * (-s * self._e1 + c * self._e2)
        ddp[:, :3] = -(w**2) * r * (c * self._e1 + s * self._e2)
        p[:, 3] = self.start[3] + u * dphi
        dp[:, 3] = dphi
        return p, dp, ddp


Primitive = Line | Arc
