"""Scenario files (TOML) -> :class:`~scara.trajectory.Trajectory`, with checked input.

Schema (waypoints are numbered from 1, as in the seed report)::

    name = "seed"
    duration = 60.0                  # [s] > 0, whole path
    timing = "per_segment"           # or "global": one clamped spline through all knots
    orientation_length = 0.1         # [m/rad] weight of phi in the time-split measure
    elbow = "positive"               # IK branch for feasibility and the CLIK start
    waypoints = [[x, y, z, phi], ...]   # phi a number or a string like "pi/12", "2pi/3"
    segments = [{type = "line", from = 1, to = 2},
                {type = "arc", from = 6, to = 7, center = [...], normal = [0, 0, 1],
                 direction = "ccw"}, ...]
    blends = [{at = 4, dt = 0.3}, ...]   # via-point blend at a waypoint, dt [s]

Time split: segment i gets a duration proportional to its measure
``m_i = sqrt(L_i^2 + (orientation_length * dphi_i)^2)``, L_i its length [m] and dphi_i its
orientation change [rad]; blends overlap consecutive windows, so the durations add up to
``duration + sum(dt_blend)`` and the path still lasts ``duration``. A blend must be shorter
than half of each neighbouring segment, so that two blends never overlap.
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

from scara.errors import ScenarioError
from scara.trajectory.primitives import Arc, Line, Primitive
from scara.trajectory.timing import RestToRest, global_spline_laws
from scara.trajectory.trajectory import Trajectory

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TOP_KEYS = {
    "name",
    "duration",
    "timing",
    "orientation_length",
    "elbow",
    "waypoints",
    "segments",
    "blends",
}
SEGMENT_KEYS = {
    "line": {"type", "from", "to"},
    "arc": {"type", "from", "to", "center", "normal", "direction"},
}
BLEND_KEYS = {"at", "dt"}
PI_FRACTION = re.compile(r"^\s*([-+]?\d*\.?\d*)\s*\*?\s*pi\s*(?:/\s*(\d+\.?\d*))?\s*$")


def load(path: str | Path) -> Trajectory:
    """Read a scenario TOML and build its trajectory (see the module docstring for the schema)."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: scenario file not found")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    try:
        return build(data, source=str(path))
    except ScenarioError as exc:
        msg = str(exc)
        raise ScenarioError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None


def parse_angle(value: Any, where: str) -> float:
    """A number, or a string ``"pi"``, ``"pi/12"``, ``"2pi/3"``, ``"-pi/4"``."""
    if isinstance(value, bool):
        raise ScenarioError(f"{where}: expected an angle, got {value!r}")
    if isinstance(value, int | float):
        v = float(value)
    elif isinstance(value, str):
        m = PI_FRACTION.match(value)
        if value.strip() in ("0", "0.0"):
            v = 0.0
        elif m is None:
            raise ScenarioError(
                f"{where}: cannot read angle {value!r} (use a number or 'k pi / n')"
            )
        else:
            k = m.group(1)
            factor = -1.0 if k == "-" else 1.0 if k in ("", "+") else float(k)
            v = factor * math.pi / (float(m.group(2)) if m.group(2) else 1.0)
    else:
        raise ScenarioError(f"{where}: expected an angle, got {value!r}")
    if not math.isfinite(v):
        raise ScenarioError(f"{where}: angle is not finite")
    return v


def _vector(value: Any, size: int, where: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != size:
        n = len(value) if isinstance(value, list) else type(value).__name__
        raise ScenarioError(f"{where}: expected {size} numbers, got {n}")
    if size == 4:
        out = [_number(v, f"{where}[{i}]") for i, v in enumerate(value[:3])]
        out.append(parse_angle(value[3], f"{where} phi"))
    else:
        out = [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]
    return np.array(out, dtype=float)


def _number(value: Any, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{where}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"{where}: {v} is not finite")
    if positive and v <= 0.0:
        raise ScenarioError(f"{where}: must be > 0, got {v:g}")
    return v


def _check_keys(table: Any, allowed: set[str], where: str) -> dict:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: expected a table, got {table!r}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown keys {unknown}; allowed: {sorted(allowed)}")
    return table


def build(data: dict, source: str = "scenario") -> Trajectory:
    """Build a trajectory from a parsed scenario table."""
    _check_keys(data, TOP_KEYS, "scenario")
    duration = _number(data.get("duration", 60.0), "duration", positive=True)
    ell = _number(data.get("orientation_length", 0.1), "orientation_length")
    if ell < 0:
        raise ScenarioError(f"orientation_length must be >= 0 m/rad, got {ell:g}")
    timing = data.get("timing", "per_segment")
    if timing not in ("per_segment", "global"):
        raise ScenarioError(f"timing must be 'per_segment' or 'global', got {timing!r}")
    elbow = data.get("elbow", "positive")
    if elbow not in ("positive", "negative"):
        raise ScenarioError(f"elbow must be 'positive' or 'negative', got {elbow!r}")
    raw = data.get("waypoints")
    if not isinstance(raw, list) or len(raw) < 2:
        raise ScenarioError("waypoints: need a list of at least two [x, y, z, phi]")
    wps = [_vector(w, 4, f"waypoint {k + 1}") for k, w in enumerate(raw)]
    for k in range(len(wps) - 1):
        if np.allclose(wps[k], wps[k + 1], atol=1e-12, rtol=0.0):
            raise ScenarioError(f"waypoints {k + 1} and {k + 2} are identical: {wps[k].tolist()}")

    prims = _segments(data.get("segments"), wps)
    blends = _blends(data.get("blends", []), len(wps))
    if blends and timing == "global":
        raise ScenarioError("blends need timing = 'per_segment' (the global spline does not stop)")

    measures = np.array(
        [math.hypot(p.length, ell * (p.end[3] - p.start[3])) for p in prims], dtype=float
    )
    total = duration + sum(blends.values())
    T = total * measures / measures.sum()
    for k, dt in blends.items():  # blend at waypoint index k joins segments k-1 and k
        allowed = 0.5 * min(T[k - 1], T[k])
        if dt >= allowed:
            raise ScenarioError(
                f"blend at waypoint {k + 1}: dt = {dt:g} s is too long; the neighbouring segments "
                f"last {T[k - 1]:.3g} s and {T[k]:.3g} s, so dt must be < {allowed:.3g} s"
            )
    starts = np.zeros(len(prims))
    for i in range(1, len(prims)):
        starts[i] = starts[i - 1] + T[i - 1] - blends.get(i, 0.0)
    ends = starts + T
    knots = np.concatenate([[0.0], ends])
    knots[-1] = duration  # the sum equals duration up to rounding
    if timing == "global":
        laws: list = global_spline_laws(knots, measures)
    else:
        laws = [RestToRest(float(a), float(b)) for a, b in zip(starts, np.minimum(ends, duration))]
    return Trajectory(
        prims, laws, knots, blended=sorted(blends), name=str(data.get("name", source)), elbow=elbow
    )


def _segments(raw: Any, wps: list[np.ndarray]) -> list[Primitive]:
    n = len(wps)
    if raw is None:  # lines between consecutive waypoints
        raw = [{"type": "line", "from": k + 1, "to": k + 2} for k in range(n - 1)]
    if not isinstance(raw, list) or not raw:
        raise ScenarioError("segments: expected a list of tables")
    prims: list[Primitive] = []
    expected_from = 1
    for i, seg in enumerate(raw):
        where = f"segment {i + 1}"
        kind = seg.get("type") if isinstance(seg, dict) else None
        if kind not in SEGMENT_KEYS:
            raise ScenarioError(
                f"{where}: type must be one of {sorted(SEGMENT_KEYS)}, got {kind!r}"
            )
        _check_keys(seg, SEGMENT_KEYS[kind], where)
        a, b = seg.get("from"), seg.get("to")
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in (a, b)):
            raise ScenarioError(f"{where}: 'from' and 'to' must be waypoint numbers (1..{n})")
        if a != expected_from or b != a + 1:
            raise ScenarioError(
                f"{where}: goes from waypoint {a} to {b}; expected {expected_from} -> "
                f"{expected_from + 1} (segments must join consecutive waypoints, no gaps)"
            )
        if b > n:
            raise ScenarioError(f"{where}: waypoint {b} does not exist (there are {n})")
        name = f"{where} {kind} {a}->{b}"
        if kind == "line":
            prims.append(Line(wps[a - 1], wps[b - 1], name=name))
        else:
            prims.append(
                Arc(
                    wps[a - 1],
                    wps[b - 1],
                    center=_vector(seg.get("center"), 3, f"{where} center"),
                    normal=_vector(seg.get("normal", [0, 0, 1]), 3, f"{where} normal"),
                    direction=seg.get("direction", "ccw"),
                    name=name,
                )
            )
        expected_from = b
    if expected_from != n:
        raise ScenarioError(
            f"segments end at waypoint {expected_from}, but there are {n} waypoints"
        )
    return prims


def _blends(raw: Any, n: int) -> dict[int, float]:
    if not isinstance(raw, list):
        raise ScenarioError("blends: expected a list of tables {at = k, dt = seconds}")
    out: dict[int, float] = {}
    for i, b in enumerate(raw):
        where = f"blend {i + 1}"
        _check_keys(b, BLEND_KEYS, where)
        at = b.get("at")
        if not isinstance(at, int) or isinstance(at, bool) or not 1 <= at <= n:
            raise ScenarioError(f"{where}: 'at' must be a waypoint number 1..{n}, got {at!r}")
        if at in (1, n):
            raise ScenarioError(
                f"{where}: cannot blend at the {'first' if at == 1 else 'last'} waypoint ({at}); "
                f"allowed: 2..{n - 1}"
            )
        out[at - 1] = _number(b.get("dt"), f"{where} dt", positive=True)
    return out
