"""Meshcat replay of a run: live in the browser, or as a standalone HTML file.

The arm is drawn from the URDF's visual geometry (boxes and cylinders, read with yourdfpy)
and moved with Pinocchio's frame placements; a scrubbable Meshcat animation carries the
motion. The desired path is a line, the actual end-effector trail a second line, and an
optional translucent ghost shows the reference configuration. One camera,
:func:`replay_camera`, frames the arm over the run and both paths, for the live view and the
standalone page alike. A standalone HTML is built in-process (``scara._meshcat_static``, no
server) and shows the run's name and clock over the view; the live viewer's server listens
on 127.0.0.1 and ends with this process (``scara._meshcat_server``, :class:`LiveViewer`).
These three modules are the only ones that import meshcat.

Example::

    from scara import load_robot
    from scara.views import replay
    from scara.motion.runfile import load_npz

    run = load_npz("results/seed-study/control/adaptive.npz", ("t", "q"))
    html = replay.standalone_html(load_robot(), run, "adaptive")  # one page, opens offline
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin
import yourdfpy

from scara.core.errors import OutputError, RunFileError, ScaraError
from scara.core.io import write_text
from scara.model import kinematics as kin
from scara.model.robot import Robot, load_robot
from scara.motion.runfile import load_npz
from scara.views import _meshcat_server

if TYPE_CHECKING:
    from scara.motion.simulation import SimResult

FPS = 25  # animation frames per second of playback
MAX_FRAMES = 30_000  # 20 min of playback; a frame (arm and ghost) is ~2 kB of HTML, ~1 ms to build
RX90 = np.array(
    [[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]]
)  # Meshcat cylinders lie along y; also the camera's "rotated" frame (three.js is y-up)
FOV = 45.0  # [deg] vertical field of view of the replay's camera (Meshcat's own is 75)
ASPECT = 4 / 3  # width / height the view is framed for; wider windows show more around it
MARGIN = 0.85  # the framed points fill at most this fraction of the half-width and half-height
ELEVATION = 30.0  # [deg] of the camera above the horizontal through its target
AZIMUTH = -45.0  # [deg] of the camera from the direction base -> centre of the scene
CAMERA_SAMPLES = 200  # configurations of the run whose arm is framed (evenly spread)
GHOST_SCALE = 1.03  # the ghost's shapes are drawn this much larger than the arm's
COLORS = {"desired": 0x2266FF, "actual": 0xFF3322, "ghost": 0x55AAFF}  # paths and ghost


def _meshcat():
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
    except ImportError:  # pragma: no cover
        raise ScaraError("the replay needs meshcat: pip install meshcat") from None
    return meshcat


def _rgba_hex(rgba) -> tuple[int, float]:
    r, g, b, a = (list(rgba) + [1.0] * 4)[:4]
    return (int(r * 255) << 16) + (int(g * 255) << 8) + int(b * 255), float(a)


class _Visual(NamedTuple):
    shape: object  # meshcat geometry
    T: np.ndarray  # (4, 4) transform link -> visual
    color: int  # 0xRRGGBB
    half: np.ndarray  # (3,) [m] half-extents of the shape's bounding box, in the visual frame


def _visuals(robot: Robot) -> dict[str, list[_Visual]]:
    """link name -> the link's visuals (boxes, cylinders and spheres of the URDF)."""
    mc = _meshcat()
    g = mc.geometry
    doc = yourdfpy.URDF.load(str(robot.urdf_path), build_scene_graph=False, load_meshes=False).robot
    colors = {m.name: m.color.rgba for m in doc.materials if m.color is not None}
    out: dict[str, list] = {}
    for link in doc.links:
        for v in link.visuals:
            geo, T = (
                v.geometry,
                np.asarray(v.origin if v.origin is not None else np.eye(4), dtype=float),
            )
            if geo.box is not None:
                shape = g.Box(list(map(float, geo.box.size)))
                half = np.asarray(geo.box.size, dtype=float) / 2
            elif geo.cylinder is not None:
                length, radius = float(geo.cylinder.length), float(geo.cylinder.radius)
                shape, T = g.Cylinder(length, radius), T @ RX90
                half = np.array([radius, length / 2, radius])  # along y, as Meshcat draws it
            elif geo.sphere is not None:
                shape = g.Sphere(float(geo.sphere.radius))
                half = np.full(3, float(geo.sphere.radius))
            else:
                continue  # meshes are not drawn in the replay
            mat = v.material
            rgba = (
                mat.color.rgba
                if mat is not None and mat.color is not None
                else colors.get(getattr(mat, "name", ""), (0.6, 0.6, 0.6, 1))
            )
            out.setdefault(link.name, []).append(_Visual(shape, T, _rgba_hex(rgba)[0], half))
    return out


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _placements(robot: Robot, links: list[str], q: np.ndarray) -> list[np.ndarray]:
    m, d = robot.model, robot.data
    pin.framesForwardKinematics(m, d, q)
    return [d.oMf[m.getFrameId(name)].homogeneous.copy() for name in links]


@dataclass(frozen=True)
class Camera:
    """Where the replay's camera starts, in the robot's world frame (z up).

    Every point it was framed for projects inside the view of a perspective camera at
    ``position`` looking at ``target`` (up: +z) with vertical field of view ``fov``, in a
    window of ``aspect`` (width / height) or wider, within ``margin`` of the half-extents.
    """

    position: np.ndarray  # (3,) [m] the camera
    target: np.ndarray  # (3,) [m] the point it looks at and orbits about
    fov: float  # [deg] vertical field of view
    aspect: float  # width / height of the narrowest window the framing holds for
    margin: float  # fraction of the half-width and half-height the points fill at most


def frame_points(
    points: np.ndarray,
    azimuth: float,
    elevation: float = ELEVATION,
    fov: float = FOV,
    aspect: float = ASPECT,
    margin: float = MARGIN,
) -> Camera:
    """The closest camera, seen from ``azimuth`` and ``elevation`` [deg], that holds ``points``.

    ``points`` (M, 3) [m] in the world frame. The target starts at the centre of their bounding
    box and is moved (three passes) until their projection is centred in the view; the distance
    is then the smallest at which every point is inside ``margin`` of the frustum:
    ``|x_i| <= margin tan(fov_h / 2) depth_i`` and the same for ``y_i``.

    Raises:
        ScaraError: ``points`` is not a non-empty finite (M, 3) array, or ``elevation`` is
            not within +-89 deg (the view would have no up direction).
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ScaraError(f"the camera frames (M, 3) points, got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ScaraError("the camera frames finite points; some are NaN or infinite")
    if not abs(elevation) <= 89.0:
        raise ScaraError(f"the camera's elevation must be within +-89 deg, got {elevation!r}")
    a, e = np.radians(azimuth), np.radians(elevation)
    back = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])  # target -> camera
    right = np.cross(-back, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -back)
    tan_v = margin * np.tan(np.radians(fov) / 2)
    tan_h = aspect * tan_v
    target = (points.min(axis=0) + points.max(axis=0)) / 2
    for recentre in (True, True, True, False):
        v = points - target
        x, y, along = v @ right, v @ up, v @ back
        dist = max(
            float(np.max(along + np.abs(x) / tan_h)),
            float(np.max(along + np.abs(y) / tan_v)),
            float(np.max(along)) + 0.05,  # every point 5 cm or more in front of the camera
        )
        if recentre:
            depth = dist - along
            sx, sy = x / (depth * tan_h), y / (depth * tan_v)  # in [-1, 1]: inside the margin
            shift_x = (sx.max() + sx.min()) / 2 * dist * tan_h
            shift_y = (sy.max() + sy.min()) / 2 * dist * tan_v
            target = target + shift_x * right + shift_y * up
    return Camera(target + dist * back, target, float(fov), float(aspect), float(margin))


def replay_camera(
    robot: Robot, run: Mapping[str, np.ndarray] | SimResult, ghost: bool = True
) -> Camera:
    """The camera of every replay, live or standalone: the arm over the run and the paths.

    It frames the bounding boxes of the arm's visuals at :data:`CAMERA_SAMPLES`
    configurations spread over the run (and the ghost's), the desired path ``x_ref`` and the
    actual one ``x``, seen from :data:`AZIMUTH` about the direction from the base to their
    centre and from :data:`ELEVATION` above it.
    """
    arrays = as_arrays(run)
    visuals = _visuals(robot)
    links = [name for name in visuals if robot.model.existFrame(name)]
    q = np.asarray(arrays["q"])
    configurations = [q[np.unique(np.linspace(0, len(q) - 1, CAMERA_SAMPLES).astype(int))]]
    q_ghost = _ghost_configurations(robot, arrays) if ghost else None
    if q_ghost is not None:
        configurations.append(q_ghost[:: max(1, len(q_ghost) // CAMERA_SAMPLES)])
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T  # box corners
    corners = []
    for qk in np.concatenate(configurations):
        for link, oMl in zip(links, _placements(robot, links, qk)):
            for v in visuals[link]:
                T = oMl @ v.T
                corners.append(T[:3, 3] + (signs * v.half) @ T[:3, :3].T)
    points = [np.concatenate(corners)] if corners else [np.zeros((1, 3))]  # else: the base
    for key in ("x_ref", "x"):
        if key in arrays:
            p = np.asarray(arrays[key])[:, :3]
            points.append(p[np.all(np.isfinite(p), axis=1)])
    cloud = np.concatenate(points)
    centre = (cloud.min(axis=0) + cloud.max(axis=0)) / 2
    base = kin.geometry(robot).base_xy  # [m] axis of joint 1
    heading = np.degrees(np.arctan2(centre[1] - base[1], centre[0] - base[0]))
    return frame_points(cloud, azimuth=heading + AZIMUTH, elevation=ELEVATION)


def set_camera(vis, camera: Camera) -> None:
    """Start ``vis`` (a meshcat Visualizer) at ``camera``.

    Meshcat's orbit controls look at the world origin and orbit about it, whatever the
    transform of ``/Cameras/default``; so the scene, the grid and the axes are moved by
    ``-target`` and the camera put at ``position - target``: the view is the same, and a drag
    orbits about the target.
    """
    shift = _translation(-camera.target)
    for node in (vis, vis["/Grid"], vis["/Axes"]):
        node.set_transform(shift)
    vis["/Cameras/default"].set_transform(np.eye(4))
    lens = vis["/Cameras/default/rotated/<object>"]
    offset = RX90[:3, :3].T @ (camera.position - camera.target)  # in the y-up "rotated" frame
    lens.set_property("position", [float(c) for c in offset])
    lens.set_property("fov", camera.fov)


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


def _static_visualizer():
    """A Meshcat visualizer that records its scene for ``static_html()``; it starts no server."""
    from scara.views._meshcat_static import RecordingWindow

    return _meshcat().Visualizer(window=RecordingWindow())


class LiveViewer:
    """A Meshcat viewer served on loopback by a server process of its own.

    ``vis`` is a ``meshcat.Visualizer`` (hand it to Pinocchio's ``MeshcatVisualizer`` as
    ``initViewer(viewer=...)``), ``url`` where a browser opens it. The web server listens on
    ``host`` (127.0.0.1 by default), its ZeroMQ port on 127.0.0.1; :meth:`close` (or the end
    of a ``with`` block) stops the server, which also ends if this process does.
    """

    def __init__(self, host: str = "127.0.0.1") -> None:
        self.server = _meshcat_server.start_server(host)
        try:
            self.vis = _live_visualizer(self.server.zmq_url)
        except BaseException:
            self.server.stop()
            raise

    @property
    def url(self) -> str:
        return self.server.web_url

    def close(self) -> None:
        """Close the connection and stop the server (its process ends and is reaped)."""
        self.vis.window.zmq_socket.close(linger=0)
        self.server.stop()

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _live_visualizer(zmq_url: str):
    """A Meshcat visualizer connected to the server at ``zmq_url`` (its banner silenced)."""
    import zmq

    with contextlib.redirect_stdout(io.StringIO()):
        vis = _meshcat().Visualizer(zmq_url=zmq_url)
    vis.window.zmq_socket.setsockopt(zmq.LINGER, 0)  # exit without waiting on a dead server
    return vis


@contextlib.contextmanager
def _sigterm_as_exit() -> Iterator[None]:
    """Turn SIGTERM into ``SystemExit(143)`` so that ``finally`` blocks run and stop the server.

    Only where SIGTERM still has its default action: the ``scara`` command installs its own
    handler (which raises ``scara.cli.Terminated``) and that one is kept.
    """

    def handler(signum: int, frame: object) -> None:
        raise SystemExit(128 + signum)

    main_thread = threading.current_thread() is threading.main_thread()
    if not main_thread or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return
    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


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

    The live viewer's web server listens on ``host`` (127.0.0.1 unless the user widens it,
    with a warning); its ZeroMQ port is always on 127.0.0.1. The server stops when this
    function returns, on Ctrl-C and on SIGTERM, and by itself if this process is killed.
    """
    html_path = None if html is None else _html_target(html, run)
    data = load_npz(run, ("t", "q"))
    n = frame_count(data["t"], speed, source=str(run))
    loopback = _meshcat_server.is_loopback(host)
    robot = load_robot(urdf)
    nq = np.shape(data["q"])[1] if np.ndim(data["q"]) == 2 else None
    if nq != robot.nq:  # before any server or warning: an error is the only line
        arm = "the default arm" if urdf is None else str(urdf)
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
