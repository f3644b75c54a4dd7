"""The study file read against its schema, the seed study, and merged with it.

The schema is ``scenarios/seed_study.toml`` itself: a key the seed does not have is refused
with the allowed keys, a value must have the type of the seed's value (a table, a number, a
non-empty list of numbers, a string; a boolean is never a number), numbers must be finite and
in their range (:data:`POSITIVE`, :data:`NONNEGATIVE`), and any table or key left out takes
the seed's value. A bare trajectory scenario (a file with ``waypoints``) takes all the seed's
settings and runs. Each failure is a one-line :class:`~scara.core.errors.ScenarioError` that
names the key.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scara import data as shipped_data
from scara.core.errors import ScaraError, ScenarioError
from scara.motion.clik import SCHEMES as CLIK_SCHEMES
from scara.motion.trajectory.scenario import number, read_toml_file, show

SEED_STUDY = shipped_data.path(shipped_data.SEED_STUDY)  # in the package: scara/data/scenarios
SCHEMES = tuple(CLIK_SCHEMES)  # the registry's names, in the study's order
MIN_DT = 1e-6  # [s] a control or CLIK step finer than 1 us is a typing error, not a study
MAX_PAYLOAD = 1000.0  # [kg] beyond any SCARA: a larger payload is a typing error
POSITIVE = {
    "study.dt",
    "clik.inverse.K",
    "clik.transpose.K",
    "clik.pseudoinverse.K",
    "clik.second_order.KP",
    "clik.second_order.KD",
}
NONNEGATIVE = {
    "study.payload",
    "clik.pseudoinverse.k0",
    "clik.pseudoinverse.k_range",
    "clik.pseudoinverse_joint_range.k0",
    "clik.pseudoinverse_joint_range.k_range",
}
POSITIVE |= {"clik.pseudoinverse_joint_range.K"}
CLIK_RUNS = SCHEMES + ("pseudoinverse_joint_range",)  # every [clik.<name>] of the seed
CHOICES = {"control.reference": CLIK_RUNS}
#: CLIK runs of the study besides one per scheme: name -> its scheme (``[clik.<name>]``)
CLIK_VARIANTS = {"pseudoinverse_joint_range": "pseudoinverse"}


@dataclass(frozen=True)
class StudyFile:
    """A study file read and merged with the seed study, before its runs are read.

    Attributes:
        source: the study file.
        merged: its ``[study]``, ``[kinematics]``, ``[clik.<name>]`` and ``[control]`` tables
            checked, over the seed's.
        raw_runs: its ``[[runs]]`` entries as read (the seed's when it has none).
        runs_source: the file those entries come from (the seed study for the seed's).
        defaults: its top-level ``plant`` and ``sensors`` values as read (empty tables for a
            file without them).
        urdf: its ``urdf`` value as read (None: none).
        path_file: the path scenario (``study.path``, or the file itself when bare).
        bare: the file is a bare trajectory scenario, run with the seed study's settings.
        sha256: the SHA-256 of the bytes read (the provenance's ``study_file``).
        path_read: (table, sha256) of the path scenario when it is this file (``bare``),
            so that it is not read again; else None.
        base_runs: the seed study's ``[[runs]]`` entries, to which ``raw_runs`` are added
            (``[study] base = "seed"``); None: ``raw_runs`` are the study's runs.
    """

    source: Path
    merged: dict[str, Any]
    raw_runs: Any
    runs_source: Path
    defaults: dict[str, Any]
    urdf: Any
    path_file: Path
    bare: bool
    sha256: str = ""
    path_read: tuple[dict[str, Any], str] | None = None
    base_runs: Any = None


def read_study_file(path: str | Path | None) -> StudyFile:
    """Read a study (or trajectory) scenario, default the seed study, and merge it with the
    seed's settings; ``study.payload`` and ``study.dt`` checked against :data:`MAX_PAYLOAD`
    and :data:`MIN_DT`.

    Raises:
        ScenarioError: a bad file, key, type or value; the message names the key.
    """
    seed_data, seed_sha = read_toml_file(SEED_STUDY, "scenario")
    seed = copy.deepcopy(seed_data)  # the schema and defaults; seed_data stays as read
    seed.pop("urdf", None)  # the seed's own arm is the default one
    seed_runs = seed.pop("runs")
    if path is None:
        src = SEED_STUDY
    else:
        from scara.core.io import check_path_argument

        try:
            src = check_path_argument(path, "the study scenario path")
        except ScaraError as exc:
            raise ScenarioError(str(exc)) from None
    if src == SEED_STUDY:  # the seed study itself: read once, above
        data, sha = seed_data, seed_sha
    else:
        data, sha = read_toml_file(src, "scenario")
    bare = "waypoints" in data
    if bare:  # a bare trajectory scenario
        merged, raw_runs, file_urdf = copy.deepcopy(seed), seed_runs, None
        defaults: dict[str, Any] = {"plant": {}, "sensors": {}}
        path_file = src
        runs_src, base_runs = SEED_STUDY, None
    else:
        data, runs_base = _without_base(dict(data), src)
        file_urdf = data.pop("urdf", None)
        raw_runs = data.pop("runs", None)
        defaults = {key: data.pop(key, {}) for key in ("plant", "sensors")}
        merged = _checked(data, seed, "", src)
        own_path = isinstance(data.get("study"), dict) and "path" in data["study"]
        base = src.parent if own_path else SEED_STUDY.parent  # the seed's path by default
        _no_nul(merged["study"]["path"], "study.path", src)
        path_file = (base / merged["study"]["path"]).resolve()
        runs_src = src if raw_runs is not None else SEED_STUDY
        base_runs = seed_runs if runs_base == "seed" and raw_runs is not None else None
        raw_runs = seed_runs if raw_runs is None else raw_runs
    st = merged["study"]
    if float(st["payload"]) > MAX_PAYLOAD:
        raise ScenarioError(
            f"{src}: study.payload = {st['payload']:g} kg is above the {MAX_PAYLOAD:g} kg allowed"
        )
    if float(st["dt"]) < MIN_DT:
        raise ScenarioError(f"{src}: study.dt = {st['dt']:g} s is below the {MIN_DT:g} s allowed")
    return StudyFile(
        source=src,
        merged=merged,
        raw_runs=raw_runs,
        runs_source=runs_src,
        defaults=defaults,
        urdf=file_urdf,
        path_file=path_file,
        bare=bare,
        sha256=sha,
        path_read=(data, sha) if bare else None,
        base_runs=base_runs,
    )


#: ``[study] base``: the study whose runs a file's ``[[runs]]`` are added to (without it, a
#: file's runs replace the seed's)
BASES = ("seed",)


def _without_base(data: dict[str, Any], src: Path) -> tuple[dict[str, Any], str | None]:
    """The file's tables without ``study.base``, and its value (None: not given)."""
    st = data.get("study")
    if not isinstance(st, dict) or "base" not in st:
        return data, None
    base = st["base"]
    if not isinstance(base, str) or base not in BASES:
        raise ScenarioError(
            f"{src}: study.base must be {' or '.join(map(repr, BASES))} (the file's [[runs]] "
            f"are then added to the seed study's), got {show(base)}"
        )
    return {**data, "study": {k: v for k, v in st.items() if k != "base"}}, base


def study_urdf(override: str | Path | None, in_file: Any, src: Path) -> Path | None:
    """The study's URDF: ``--urdf`` (relative to the current folder), else the file's
    ``urdf`` (relative to the study file), else None (the reference SCARA)."""
    if override is not None:
        return Path(override)
    if in_file is None:
        return None
    if not isinstance(in_file, str) or not in_file.strip():
        raise ScenarioError(f"{src}: urdf must be a file path (a string), got {kind_of(in_file)}")
    _no_nul(in_file, "urdf", src)
    return (src.parent / in_file).resolve()


def _no_nul(text: Any, key: str, src: Path) -> None:
    """A path from the file holds no NUL character (no file system takes one)."""
    if isinstance(text, str) and "\0" in text:
        raise ScenarioError(f"{src}: {key} {show(text)} holds a NUL character; not a file path")


def _checked(value: Any, default: Any, key: str, src: Path) -> Any:
    """``value`` checked against the seed's ``default`` (types, ranges), defaults filled in."""
    where = key or "the study file"
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise ScenarioError(f"{src}: {where} must be a table, got {kind_of(value)}")
        unknown = sorted(set(value) - set(default))
        if unknown:
            name = f"{key}.{unknown[0]}" if key else unknown[0]
            extra = {"": ["runs", "urdf"], "study": ["base"]}.get(key, [])  # read apart
            allowed = ", ".join(sorted([*default, *extra]))
            hint = ""
            if key == "control" and isinstance(value[unknown[0]], dict):
                hint = (
                    " (a controller's gains are in the [[runs]] entries: see "
                    "scenarios/seed_study.toml)"
                )
            raise ScenarioError(f"{src}: unknown key {name!r}; allowed here: {allowed}{hint}")
        out = copy.deepcopy(default)
        for k, v in value.items():
            out[k] = _checked(v, default[k], f"{key}.{k}" if key else k, src)
        return out
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ScenarioError(f"{src}: {key} must be true or false, got {kind_of(value)}")
        return value
    if isinstance(default, list):
        if not isinstance(value, list):
            raise ScenarioError(f"{src}: {key} must be a list of numbers, got {kind_of(value)}")
        if not value:
            raise ScenarioError(f"{src}: {key} must be a non-empty list of numbers")
        if len(value) > 100:
            raise ScenarioError(f"{src}: {key} has {len(value)} entries, at most 100 allowed")
        return [_number(v, f"{key}[{i}]", key, src) for i, v in enumerate(value)]
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ScenarioError(f"{src}: {key} must be a string, got {kind_of(value)}")
        if not value.strip():
            raise ScenarioError(f"{src}: {key} must not be empty")
        if key in CHOICES and value not in CHOICES[key]:
            raise ScenarioError(
                f"{src}: {key} must be one of {', '.join(CHOICES[key])}, got {value!r}"
            )
        return value
    return _number(value, key, key, src)


def _number(value: Any, where: str, key: str, src: Path) -> float:
    return number(
        value, f"{src}: {where}", positive=key in POSITIVE, nonnegative=key in NONNEGATIVE
    )


def kind_of(value: Any) -> str:
    """What ``value`` is, in words, for a message (``a list [1, 2]``, ``a boolean (true)``)."""
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"a list {show(value)}"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, str):
        return f"a string {show(value)}"
    if isinstance(value, int | float):
        return f"a number ({show(value)})"
    return f"{type(value).__name__} {show(value)}"
