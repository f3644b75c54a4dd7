"""A run as the replay reads it: its arrays, its joint reference (the ghost), its name and
its controller in words, from a run file or a :class:`~scara.simulation.SimResult`.

A run file is data: nothing it names is imported.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from scara.model.robot import Robot

if TYPE_CHECKING:
    from scara.motion.simulation import SimResult


def _ghost_configurations(robot: Robot, run: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """The run's joint reference q_ref (every controller's run file holds its own), or None
    when the run has none (absent or not finite): no ghost then."""
    q_ref = run.get("q_ref")
    if q_ref is not None and np.all(np.isfinite(q_ref)):
        return q_ref
    return None


def as_arrays(run: Mapping[str, np.ndarray] | SimResult) -> Mapping[str, np.ndarray]:
    """A run as the replay reads it: a mapping of arrays (a run file's) as it is, or a
    :class:`~scara.simulation.SimResult`'s ``t``, ``q``, ``x``, ``x_ref``, ``q_ref`` and its
    name and controller as ``meta``."""
    if isinstance(run, Mapping):
        return run
    keys = ("t", "q", "x", "x_ref", "q_ref")
    out = {k: np.asarray(getattr(run, k)) for k in keys if getattr(run, k, None) is not None}
    meta = {
        "name": getattr(run, "name", ""),
        "controller": getattr(run, "controller", ""),
        "title": getattr(run, "title", ""),
    }
    out["meta"] = np.array(json.dumps(meta))
    return out


def _meta(run: Mapping[str, np.ndarray]) -> dict:
    """The run file's ``meta`` record (a JSON text the study writes), or {}."""
    try:
        meta = json.loads(str(run["meta"]))
    except (KeyError, TypeError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def run_name(run: Mapping[str, np.ndarray], path: str | Path) -> str:
    """The name a run file gives itself (``meta["name"]``), else its file name without .npz."""
    name = _meta(run).get("name")
    return name if isinstance(name, str) and name.strip() else Path(path).stem


def _controller_title(run: Mapping[str, np.ndarray]) -> str | None:
    """The controller in words (``Robust control``) as the run file records it (``meta``'s
    ``title``), or None if it records none.

    A run file is data: the controller it names is never looked up, so nothing it holds is
    imported. Files written before the title was recorded fall back to the registry's own
    classes by their exact key (a dictionary look-up, which imports nothing).
    """
    meta = _meta(run)
    title = meta.get("title")
    if isinstance(title, str) and title.strip():
        return title
    from scara.motion.control import CONTROLLERS

    controller = meta.get("controller")
    if isinstance(controller, str) and controller in CONTROLLERS:
        return CONTROLLERS[controller].title
    return None


def recorded_arm(run: Mapping[str, np.ndarray], source: str | Path, urdf=None) -> Robot:
    """The arm a replay draws: ``urdf`` when given (``--urdf``), else the URDF the run file
    records as its plant's (``meta["plant"]["urdf"]``), else the reference arm.

    The recorded file is checked against the SHA-256 the run recorded with it: a changed file
    is drawn with a one-line warning that names it.

    Raises:
        RunFileError: the run records a URDF that no longer exists (give ``--urdf``).
    """
    import hashlib
    import warnings

    from scara.core.errors import RunFileError
    from scara.model.robot import load_robot

    if urdf is not None:
        return load_robot(urdf)
    plant = _meta(run).get("plant")
    path = plant.get("urdf") if isinstance(plant, dict) else None
    if not isinstance(path, str) or not path:
        return load_robot()  # a run file that records no plant: the reference arm
    try:
        with open(path, "rb") as f:
            digest = hashlib.sha256(f.read()).hexdigest()
    except OSError as exc:
        reason = "it does not exist" if isinstance(exc, FileNotFoundError) else exc.strerror
        raise RunFileError(
            f"{source}: the run's arm {path} cannot be read ({reason}); give the arm with --urdf"
        ) from None
    recorded = plant.get("sha256")
    if isinstance(recorded, str) and recorded != digest:
        warnings.warn(
            f"{path} changed since {source} was recorded (sha256 {digest[:12]}..., the run"
            f" recorded {recorded[:12]}...): the replay draws the file as it is now",
            stacklevel=2,
        )
    return load_robot(path)
