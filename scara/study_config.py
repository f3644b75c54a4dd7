"""The study scenario (TOML): which path, which gains, which runs.

A study file has the tables ``[study]``, ``[kinematics]``, ``[clik.<scheme>]`` and
``[control.*]`` of ``scenarios/seed_study.toml``; any table or key left out takes the seed
study's value. A trajectory scenario (a file with ``waypoints``) is accepted too: it is run
with the seed study's settings.
"""

from __future__ import annotations

import copy
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scara.errors import ScenarioError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SEED_STUDY = Path(__file__).resolve().parent.parent / "scenarios" / "seed_study.toml"
SCHEMES = ("inverse", "transpose", "pseudoinverse", "second_order")


@dataclass(frozen=True)
class StudyConfig:
    name: str
    path_file: Path
    dt: float
    payload: float
    ellipsoid_th2_deg: list[float]
    clik: dict[str, dict[str, Any]]
    reference_scheme: str
    robust: dict[str, Any]
    adaptive: dict[str, Any]
    operational_space: dict[str, Any]
    source: Path


def _read(path: Path) -> dict:
    if not path.is_file():
        raise ScenarioError(f"{path}: scenario file not found")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None


def _merge(base: dict, over: dict, where: str, path: Path) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if k not in base:
            raise ScenarioError(f"{path}: unknown key {where}{k!r}; allowed: {sorted(base)}")
        if isinstance(base[k], dict):
            if not isinstance(v, dict):
                raise ScenarioError(f"{path}: {where}{k} must be a table")
            out[k] = _merge(base[k], v, f"{where}{k}.", path)
        else:
            out[k] = v
    return out


def load_study(path: str | Path | None = None) -> StudyConfig:
    """Read a study (or trajectory) scenario; missing settings take the seed study's."""
    seed = _read(SEED_STUDY)
    src = Path(path) if path is not None else SEED_STUDY
    data = _read(src)
    if "waypoints" in data:  # a bare trajectory scenario
        merged = copy.deepcopy(seed)
        path_file = src
    else:
        merged = _merge(seed, data, "", src)
        path_file = (src.parent / merged["study"]["path"]).resolve()
    st = merged["study"]
    for key in ("dt", "payload"):
        if not isinstance(st[key], int | float) or isinstance(st[key], bool):
            raise ScenarioError(f"{src}: study.{key} must be a number")
    if not st["dt"] > 0:
        raise ScenarioError(f"{src}: study.dt must be > 0 s, got {st['dt']}")
    ctrl = merged["control"]
    if ctrl["reference"] not in SCHEMES:
        raise ScenarioError(f"{src}: control.reference must be one of {SCHEMES}")
    eps = ctrl["robust"]["eps"]
    if not isinstance(eps, list) or not eps:
        raise ScenarioError(f"{src}: control.robust.eps must be a non-empty list")
    return StudyConfig(
        name=str(st["name"]),
        path_file=path_file,
        dt=float(st["dt"]),
        payload=float(st["payload"]),
        ellipsoid_th2_deg=[float(v) for v in merged["kinematics"]["ellipsoid_th2_deg"]],
        clik={s: dict(merged["clik"][s]) for s in SCHEMES},
        reference_scheme=ctrl["reference"],
        robust=dict(ctrl["robust"]),
        adaptive=dict(ctrl["adaptive"]),
        operational_space=dict(ctrl["operational_space"]),
        source=src,
    )
