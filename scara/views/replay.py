"""Meshcat replay of a run: live in the browser, or as a standalone HTML file.

The arm is drawn from the URDF's visual geometry (boxes and cylinders, read with yourdfpy)
and moved with Pinocchio's frame placements; a scrubbable Meshcat animation carries the
motion. The desired path is a line, the actual end-effector trail a second line, and an
optional translucent ghost shows the reference configuration. One camera,
:func:`replay_camera`, frames the arm over the run and both paths, for the live view and the
standalone page alike. A standalone HTML is built in-process (``scara._meshcat_static``, no
server) and shows the run's name and clock over the view; the live viewer's server listens
on 127.0.0.1 and ends with this process (``scara._meshcat_server``, :class:`LiveViewer`).
Only these two modules and :mod:`scara.views.replay_arm` (on first use) import meshcat.

This module is the replay's public face: it writes the pages and runs ``scara replay``, and
re-exports the parts, each a module of its own: :mod:`scara.views.replay_arm` (the arm's
shapes and placements), :mod:`scara.views.replay_run` (a run as the replay reads it),
:mod:`scara.views.replay_camera`, :mod:`scara.views.replay_scene` (the scene and its
animation) and :mod:`scara.views.replay_live` (the live viewer and its server).

Example::

    from scara import load_robot
    from scara.views import replay
    from scara.motion.runfile import load_npz

    run = load_npz("results/seed-study/control/adaptive.npz", ("t", "q"))
    html = replay.standalone_html(load_robot(), run, "adaptive")  # one page, opens offline
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from scara.core.errors import OutputError, ScaraError
from scara.core.io import write_text
from scara.model.robot import Robot, load_robot
from scara.motion.runfile import load_npz
from scara.views import _meshcat_server
from scara.views.replay_arm import RX90, _meshcat
from scara.views.replay_camera import (
    ASPECT,
    AZIMUTH,
    CAMERA_SAMPLES,
    ELEVATION,
    FOV,
    MARGIN,
    Camera,
    frame_points,
    replay_camera,
    set_camera,
)
from scara.views.replay_live import LiveViewer, _live_visualizer, _sigterm_as_exit
from scara.views.replay_run import (
    _controller_title,
    _ghost_configurations,
    as_arrays,
    recorded_arm,
    run_name,
)
from scara.views.replay_scene import (
    COLORS,
    FPS,
    GHOST_SCALE,
    MAX_FRAMES,
    ReplayScene,
    build_scene,
    frame_count,
)

if TYPE_CHECKING:
    from scara.motion.simulation import SimResult

__all__ = [
    "ASPECT",
    "AZIMUTH",
    "CAMERA_SAMPLES",
    "COLORS",
    "ELEVATION",
    "FOV",
    "FPS",
    "GHOST_SCALE",
    "MARGIN",
    "MAX_FRAMES",
    "RX90",
    "Camera",
    "LiveViewer",
    "ReplayScene",
    "as_arrays",
    "build_scene",
    "frame_count",
    "frame_points",
    "recorded_arm",
    "replay_camera",
    "replay_file",
    "run_name",
    "set_camera",
    "standalone_html",
    "write_replays",
]


def write_replays(
    runs: Mapping[str, Path], out_dir: Path, robot: Robot | None = None
) -> list[Path]:
    """One standalone HTML replay per run file, built in-process (no server, no socket)."""
    robot = robot or load_robot()
    paths = []
    for name, npz in runs.items():
        run = load_npz(npz, ("t", "q"))
        frame_count(run["t"], source=str(npz))  # as build_scene does, with the file's name
        page = standalone_html(robot, run, name)
        paths.append(write_text(Path(out_dir) / f"{name}.html", page))
    return paths


def standalone_html(
    robot: Robot,
    run: Mapping[str, np.ndarray] | SimResult,
    name: str,
    speed: float = 1.0,
    ghost: bool = True,
) -> str:
    """The replay of ``run`` as one HTML page that opens offline, built with no server.

    Over the view: the controller in words and the run's ``name``, the run's time ``t`` [s]
    as the animation plays (or is scrubbed), and the legend of the paths and the ghost.
    """
    from scara.views._meshcat_static import add_overlay

    arrays = as_arrays(run)
    vis = _static_visualizer()
    scene = build_scene(vis, robot, arrays, speed=speed, ghost=ghost)
    legend = {"desired path": COLORS["desired"], "actual path": COLORS["actual"]}
    if ghost and _ghost_configurations(robot, arrays) is not None:
        legend["reference (ghost)"] = COLORS["ghost"]
    clock = (scene.t_start, scene.t_end, scene.frames, FPS, speed)
    page = vis.static_html()
    return add_overlay(page, name, _controller_title(arrays) or name, *clock, legend=legend)


def _static_visualizer():
    """A Meshcat visualizer that records its scene for ``static_html()``; it starts no server."""
    from scara.views._meshcat_static import RecordingWindow

    return _meshcat().Visualizer(window=RecordingWindow())


def _html_target(html: object, run: object) -> Path:
    """The ``--html`` output path, refused (OutputError) before any work when it is not a
    path, ends with a separator, names a folder, or is the run file itself (data loss)."""
    from scara.core.io import check_path_argument

    out = check_path_argument(html, "the --html path", output=True)
    if out.is_dir():
        raise OutputError(f"cannot write {out}: it is a folder; give the path of an .html file")
    try:
        src = check_path_argument(run, "the run file path")
    except ScaraError:
        return out  # load_npz names the bad run argument
    same = os.path.realpath(out) == os.path.realpath(src)
    if not same and out.exists() and src.exists():
        try:
            same = os.path.samefile(out, src)
        except OSError:
            same = False
    if same:
        raise OutputError(
            f"cannot write the replay to {out}: it is the run file being replayed; "
            "give another path"
        )
    return out


def replay_file(
    run: str | Path,
    html: str | Path | None = None,
    speed: float = 1.0,
    urdf: str | Path | None = None,
    ghost: bool = True,
    host: str = "127.0.0.1",
) -> None:
    """``scara replay``: a run file as a standalone HTML (no server), or live in the browser.

    The arm is the one the run file records (:func:`recorded_arm`), or ``urdf``. The live
    viewer's web server listens on ``host`` (127.0.0.1 unless the user widens it,
    with a warning); its ZeroMQ port is always on 127.0.0.1. The server stops when this
    function returns, on Ctrl-C and on SIGTERM, and by itself if this process is killed.
    """
    html_path = None if html is None else _html_target(html, run)
    data = load_npz(run, ("t", "q"))
    n = frame_count(data["t"], speed, source=str(run))
    loopback = _meshcat_server.is_loopback(host)
    robot = recorded_arm(data, run, urdf)
    nq = np.shape(data["q"])[1] if np.ndim(data["q"]) == 2 else None
    if nq != robot.nq:  # before any server or warning: an error is the only line
        arm = str(urdf if urdf is not None else robot.urdf_path)
        raise ScaraError(
            f"{run}: the run has q of shape {np.shape(data['q'])}, for {nq} joints; {arm} has "
            f"{robot.nq} (give the run's arm with --urdf)"
        )
    if html is not None:
        page = standalone_html(robot, data, run_name(data, run), speed=speed, ghost=ghost)
        write_text(html_path, page)  # type: ignore[arg-type]
        print(f"wrote {html} ({n} frames; open it in a browser, works offline)")
        return
    with _sigterm_as_exit():
        server = _meshcat_server.start_server(host)
        vis = None
        try:
            if not loopback:
                print(
                    f"scara: warning: the Meshcat viewer at {server.web_url} is open beyond"
                    " loopback",
                    file=sys.stderr,
                )
            vis = _live_visualizer(server.zmq_url)
            build_scene(vis, robot, data, speed=speed, ghost=ghost)
            print(f"Meshcat replay of {run} at {server.web_url}  ({n} frames) - Ctrl-C to stop")
            sys.stdout.flush()
            while server.proc.poll() is None:
                time.sleep(0.5)
            raise ScaraError(f"the Meshcat server exited with status {server.proc.returncode}")
        except KeyboardInterrupt:
            pass
        finally:
            if vis is not None:
                vis.window.zmq_socket.close(linger=0)
            server.stop()
