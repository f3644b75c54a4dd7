"""A run's scene in a Meshcat viewer: the arm, its ghost, the paths, the camera and the
animation (:func:`build_scene`), with no more frames than a page can hold (:func:`frame_count`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from scara.core.errors import RunFileError, ScaraError
from scara.model.robot import Robot
from scara.views.replay_arm import _meshcat, _placements, _visuals
from scara.views.replay_camera import Camera, replay_camera, set_camera
from scara.views.replay_run import _ghost_configurations, as_arrays

if TYPE_CHECKING:
    from scara.motion.simulation import SimResult

FPS = 25  # animation frames per second of playback
MAX_FRAMES = 30_000  # 20 min of playback; a frame (arm and ghost) is ~2 kB of HTML, ~1 ms to build
GHOST_SCALE = 1.03  # the ghost's shapes are drawn this much larger than the arm's
#: the paths and the ghost: green, crimson and violet, apart from each other and from the
#: arm's own materials (grey, orange, blue, dark in the reference URDF) by a CIE76 colour
#: difference of 40 or more among the three and 25 or more from the arm (tests/test_replay.py)
COLORS = {"desired": 0x00A651, "actual": 0xE0115F, "ghost": 0xA05AFF}


@dataclass(frozen=True)
class ReplayScene:
    """What :func:`build_scene` put in the viewer."""

    frames: int  # animation frames, at FPS
    t_start: float  # [s] time of the run at the first frame
    t_end: float  # [s] time of the run at the last frame
    camera: Camera


def build_scene(
    vis,
    robot: Robot,
    run: Mapping[str, np.ndarray] | SimResult,
    speed: float = 1.0,
    ghost: bool = True,
) -> ReplayScene:
    """Fill ``vis`` with the arm, the paths, the camera and the animation of ``run``."""
    mc = _meshcat()
    g = mc.geometry
    arrays = as_arrays(run)
    t, q = arrays["t"], arrays["q"]
    n_frames = frame_count(t, speed)
    if q.ndim != 2 or q.shape[1] != robot.nq:
        raise ScaraError(f"the run has q of shape {q.shape}; the robot has {robot.nq} joints")
    visuals = _visuals(robot)
    links = [name for name in visuals if robot.model.existFrame(name)]
    vis.delete()
    q_ghost = _ghost_configurations(robot, arrays) if ghost else None
    trees = [("arm", 1.0)] + ([("ghost", 0.25)] if q_ghost is not None else [])
    for tree, opacity in trees:
        for link in links:
            for i, v in enumerate(visuals[link]):
                material = g.MeshLambertMaterial(
                    color=v.color if tree == "arm" else COLORS["ghost"],
                    opacity=opacity,
                    transparent=opacity < 1,
                )
                vis[f"{tree}/{link}/v{i}"].set_object(v.shape, material)
                scale = 1.0 if tree == "arm" else GHOST_SCALE  # no flicker where they overlap
                vis[f"{tree}/{link}/v{i}"].set_transform(v.T @ np.diag([scale] * 3 + [1.0]))
    stride = max(1, len(t) // 4000)
    x_ref = arrays.get("x_ref")
    if x_ref is not None and np.all(np.isfinite(x_ref[:, :3])):
        pts = np.ascontiguousarray(x_ref[::stride, :3].T, dtype=np.float32)
        material = g.LineBasicMaterial(color=COLORS["desired"], linewidth=2)
        vis["path/desired"].set_object(g.Line(g.PointsGeometry(pts), material))
    if "x" in arrays:
        pts = np.ascontiguousarray(arrays["x"][::stride, :3].T, dtype=np.float32)
        material = g.LineBasicMaterial(color=COLORS["actual"], linewidth=2)
        vis["path/actual"].set_object(g.Line(g.PointsGeometry(pts), material))
    camera = replay_camera(robot, arrays, ghost=ghost)
    set_camera(vis, camera)

    frame_times = np.linspace(t[0], t[-1], n_frames)
    idx = np.clip(np.searchsorted(t, frame_times), 0, len(t) - 1)
    anim = mc.animation.Animation(default_framerate=FPS)
    for f, k in enumerate(idx):
        with anim.at_frame(vis, f) as frame:
            for link, T in zip(links, _placements(robot, links, q[k])):
                frame[f"arm/{link}"].set_transform(T)
            if q_ghost is not None:
                for link, T in zip(links, _placements(robot, links, q_ghost[k])):
                    frame[f"ghost/{link}"].set_transform(T)
    for link, T in zip(links, _placements(robot, links, q[0])):
        vis[f"arm/{link}"].set_transform(T)
    if q_ghost is not None:
        for link, T in zip(links, _placements(robot, links, q_ghost[0])):
            vis[f"ghost/{link}"].set_transform(T)
    vis.set_animation(anim, play=True, repetitions=1)
    return ReplayScene(n_frames, float(t[0]), float(t[-1]), camera)


def frame_count(t: np.ndarray, speed: float = 1.0, source: str = "the run") -> int:
    """Animation frames for the span of ``t`` [s] played ``speed`` times faster, at :data:`FPS`.

    Raises:
        ScaraError: ``speed`` is not a finite positive number.
        RunFileError: ``t`` has no finite span, or the replay would need more than
            :data:`MAX_FRAMES` frames (checked before any frame is built).
    """
    try:
        ok = bool(np.isfinite(speed) and speed > 0)
    except TypeError:
        ok = False
    if not ok:
        raise ScaraError(f"speed must be a finite number > 0, got {speed!r}")
    if np.ndim(t) != 1 or len(t) == 0:
        raise RunFileError(f"{source}: t must be a non-empty 1-D array, got shape {np.shape(t)}")
    t0, t1 = float(t[0]), float(t[-1])
    duration = t1 - t0  # [s]
    if not (np.isfinite(duration) and duration >= 0):
        raise RunFileError(f"{source}: t runs from {t0:g} to {t1:g} s, not a finite span")
    n = duration / speed * FPS + 1
    if n > MAX_FRAMES:
        frames = f"{int(n):,}" if n < 1e15 else f"{n:.3g}"
        raise RunFileError(
            f"{source}: replaying {duration:g} s at speed {speed:g} needs {frames} animation"
            f" frames ({FPS} per second of playback), more than the limit of {MAX_FRAMES:,}"
            f" ({(MAX_FRAMES - 1) / FPS:g} s of playback); raise --speed or replay a shorter run"
        )
    return max(2, int(n))
