"""A campaign file, read and checked: :func:`load_campaign` and :class:`CampaignConfig`.

A campaign file names a study file (its arm, path and ``[[runs]]``), the samples and the
uncertainty (:class:`scara.campaign.uncertainty.Uncertainty`)::

    [campaign]
    study = "seed_study.toml"        # relative to this file
    samples = 200
    seed = 0
    runs = ["computed_torque", "pd_gravity"]   # optional: a subset of the study's runs
    saturated_out = 0.25             # optional: above it a run is "saturated-out"
    [uncertainty]
    mass_scale = { dist = "truncnormal", mean = 1.0, std = 0.1, low = 0.7, high = 1.3 }

Every check is made here, up front, with a message naming the key: a campaign that starts
has a valid file.
"""

from __future__ import annotations

import numbers
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scara.apps.study_config import RunSpec, StudyConfig, load_study
from scara.core.errors import InputError, OutputError, ScaraError, ScenarioError
from scara.core.validate import describe
from scara.model.uncertainty import Uncertainty
from scara.motion.trajectory.scenario import read_toml

MAX_SAMPLES = 1_000_000
SATURATED_OUT = 0.25  # a run whose most saturated joint is at its limit longer is saturated-out


@dataclass(frozen=True)
class CampaignConfig:
    study: StudyConfig
    samples: int
    seed: int
    uncertainty: Uncertainty
    runs: tuple[RunSpec, ...]
    source: Path
    saturated_out: float = SATURATED_OUT


def load_campaign(path: str | Path, samples: int | None = None, seed: int | None = None):
    """Read and check a campaign file (see the module docstring); ``samples`` and ``seed``
    (whole numbers, NumPy's too) override the file's, whose own values are checked all the
    same.

    Raises:
        ScenarioError: a bad key or value in the file (or its study), naming it.
        InputError: ``path`` is not a path, or ``samples`` or ``seed`` is not a whole number
            in its range.
    """
    if isinstance(path, bytes) or not isinstance(path, str | os.PathLike):
        raise InputError(
            f"path must be a campaign file path (str or pathlib.Path), got {describe(path)}"
        )
    try:
        src = Path(path)
    except Exception as exc:  # an os.PathLike whose __fspath__ fails, or is not text
        raise InputError(f"path: {type(path).__name__} is not a usable path: {exc}") from None
    if not src.is_absolute():
        _check_current_folder(f"cannot read the campaign file {src}", ScenarioError)
    if samples is not None:
        samples = _whole_arg(samples, "samples", 1)
    if seed is not None:
        seed = _whole_arg(seed, "seed", 0)
    data = read_toml(src, "campaign")
    unknown = sorted(set(data) - {"campaign", "uncertainty"})
    if unknown:
        raise ScenarioError(f"{src}: unknown key {unknown[0]!r}; allowed: campaign, uncertainty")
    camp = data.get("campaign", {})
    if not isinstance(camp, dict) or "study" not in camp:
        raise ScenarioError(f"{src}: the [campaign] table must name its study file (study = ...)")
    allowed = {"study", "samples", "seed", "runs", "saturated_out"}
    extra = sorted(set(camp) - allowed)
    if extra:
        raise ScenarioError(
            f"{src}: unknown key 'campaign.{extra[0]}'; allowed: {', '.join(sorted(allowed))}"
        )
    if not isinstance(camp["study"], str):
        raise ScenarioError(f"{src}: campaign.study must be a file path (a string)")
    # the file's own values are checked even when the arguments replace them
    n = _whole(camp.get("samples", 100), "samples", src, 1)
    s = _whole(camp.get("seed", 0), "seed", src, 0)
    n, s = samples if samples is not None else n, seed if seed is not None else s
    sat = camp.get("saturated_out", SATURATED_OUT)
    if isinstance(sat, bool) or not isinstance(sat, numbers.Real) or not 0.0 <= sat <= 1.0:
        raise ScenarioError(
            f"{src}: campaign.saturated_out must be a fraction of the run in [0, 1], got {sat!r}"
        )
    study = load_study(src.parent / camp["study"])
    names = camp.get("runs", [r.name for r in study.runs])
    known = {r.name: r for r in study.runs}
    if not isinstance(names, list) or not names or not all(isinstance(x, str) for x in names):
        raise ScenarioError(f"{src}: campaign.runs must be a non-empty list of run names")
    for k, name in enumerate(names):
        if name not in known:
            raise ScenarioError(
                f"{src}: campaign.runs: no run {name!r} in {study.source}; runs: {', '.join(known)}"
            )
        if name in names[:k]:
            raise ScenarioError(
                f"{src}: campaign.runs: run {name!r} is listed twice (at {names.index(name)} "
                f"and {k}); list each run once"
            )
    unc = Uncertainty.from_dict(data.get("uncertainty", {}), study.nv, f"{src}: uncertainty")
    runs = tuple(known[x] for x in names)
    if isinstance(unc.mass_scale, tuple) or unc.payload is not None:
        from scara.model.robot import load_robot

        unc.check_robot(load_robot(study.urdf), max(float(r.payload) for r in runs),
                        f"{src}: uncertainty")  # fmt: skip
    return CampaignConfig(study, n, s, unc, runs, src, float(sat))


def _is_whole(v: Any) -> bool:
    """An integer, Python's or NumPy's (not a bool)."""
    return isinstance(v, numbers.Integral) and not isinstance(v, bool | np.bool_)


def _whole(v: Any, key: str, src: Path, low: int) -> int:
    if not _is_whole(v) or not low <= v <= MAX_SAMPLES:
        raise ScenarioError(
            f"{src}: campaign.{key} must be a whole number in [{low}, {MAX_SAMPLES}], got {v!r}"
        )
    return int(v)


def _whole_arg(v: Any, key: str, low: int, high: int = MAX_SAMPLES) -> int:
    """An argument that must be a whole number in [low, high] (NumPy's integers too)."""
    if not _is_whole(v) or not low <= v <= high:
        raise InputError(f"{key} must be a whole number in [{low}, {high}], got {describe(v)}")
    return int(v)


def _check_current_folder(what: str, error: type[ScaraError] = OutputError) -> None:
    """The current folder exists (a relative path needs it, and so does a local worker's
    process, which starts there), or an ``error`` that begins with ``what``."""
    try:
        os.getcwd()
    except FileNotFoundError:
        try:  # Linux names the deleted folder; elsewhere the shell's $PWD may
            name = " " + os.readlink("/proc/self/cwd").removesuffix(" (deleted)")
        except OSError:
            pwd = os.environ.get("PWD", "")
            name = f" {pwd}" if os.path.isabs(pwd) and not os.path.isdir(pwd) else ""
        raise error(
            f"{what}: the current folder{name} no longer exists (it was deleted); change to an "
            "existing folder and run the command again"
        ) from None
