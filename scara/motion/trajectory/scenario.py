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

    timing = "tabulated"             # instead: the path speed at points of the path measure
    [profile]                        # (a time-optimal timing, :mod:`.profile`); no duration
    s = [0.0, ...]                   # [m] from 0 to the path's measure
    sd = [0.0, ...]                  # [m/s] >= 0, 0 at both ends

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

from scara.core.errors import InputError, ScaraError, ScenarioError
from scara.core.io import file_kind
from scara.core.validate import as_scalar
from scara.motion.trajectory.primitives import Arc, Line, Primitive
from scara.motion.trajectory.timing import RestToRest, global_spline_laws
from scara.motion.trajectory.trajectory import Trajectory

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
    "profile",
}
SEGMENT_KEYS = {
    "line": {"type", "from", "to"},
    "arc": {"type", "from", "to", "center", "normal", "direction"},
}
BLEND_KEYS = {"at", "dt"}
_UNSIGNED = r"(?:\d+(?:\.\d*)?|\.\d+)"  # 2, 2., 2.5, .5 (no exponent, no inf/nan)
# ASCII only: Python's \d (and float()) would also read other scripts' digits, such as "２pi"
PI_FRACTION = re.compile(
    rf"^([-+]?(?:{_UNSIGNED})?)\s*\*?\s*pi(?:\s*/\s*({_UNSIGNED}))?$", re.ASCII
)
DECIMAL = re.compile(rf"^[-+]?{_UNSIGNED}$", re.ASCII)
MAX_FILE_BYTES = 4 * 2**20  # a scenario is a few kB; refuse anything larger than 4 MiB
MAX_WAYPOINTS = 10_000


def read_toml(path: str | Path, what: str = "scenario") -> dict:
    """Parse a TOML file; every failure is a one-line :class:`ScenarioError` naming the file.

    Refused: a missing path, a directory, an unreadable file, a file larger than
    :data:`MAX_FILE_BYTES`, an empty file, bytes that are not UTF-8, and invalid TOML.
    """
    path = Path(path)
    try:
        kind = file_kind(path)
        if kind == "missing":
            raise ScenarioError(f"{path}: {what} file not found")
        if kind == "folder":
            raise ScenarioError(f"{path}: is a directory, not a {what} file")
        if kind != "file":
            raise ScenarioError(f"{path}: is {kind}, not a {what} file")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioError(
                f"{path}: {size} bytes is too large for a {what} file (at most {MAX_FILE_BYTES})"
            )
        raw = path.read_bytes()
    except (OSError, ValueError) as exc:  # a loop of links, permissions, a NUL in the name
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise ScenarioError(f"{path}: cannot read the {what} file: {reason}") from None
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark, as editors on Windows write it
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{path}: not a UTF-8 text file (byte {exc.start}: {raw[exc.start : exc.start + 1]!r})"
        ) from None
    if not text.strip():
        raise ScenarioError(f"{path}: the {what} file is empty")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {one_line(str(exc))}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: not valid TOML: nested too deeply") from None
    return data


def show(value: Any, limit: int = 60) -> str:
    """A short one-line ``repr`` of a value for error messages."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def one_line(text: str, limit: int = 300) -> str:
    """``text`` on one line, at most ``limit`` characters."""
    flat = " ".join(str(text).split())
    return flat if len(flat) <= limit else flat[: limit - 3] + "..."


def load(path: str | Path) -> Trajectory:
    """Read a scenario TOML and build its trajectory (see the module docstring for the schema).

    Raises:
        ScenarioError: a bad file, key or value (also a ``path`` that is not a path).
    """
    from scara.core.io import check_path_argument

    try:
        path = check_path_argument(path, "the scenario path")
    except ScaraError as exc:
        raise ScenarioError(str(exc)) from None
    data = read_toml(path)
    try:
        return build(data, source=str(path))
    except ScenarioError as exc:
        msg = one_line(str(exc))
        raise ScenarioError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None


def parse_angle(value: Any, where: str) -> float:
    """A number, or a string: a decimal number (``"0.5"``) or ``"pi"``, ``"pi/12"``,
    ``"2pi/3"``, ``"-pi/4"``, ``"0.5*pi"``, ``"3 pi / 2.5"``.

    Raises:
        ScenarioError: anything else (``"pi/0"``, ``".pi"``, ``"pi/"``, ``"1e400pi"``, ``"nan"``,
            booleans, lists), or an angle that is not finite.
    """
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise ScenarioError(
            f"{where}: expected an angle (a number or 'k pi / n'), got {show(value)}"
        )
    if isinstance(value, str):
        text = value.strip()
        m = PI_FRACTION.match(text)
        if DECIMAL.match(text):
            v = float(text)
        elif m is None:
            raise ScenarioError(
                f"{where}: cannot read angle {show(value)} (use a number or 'k pi / n', "
                "e.g. '2pi/3')"
            )
        else:
            k, n = m.group(1), m.group(2)
            factor = -1.0 if k == "-" else 1.0 if k in ("", "+") else float(k)
            denominator = float(n) if n else 1.0
            if denominator == 0.0:
                raise ScenarioError(f"{where}: angle {show(value)} divides by zero")
            v = factor * math.pi / denominator
    else:
        try:
            v = float(value)
        except OverflowError:
            raise ScenarioError(f"{where}: angle {show(value)} is too large") from None
    if not math.isfinite(v):
        raise ScenarioError(f"{where}: angle {show(value)} is not finite")
    return v


def _vector(value: Any, size: int, where: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != size:
        got = str(len(value)) if isinstance(value, list) else show(value)
        raise ScenarioError(f"{where}: expected {size} numbers, got {got}")
    if size == 4:
        out = [number(v, f"{where}[{i}]") for i, v in enumerate(value[:3])]
        out.append(parse_angle(value[3], f"{where} phi"))
    else:
        out = [number(v, f"{where}[{i}]") for i, v in enumerate(value)]
    from scara.core.validate import POSITION_MAX

    for i, v in enumerate(out):
        if abs(v) > POSITION_MAX:
            name = f"{where} phi" if size == 4 and i == 3 else f"{where}[{i}]"
            raise ScenarioError(
                f"{name} = {v:g} is beyond +-{POSITION_MAX:g} (m or rad): no arm reaches that far"
            )
    return np.array(out, dtype=float)


def number(value: Any, where: str, positive: bool = False, nonnegative: bool = False) -> float:
    """A finite TOML number (``positive``: > 0, ``nonnegative``: >= 0), else a ScenarioError
    whose message starts with ``where`` (the checks of :func:`scara.validate.as_scalar`)."""
    try:
        return as_scalar(value, where, positive=positive, nonnegative=nonnegative)
    except InputError as exc:
        raise ScenarioError(str(exc)) from None


def _check_keys(table: Any, allowed: set[str], where: str) -> dict:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: expected a table, got {show(table)}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown keys {unknown}; allowed: {sorted(allowed)}")
    return table


def build(data: dict, source: str = "scenario") -> Trajectory:
    """Build a trajectory from a parsed scenario table."""
    _check_keys(data, TOP_KEYS, "scenario")
    duration = number(data.get("duration", 60.0), "duration", positive=True)
    ell = number(data.get("orientation_length", 0.1), "orientation_length")
    if ell < 0:
        raise ScenarioError(f"orientation_length must be >= 0 m/rad, got {ell:g}")
    timing = data.get("timing", "per_segment")
    if not isinstance(timing, str) or timing not in ("per_segment", "global", "tabulated"):
        raise ScenarioError(
            f"timing must be 'per_segment', 'global' or 'tabulated', got {show(timing)}"
        )
    elbow = data.get("elbow", "positive")
    if not isinstance(elbow, str) or elbow not in ("positive", "negative"):
        raise ScenarioError(f"elbow must be 'positive' or 'negative', got {show(elbow)}")
    name = data.get("name", source)
    if not isinstance(name, str):
        raise ScenarioError(f"name must be a string, got {show(name)}")
    raw = data.get("waypoints")
    if not isinstance(raw, list) or len(raw) < 2:
        got = f"{len(raw)} waypoint(s)" if isinstance(raw, list) else show(raw)
        raise ScenarioError(f"waypoints: need a list of at least two [x, y, z, phi], got {got}")
    if len(raw) > MAX_WAYPOINTS:
        raise ScenarioError(f"waypoints: {len(raw)} waypoints, at most {MAX_WAYPOINTS} allowed")
    wps = [_vector(w, 4, f"waypoint {k + 1}") for k, w in enumerate(raw)]
    for k in range(len(wps) - 1):
        if np.allclose(wps[k], wps[k + 1], atol=1e-12, rtol=0.0):
            raise ScenarioError(f"waypoints {k + 1} and {k + 2} are identical: {wps[k].tolist()}")

    prims = _segments(data.get("segments"), wps)
    blends = _blends(data.get("blends", []), len(wps))
    if blends and timing == "global":
        raise ScenarioError("blends need timing = 'per_segment' (the global spline does not stop)")
    if timing == "tabulated" or "profile" in data:
        return _tabulated(data, prims, blends, ell, name, elbow)

    measures = np.array(
        [math.hypot(p.length, ell * (p.end[3] - p.start[3])) for p in prims], dtype=float
    )
    bad = np.flatnonzero(~np.isfinite(measures) | (measures <= 0.0))
    if bad.size:
        i = int(bad[0])
        raise ScenarioError(
            f"{prims[i].name}: its length measure is {measures[i]:g}; it must be finite and > 0 "
            "(coordinates too large, or no motion)"
        )
    total = duration + sum(blends.values())
    T = total * measures / measures.sum()
    if not np.all(np.isfinite(T)) or not np.all(T > 0.0):
        raise ScenarioError(
            f"duration = {duration:g} s cannot be split over the segments (the time of a segment "
            "is not a finite positive number)"
        )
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
    return Trajectory(prims, laws, knots, blended=sorted(blends), name=name, elbow=elbow)


def _tabulated(data: dict, prims: list[Primitive], blends: dict, ell: float, name: str,
               elbow: str) -> Trajectory:  # fmt: skip
    """The trajectory of a ``[profile]`` (timing = "tabulated"): see :mod:`.profile`."""
    from scara.motion.trajectory.profile import SpeedProfile

    if data.get("timing") != "tabulated":
        raise ScenarioError("a [profile] table needs timing = 'tabulated'")
    for key, why in (("duration", "the duration follows from the profile"),
                     ("blends", "the profile times the path itself")):  # fmt: skip
        if key in data and (key != "blends" or blends):
            raise ScenarioError(f"timing = 'tabulated' takes no {key}: {why}")
    table = _check_keys(data.get("profile"), {"s", "sd"}, "profile")
    cols = []
    for key in ("s", "sd"):
        raw = table.get(key)
        if not isinstance(raw, list):
            raise ScenarioError(f"profile: {key} must be a list of numbers, got {show(raw)}")
        cols.append([number(v, f"profile {key}[{i}]") for i, v in enumerate(raw)])
    return SpeedProfile(*cols).trajectory(prims, ell, name=name, elbow=elbow)


def _segments(raw: Any, wps: list[np.ndarray]) -> list[Primitive]:
    n = len(wps)
    if raw is None:  # lines between consecutive waypoints
        raw = [{"type": "line", "from": k + 1, "to": k + 2} for k in range(n - 1)]
    if not isinstance(raw, list) or not raw:
        raise ScenarioError(f"segments: expected a non-empty list of tables, got {show(raw)}")
    prims: list[Primitive] = []
    expected_from = 1
    for i, seg in enumerate(raw):
        where = f"segment {i + 1}"
        kind = seg.get("type") if isinstance(seg, dict) else None
        if not isinstance(kind, str) or kind not in SEGMENT_KEYS:
            raise ScenarioError(
                f"{where}: type must be one of {sorted(SEGMENT_KEYS)}, got {show(kind)}"
            )
        _check_keys(seg, SEGMENT_KEYS[kind], where)
        a, b = seg.get("from"), seg.get("to")
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in (a, b)):
            raise ScenarioError(
                f"{where}: 'from' and 'to' must be waypoint numbers (1..{n}), got "
                f"from = {show(a)}, to = {show(b)}"
            )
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
        raise ScenarioError(
            f"blends: expected a list of tables {{at = k, dt = seconds}}, got {show(raw)}"
        )
    out: dict[int, float] = {}
    for i, b in enumerate(raw):
        where = f"blend {i + 1}"
        _check_keys(b, BLEND_KEYS, where)
        at = b.get("at")
        if not isinstance(at, int) or isinstance(at, bool) or not 1 <= at <= n:
            raise ScenarioError(f"{where}: 'at' must be a waypoint number 1..{n}, got {show(at)}")
        if at in (1, n):
            raise ScenarioError(
                f"{where}: cannot blend at the {'first' if at == 1 else 'last'} waypoint ({at}); "
                f"allowed: 2..{n - 1}"
            )
        if at - 1 in out:
            first = 1 + next(j for j, o in enumerate(raw) if o.get("at") == at)
            raise ScenarioError(
                f"{where}: a second blend at waypoint {at} (blend {first} is there already); "
                "one blend per waypoint"
            )
        out[at - 1] = number(b.get("dt"), f"{where} dt", positive=True)
    return out
