"""Meshcat replay of a run: live in the browser, or as a standalone HTML file.

The arm is drawn from the URDF's visual geometry (boxes and cylinders, read with yourdfpy)
and moved with Pinocchio's frame placements; a scrubbable Meshcat animation carries the
motion. The desired path is a line, the actual end-effector trail a second line, and an
optional translucent ghost shows the reference configuration. A standalone HTML is built
in-process (``scara._meshcat_static``, no server); the live viewer's server listens on
127.0.0.1 and ends with this process (``scara._meshcat_server``). These three modules are the
only ones that import meshcat.
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy

from scara import _meshcat_server
from scara import kinematics as kin
from scara.errors import OutputError, RunFileError, ScaraError
from scara.io import write_text
from scara.robot import Robot, load_robot
from scara.runfile import load_npz

FPS = 25  # animation frames per second of playback
MAX_FRAMES = 30_000  # 20 min of playback; a frame (arm and ghost) is ~2 kB of HTML, ~1 ms to build
RX90 = np.array(
    [[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]]
)  # Meshcat cylinders lie along y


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


def _visuals(robot: Robot) -> dict[str, list[tuple[object, np.ndarray, int]]]:
    """link name -> [(meshcat geometry, transform link -> visual, color)]."""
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
            elif geo.cylinder is not None:
                shape, T = (
                    g.Cylinder(float(geo.cylinder.length), float(geo.cylinder.radius)),
                    T @ RX90,
                )
            elif geo.sphere is not None:
                shape = g.Sphere(float(geo.sphere.radius))
            else:
                continue  # meshes are not drawn in the replay
            mat = v.material
            rgba = (
                mat.color.rgba
                if mat is not None and mat.color is not None
                else colors.get(getattr(mat, "name", ""), (0.6, 0.6, 0.6, 1))
            )
            out.setdefault(link.name, []).append((shape, T, _rgba_hex(rgba)[0]))
    return out


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _placements(robot: Robot, links: list[str], q: np.ndarray) -> list[np.ndarray]:
    m, d = robot.model, robot.data
    pin.framesForwardKinematics(m, d, q)
    return [d.oMf[m.getFrameId(name)].homogeneous.copy() for name in links]


def build_scene(
    vis, robot: Robot, run: Mapping[str, np.ndarray], speed: float = 1.0, ghost: bool = True
) -> int:
    """Fill ``vis`` with the arm, the paths and the animation of ``run``; returns the frame count."""
    mc = _meshcat()
    g = mc.geometry
    t, q = run["t"], run["q"]
    n_frames = frame_count(t, speed)
    if q.ndim != 2 or q.shape[1] != robot.nq:
        raise ScaraError(f"the run has q of shape {q.shape}; the robot has {robot.nq} joints")
    visuals = _visuals(robot)
    links = [name for name in visuals if robot.model.existFrame(name)]
    vis.delete()
    q_ghost = _ghost_configurations(robot, run) if ghost else None
    trees = [("arm", 1.0)] + ([("ghost", 0.25)] if q_ghost is not None else [])
    for tree, opacity in trees:
        for link in links:
            for i, (shape, T, color) in enumerate(visuals[link]):
                material = g.MeshLambertMaterial(
                    color=color if tree == "arm" else 0x55AAFF,
                    opacity=opacity,
                    transparent=opacity < 1,
                )
                vis[f"{tree}/{link}/v{i}"].set_object(shape, material)
                vis[f"{tree}/{link}/v{i}"].set_transform(T)
    stride = max(1, len(t) // 4000)
    x_ref = run.get("x_ref")
    if x_ref is not None and np.all(np.isfinite(x_ref[:, :3])):
        pts = np.ascontiguousarray(x_ref[::stride, :3].T, dtype=np.float32)
        vis["path/desired"].set_object(
            g.Line(g.PointsGeometry(pts), g.LineBasicMaterial(color=0x2266FF, linewidth=2))
        )
    if "x" in run:
        pts = np.ascontiguousarray(run["x"][::stride, :3].T, dtype=np.float32)
        vis["path/actual"].set_object(
            g.Line(g.PointsGeometry(pts), g.LineBasicMaterial(color=0xFF3322, linewidth=2))
        )
    geo = kin.geometry(robot)
    reach = geo.a1 + geo.a2
    vis["/Cameras/default"].set_transform(_translation([0.3 * reach, 0.2 * reach, 0.6 * geo.d0]))
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [1.4 * reach, 1.0 * geo.d0, 1.8 * reach]
    )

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
            vis[f"ghost/{link}"].set_transform(T)
    vis.set_animation(anim, play=True, repetitions=1)
    return n_frames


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


def write_replays(
    runs: Mapping[str, Path], out_dir: Path, robot: Robot | None = None
) -> list[Path]:
    """One standalone HTML replay per run file, built in-process (no server, no socket)."""
    robot = robot or load_robot()
    paths = []
    for name, npz in runs.items():
        run = load_npz(npz, ("t", "q"))
        frame_count(run["t"], source=str(npz))  # as build_scene does, with the file's name
        vis = _static_visualizer()
        build_scene(vis, robot, run)
        paths.append(write_text(Path(out_dir) / f"{name}.html", vis.static_html()))
    return paths


def _static_visualizer():
    """A Meshcat visualizer that records its scene for ``static_html()``; it starts no server."""
    from scara._meshcat_static import RecordingWindow

    return _meshcat().Visualizer(window=RecordingWindow())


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
    from scara.io import check_path_argument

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
    if html is not None:
        vis = _static_visualizer()
        build_scene(vis, robot, data, speed=speed, ghost=ghost)
        write_text(html_path, vis.static_html())  # type: ignore[arg-type]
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
