"""The standard cycle as data: its file, its overrides from the command line, and its path.

``standard_cycle.toml`` (see the shipped file) gives the stroke, the travel, the corner
radius, the payload, the tool's heading and, optionally, where the move stands (``at``,
``z``). The path is: up the stroke at the pick, across the travel, down at the place, and
back the same way, each top corner rounded by a quarter circle of ``corner_radius`` in the
vertical plane of the move (tangent to both lines, so the arm does not stop there). The
across direction is square to the arm's reach at the centre of the move.

Default place: centred at the reach sqrt(a1^2 + a2^2) on the base frame's x axis (the elbow
at 90 degrees), the pick and place at the middle of the quill's stroke minus half the cycle's
stroke; both computed from the URDF, so an edited arm gets its own.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from scara.core.errors import ScenarioError
from scara.model import kinematics as kin
from scara.model.robot import Robot
from scara.motion.trajectory.primitives import Arc, Line, Primitive
from scara.motion.trajectory.scenario import number, parse_angle, read_toml, show

KEYS = {"name", "stroke", "travel", "corner_radius", "payload", "phi", "elbow", "at", "z"}
MAX_LENGTH = 10.0  # [m] a stroke or travel longer than this is a typo


@dataclass(frozen=True)
class CycleSpec:
    """The cycle's shape and load (lengths [m], payload [kg], heading [rad]); ``at`` and
    ``z`` None: the default place (module docstring)."""

    name: str = "standard_cycle"
    stroke: float = 0.025
    travel: float = 0.305
    corner_radius: float = 0.010
    payload: float = 2.0
    phi: float = 0.0
    elbow: str = "positive"
    at: tuple[float, float] | None = None
    z: float | None = None

    def checked(self) -> CycleSpec:
        """Itself, or a one-line ScenarioError naming the value that cannot make a cycle."""
        for key in ("stroke", "travel"):
            v = getattr(self, key)
            if not (np.isfinite(v) and 0.0 < v <= MAX_LENGTH):
                raise ScenarioError(
                    f"the cycle's {key} must be a length in (0, {MAX_LENGTH:g}] m, got {v:g} m"
                )
        r = self.corner_radius
        if not (np.isfinite(r) and 0.0 <= r <= min(self.stroke, self.travel / 2)):
            raise ScenarioError(
                f"corner_radius must be in [0, {min(self.stroke, self.travel / 2):g}] m (at most "
                f"the stroke and half the travel), got {r:g} m"
            )
        if not (np.isfinite(self.payload) and self.payload >= 0.0):
            raise ScenarioError(f"payload must be >= 0 kg, got {self.payload:g} kg")
        if self.elbow not in ("positive", "negative"):
            raise ScenarioError(f"elbow must be 'positive' or 'negative', got {self.elbow!r}")
        return self

    def with_options(self, **changes: Any) -> CycleSpec:
        """A copy with the given fields changed (None: unchanged), checked."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None}).checked()


def load_spec(path: str | Path) -> CycleSpec:
    """Read a cycle file (the schema of ``standard_cycle.toml``).

    Raises:
        ScenarioError: a bad file, an unknown key or a bad value (names it).
    """
    data = read_toml(path, what="cycle")
    unknown = sorted(set(data) - KEYS)
    if unknown:
        raise ScenarioError(f"{path}: unknown keys {unknown}; allowed: {sorted(KEYS)}")
    out: dict[str, Any] = {}
    try:
        for key in ("stroke", "travel", "corner_radius", "payload", "z"):
            if key in data:
                out[key] = number(data[key], key)
        if "phi" in data:
            out["phi"] = parse_angle(data["phi"], "phi")
        for key in ("name", "elbow"):
            if key in data:
                if not isinstance(data[key], str):
                    raise ScenarioError(f"{key} must be a string, got {show(data[key])}")
                out[key] = data[key]
        if "at" in data:
            at = data["at"]
            if not isinstance(at, list) or len(at) != 2:
                raise ScenarioError(f"at must be [x, y] in metres, got {show(at)}")
            out["at"] = (number(at[0], "at[0]"), number(at[1], "at[1]"))
        return CycleSpec(**out).checked()
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def default_place(robot: Robot, spec: CycleSpec) -> tuple[np.ndarray, float]:
    """(centre [x, y] of the move, height z of the pick and place) [m] for ``spec`` on
    ``robot`` (the module docstring's default where ``spec`` leaves them out)."""
    geo = kin.geometry(robot)
    if spec.at is not None:
        centre = np.array(spec.at, dtype=float)
    else:
        centre = geo.base_xy + np.array([np.hypot(geo.a1, geo.a2), 0.0])
    if spec.z is not None:
        return centre, float(spec.z)
    mid = 0.5 * (robot.q_lower[2] + robot.q_upper[2])
    z_mid = float(kin.pose(robot, np.array([0.0, 0.5 * np.pi, mid, 0.0]))[2])
    return centre, z_mid - 0.5 * spec.stroke


def cycle_path(robot: Robot, spec: CycleSpec) -> list[Primitive]:
    """The cycle's primitives: pick -> up -> across -> down -> place, and back the same way."""
    spec = spec.checked()
    centre, z = default_place(robot, spec)
    geo = kin.geometry(robot)
    radial = centre - geo.base_xy
    if np.linalg.norm(radial) == 0.0:
        raise ScenarioError("the cycle cannot be centred on joint 1's axis (no reach there)")
    radial = radial / np.linalg.norm(radial)
    across = np.array([-radial[1], radial[0], 0.0])
    up = np.array([0.0, 0.0, 1.0])
    pick = np.array([*centre, z]) - 0.5 * spec.travel * across
    corners = [pick, pick + spec.stroke * up, pick + spec.stroke * up + spec.travel * across,
               pick + spec.travel * across]  # fmt: skip
    go = _rounded(corners, spec.corner_radius, spec.phi, "go")
    back = _rounded(corners[::-1], spec.corner_radius, spec.phi, "back")
    return go + back


def _rounded(points: list[np.ndarray], r: float, phi: float, label: str) -> list[Primitive]:
    """Lines through ``points`` with each inner corner rounded by a tangent arc of radius r."""
    pose = [lambda p: np.array([*p, phi])][0]
    prims: list[Primitive] = []
    start = points[0]
    names = iter(["up", "across", "down"])
    for k in range(1, len(points) - 1):
        c = points[k]
        t1 = (c - points[k - 1]) / np.linalg.norm(c - points[k - 1])
        t2 = (points[k + 1] - c) / np.linalg.norm(points[k + 1] - c)
        a, b = c - r * t1, c + r * t2
        prims.append(Line(pose(start), pose(a), name=f"{label} {next(names)}"))
        if r > 0.0:
            prims.append(Arc(pose(a), pose(b), center=c - r * t1 + r * t2,
                             normal=np.cross(t1, t2), direction="ccw",
                             name=f"{label} corner {k}"))  # fmt: skip
        start = b
    prims.append(Line(pose(start), pose(points[-1]), name=f"{label} {next(names)}"))
    return prims
