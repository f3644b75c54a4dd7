"""Meshcat replay: standalone HTML built in-process (no process, no socket), the frame and
host checks, and a headless-Chromium look at the page."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

import scara
from scara.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=800,600",
    "--virtual-time-budget=5000",
]


def test_replay_html_is_standalone(short_study) -> None:
    out, _, _ = short_study
    html = (out / "replay" / "adaptive.html").read_text()
    assert not re.search(r"<script[^>]+src=", html)  # every script inline: opens offline
    assert "embedded-json" in html and len(html) > 100_000


def test_cli_replay_writes_html(short_study, tmp_path, capsys) -> None:
    out, _, _ = short_study
    target = tmp_path / "r.html"
    assert (
        main(
            [
                "replay",
                str(out / "control" / "robust_eps_0.005.npz"),
                "--html",
                str(target),
                "--speed",
                "2",
            ]
        )
        == 0
    )
    assert target.stat().st_size > 100_000
    assert "frames" in capsys.readouterr().out


@pytest.fixture()
def no_servers(monkeypatch):
    """Fail the test if anything starts a process, or binds or listens on a socket."""
    import os
    import socket

    import zmq

    def refuse(*args, **kwargs):
        raise AssertionError("a standalone replay started a process or opened a socket")

    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)
    for name in ("fork", "forkpty", "posix_spawn", "posix_spawnp", "spawnv", "system"):
        if hasattr(os, name):
            monkeypatch.setattr(os, name, refuse)
    for name in ("bind", "listen", "connect"):
        monkeypatch.setattr(socket.socket, name, refuse)
    for name in ("bind", "connect", "bind_to_random_port"):
        monkeypatch.setattr(zmq.Socket, name, refuse)


def test_html_replay_starts_no_process_and_opens_no_socket(short_study, tmp_path, no_servers):
    out, _, _ = short_study
    target = tmp_path / "r.html"
    assert main(["replay", str(out / "control" / "adaptive.npz"), "--html", str(target)]) == 0
    assert target.stat().st_size > 100_000


def test_study_replays_start_no_process_and_open_no_socket(short_study, tmp_path, no_servers):
    from scara.replay import write_replays

    out, _, _ = short_study
    runs = {n: out / "control" / f"{n}.npz" for n in ("adaptive", "robust_eps_0.005")}
    paths = write_replays(runs, tmp_path)
    assert [p.name for p in paths] == ["adaptive.html", "robust_eps_0.005.html"]
    assert all(len(COMMAND.findall(p.read_text())) > 10 for p in paths)


def test_frame_count_is_the_span_at_playback_speed() -> None:
    from scara.replay import FPS, MAX_FRAMES, frame_count

    assert frame_count(np.linspace(0.0, 3.0, 7)) == 3 * FPS + 1
    assert frame_count(np.linspace(0.0, 3.0, 7), speed=2.0) == int(1.5 * FPS) + 1
    assert frame_count(np.array([5.0])) == 2  # one sample: still a start and an end frame
    at_limit = np.array([0.0, (MAX_FRAMES - 1) / FPS])
    assert frame_count(at_limit) == MAX_FRAMES


@pytest.mark.parametrize(
    ("t", "words"),
    [
        ([0.0, 1e9], "replaying 1e+09 s at speed 1 needs 25,000,000,001 animation frames"),
        (
            [0.0, 30_000 / 25],
            "replaying 1200 s at speed 1 needs 30,001 animation frames (25 per second of playback)",
        ),
        ([0.0, np.inf], "t runs from 0 to inf s, not a finite span"),
        ([np.nan, 1.0], "t runs from nan to 1 s, not a finite span"),
        ([1.0, 0.0], "t runs from 1 to 0 s, not a finite span"),
        ([], "t must be a non-empty 1-D array, got shape (0,)"),
    ],
)
def test_frame_count_refuses_what_it_cannot_animate(t, words) -> None:
    from scara.errors import RunFileError
    from scara.replay import frame_count

    with pytest.raises(RunFileError, match=re.escape(f"the run: {words}")):
        frame_count(np.array(t, dtype=float))


@pytest.mark.parametrize(
    ("t", "speed", "words"),
    [
        ([0.0, 1e9], 1.0, ["1e+09 s", "2.5e+10"]),  # refused when the run file is read
        ([0.0, 1201.0], 1.0, ["1201 s", "30,026 animation frames", "limit of 30,000"]),
        ([0.0, 601.0], 0.5, ["601 s at speed 0.5", "30,051", "1199.96 s of playback"]),
        ([0.0, 1.0], 0.0, ["speed must be a finite number > 0, got 0.0"]),
        ([0.0, 1.0], float("nan"), ["speed must be a finite number > 0"]),
    ],
)
def test_replay_refuses_a_span_it_cannot_animate_before_building(
    tmp_path, capsys, monkeypatch, t, speed, words
) -> None:
    import scara.replay

    def no_work(*args, **kwargs):
        raise AssertionError("frames were built, or the robot loaded, before the check")

    monkeypatch.setattr(scara.replay, "build_scene", no_work)
    monkeypatch.setattr(scara.replay, "load_robot", no_work)
    run = tmp_path / "long.npz"
    np.savez(run, t=np.array(t), q=np.zeros((len(t), 4)))
    for html in (["--html", str(tmp_path / "x.html")], []):
        capsys.readouterr()
        assert main(["replay", str(run), "--speed", str(speed), *html]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("scara: error: "), err
        assert all(w in err for w in words), err
        assert not (tmp_path / "x.html").exists()


def test_replay_warns_once_when_host_is_beyond_loopback(short_study, capsys, monkeypatch):
    import scara.replay

    class Stop(Exception):
        pass

    class FakeServer:  # where a server on ``host`` would say it listens
        def __init__(self, host):
            self.web_url = f"http://{host}:7000/static/"
            self.zmq_url = "tcp://127.0.0.1:6000"
            self.stopped = False

        def stop(self):
            self.stopped = True

    servers: list[FakeServer] = []
    monkeypatch.setattr(
        scara.replay._meshcat_server,
        "start_server",
        lambda host: servers.append(FakeServer(host)) or servers[-1],
    )

    def no_viewer(zmq_url):
        raise Stop  # the warning, if any, is printed by now

    monkeypatch.setattr(scara.replay, "_live_visualizer", no_viewer)
    out, _, _ = short_study
    run = out / "control" / "adaptive.npz"
    for host, warned in [("0.0.0.0", 1), ("192.0.2.7", 1), ("127.0.0.2", 0), ("localhost", 0)]:
        with pytest.raises(Stop):
            scara.replay.replay_file(run, host=host)
        assert servers[-1].stopped
        expected = f"scara: warning: the Meshcat viewer at http://{host}:7000/static/ is open"
        assert capsys.readouterr().err == warned * f"{expected} beyond loopback\n"


@pytest.mark.parametrize("host", ["example.org", "", "127.0.0.1:80", "0.0.0.0/0"])
def test_replay_refuses_a_host_that_is_not_an_address(short_study, capsys, host) -> None:
    out, _, _ = short_study
    assert main(["replay", str(out / "control" / "adaptive.npz"), "--host", host]) == 2
    err = capsys.readouterr().err
    assert err == f"scara: error: --host must be an IP address or localhost, got {host!r}\n"


COMMAND = re.compile(
    r'fetch\("data:[^"]*"\)\s*\.then\(res => res\.arrayBuffer\(\)\)\s*'
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)


def _screenshot(page: Path, shot: Path, profile: Path) -> np.ndarray:
    cmd = [
        CHROMIUM,
        *FLAGS,
        f"--user-data-dir={profile}",
        f"--screenshot={shot}",
        page.resolve().as_uri(),
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    return imread(shot)[..., :3]


def _without_the_arm(html: str) -> str:
    """The page with the arm's and the ghost's shapes left out (camera, grid, paths kept)."""
    import base64

    import umsgpack

    def keep(match: re.Match) -> str:
        data = re.search(r"base64,([^\"]*)", match.group(0)).group(1)
        command = umsgpack.unpackb(base64.b64decode(data))
        drawn = command["type"] == "set_object"
        arm = command["path"].startswith(("/meshcat/arm/", "/meshcat/ghost/"))
        return "" if drawn and arm else match.group(0)

    return COMMAND.sub(keep, html)


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium not installed (apt-get install chromium)")
def test_headless_chromium_shows_the_arm_filling_the_view(short_study, tmp_path) -> None:
    """The pixels that change when the arm is drawn (same camera, grid, paths and overlay)
    span most of the 800 x 600 view's height and cover 8 % of it or more."""
    out, _, _ = short_study
    page = out / "replay" / "operational_space_integral.html"
    html = page.read_text()
    assert len(COMMAND.findall(html)) > 10  # the scene and its animation, as Meshcat commands
    empty = tmp_path / "empty.html"
    empty.write_text(_admitting_its_scripts(_without_the_arm(html)))
    assert len(COMMAND.findall(empty.read_text())) < len(COMMAND.findall(html))
    shot = _screenshot(page, tmp_path / "shot.png", tmp_path / "p1")
    blank = _screenshot(empty, tmp_path / "blank.png", tmp_path / "p2")
    differ = np.abs(shot - blank).max(axis=2) > 0.1
    rows, cols = np.nonzero(differ)
    assert differ.mean() > 0.08, differ.mean()  # 2 % before the camera was framed (12 % now)
    assert rows.max() - rows.min() > 0.7 * shot.shape[0]  # column and quill: most of the height
    assert cols.max() - cols.min() > 0.25 * shot.shape[1]  # column to quill across


def test_ghost_is_the_runs_joint_reference_and_absent_without_one() -> None:
    """The replay takes q_ref from the run file (no inverse kinematics of its own)."""
    from scara.replay import _ghost_configurations
    from scara.robot import load_robot

    robot = load_robot()
    q = np.zeros((3, 4))
    q_ref = np.arange(12.0).reshape(3, 4)
    run = {"t": np.arange(3.0), "q": q, "x_ref": np.ones((3, 4))}
    assert _ghost_configurations(robot, {**run, "q_ref": q_ref}) is q_ref
    assert _ghost_configurations(robot, {**run, "q_ref": np.full((3, 4), np.nan)}) is None
    assert _ghost_configurations(robot, run) is None


# --- the camera: the arm and the path in view, the same live and standalone ------------------

RX = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # the viewer's /Cameras/default/rotated


class CommandLog:
    """A meshcat window that keeps every command it is sent (and the standalone page)."""

    def __init__(self) -> None:
        from scara._meshcat_static import RecordingWindow

        self.recorder = RecordingWindow()
        self.commands: list[dict] = []
        self.zmq_socket = self  # replay_file closes the live window's socket

    def send(self, command) -> None:
        self.commands.append(command.lower())
        self.recorder.send(command)

    def get_scene(self) -> str:
        return self.recorder.get_scene()

    def close(self, linger: int = 0) -> None:
        pass


def _logged_visualizer() -> tuple:
    import meshcat

    log = CommandLog()
    return meshcat.Visualizer(window=log), log


CAMERA_NODES = ("/cameras/default", "/meshcat", "/grid", "/axes")


def _camera_commands(commands: list[dict]) -> dict:
    """The last value of every command that sets the view: the camera object's properties,
    the transforms of the camera node, of the scene (``/meshcat``), the grid and the axes."""
    out = {}
    for c in commands:
        path = c.get("path", "").lower()
        if c["type"] == "set_property" and path.startswith("/cameras/default/rotated"):
            out[(path, c["property"])] = c["value"]
        elif c["type"] == "set_transform" and path in CAMERA_NODES:
            out[(path, "matrix")] = np.array(c["matrix"], dtype=float).reshape(4, 4).T
    return out


def _viewer_view(commands: list[dict]) -> tuple[np.ndarray, float, np.ndarray]:
    """(eye [m], vertical fov [deg], scene transform) as Meshcat's viewer takes them.

    The viewer's camera sits at ``position`` in ``/Cameras/default/rotated`` (+90 deg about
    x from ``/Cameras/default``) and its orbit controls aim it at the world origin, z up.
    """
    v = _camera_commands(commands)
    lens = "/cameras/default/rotated/<object>"
    T_node = v.get(("/cameras/default", "matrix"), np.eye(4))
    eye = T_node[:3, :3] @ RX @ np.asarray(v[(lens, "position")], dtype=float) + T_node[:3, 3]
    fov = float(v.get((lens, "fov"), 75.0))  # 75 deg: the viewer's default
    return eye, fov, v.get(("/meshcat", "matrix"), np.eye(4))


def _ndc(points: np.ndarray, eye: np.ndarray, fov: float, aspect: float, scene: np.ndarray):
    """Normalised device coordinates (x, y in [-1, 1] inside the view) and depths [m] of
    ``points`` (robot frame) seen from ``eye`` looking at the origin, up +z."""
    world = points @ scene[:3, :3].T + scene[:3, 3]
    forward = -eye / np.linalg.norm(eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = world - eye
    depth = rel @ forward
    tan = np.tan(np.radians(fov) / 2)
    return np.column_stack([rel @ right / (depth * tan * aspect), rel @ up / (depth * tan)]), depth


def _arm_corners(robot, Q: np.ndarray) -> np.ndarray:
    """Corners of the bounding boxes of the arm's visuals at each configuration of ``Q``,
    from Pinocchio's own visual model of the URDF (not the replay's reading of it)."""
    import coal
    import pinocchio as pin

    gm = pin.buildGeomFromUrdf(robot.model, str(robot.urdf_path), pin.GeometryType.VISUAL)
    gd = gm.createData()
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    out = []
    for q in Q:
        pin.updateGeometryPlacements(robot.model, robot.data, gm, gd, q)
        for go, oMg in zip(gm.geometryObjects, gd.oMg):
            shape = go.geometry
            if isinstance(shape, coal.Box):
                half = np.asarray(shape.halfSide)
            elif isinstance(shape, coal.Cylinder):
                half = np.array([shape.radius, shape.radius, shape.halfLength])
            else:
                half = np.full(3, shape.radius)
            out.append(oMg.translation + (signs * half) @ oMg.rotation.T)
    return np.concatenate(out)


def _sweep_run(robot) -> dict:
    """A 4 s run that sweeps every joint over most of its range (the arm all around)."""
    t = np.linspace(0.0, 4.0, 401)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    q = lo + (hi - lo) * (0.5 + 0.45 * np.sin(np.outer(t, [1.6, 2.0, 3.0, 4.0])))
    x = np.column_stack([0.3 + 0.1 * np.cos(t), 0.2 + 0.1 * np.sin(t), 0.1 * t / 4, t])
    return {"t": t, "q": q, "x": x, "x_ref": x}


def _framed_points(robot, run: dict, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """(arm corners at every animation frame, path points) of ``run``."""
    t = run["t"]
    idx = np.clip(np.searchsorted(t, np.linspace(t[0], t[-1], frames)), 0, len(t) - 1)
    path = np.concatenate([run[k][:, :3] for k in ("x", "x_ref") if k in run])
    return _arm_corners(robot, run["q"][idx]), path


@pytest.mark.parametrize("which", ["study run", "sweep"])
def test_camera_holds_the_arm_at_every_frame_and_the_path_in_view(
    robot, short_study, which
) -> None:
    """Projected as the viewer does from the commands it receives: every corner of the arm's
    visuals at every animation frame and every path point lies inside the view (4:3, the
    narrowest framed for), and the arm fills at least half of the view's height."""
    from scara.replay import ASPECT, MARGIN, build_scene
    from scara.runfile import load_npz

    out, _, _ = short_study
    run = load_npz(out / "control" / "adaptive.npz", ("t", "q"))
    run = (
        {k: run[k] for k in ("t", "q", "x", "x_ref")} if which == "study run" else _sweep_run(robot)
    )
    vis, log = _logged_visualizer()
    scene = build_scene(vis, robot, run, ghost=False)
    eye, fov, shift = _viewer_view(log.commands)
    arm, path = _framed_points(robot, run, scene.frames)
    for what, pts in (("arm", arm), ("path", path)):
        ndc, depth = _ndc(pts, eye, fov, ASPECT, shift)
        assert depth.min() > 0.05, f"{what}: a point {depth.min():.3f} m from the camera"
        assert np.abs(ndc).max() <= 1.0, (
            f"{what}: a point outside the view, |ndc| {np.abs(ndc).max():.3f}"
        )
    ndc_arm, _ = _ndc(arm, eye, fov, ASPECT, shift)
    assert np.ptp(ndc_arm[:, 1]) >= 1.0  # half the height of the view, or more
    assert np.abs(ndc_arm).max() >= MARGIN - 0.05  # framed tightly: it touches the margin


def test_frame_points_keeps_random_clouds_within_the_margin(rng) -> None:
    """Seeded random clouds from any side: each point inside ``margin`` of the frustum, one
    on its edge (the closest such camera), and the camera looking at ``target``."""
    from scara.replay import frame_points

    for _ in range(20):
        points = rng.normal(size=(200, 3)) * rng.uniform(0.05, 2.0, size=3) + rng.normal(size=3)
        azimuth, elevation = rng.uniform(-180, 180), rng.uniform(-60, 80)
        cam = frame_points(points, azimuth, elevation, fov=50.0, aspect=1.5, margin=0.8)
        ndc, depth = _ndc(points - cam.target, cam.position - cam.target, 50.0, 1.5, np.eye(4))
        assert depth.min() >= 0.05 - 1e-9
        assert np.abs(ndc).max() <= 0.8 + 1e-9
        assert np.abs(ndc).max() >= 0.8 - 1e-6
        back = cam.position - cam.target
        e = np.degrees(np.arcsin(back[2] / np.linalg.norm(back)))
        assert abs(e - elevation) < 1e-9


@pytest.mark.parametrize(
    ("points", "elevation", "words"),
    [
        (np.zeros((0, 3)), 30.0, "frames (M, 3) points, got shape (0, 3)"),
        (np.zeros((4, 2)), 30.0, "frames (M, 3) points, got shape (4, 2)"),
        (np.array([[0.0, 0.0, np.nan]]), 30.0, "finite points"),
        (np.zeros((4, 3)), 90.0, "elevation must be within +-89 deg, got 90.0"),
        (np.zeros((4, 3)), float("nan"), "elevation must be within +-89 deg, got nan"),
    ],
)
def test_frame_points_refuses_what_it_cannot_frame(points, elevation, words) -> None:
    from scara.errors import ScaraError
    from scara.replay import frame_points

    with pytest.raises(ScaraError, match=re.escape(words)):
        frame_points(points, azimuth=0.0, elevation=elevation)


def _replay_file_commands(monkeypatch, run: Path, tmp_path: Path, live: bool) -> list[dict]:
    """Every command ``replay_file`` sends to its viewer, live (a fake server that exits at
    once) or standalone (``--html``)."""
    import scara.replay
    from scara.errors import ScaraError

    vis, log = _logged_visualizer()
    if not live:
        monkeypatch.setattr(scara.replay, "_static_visualizer", lambda: vis)
        scara.replay.replay_file(run, html=tmp_path / "r.html")
        return log.commands

    class Exited:
        returncode = 0

        def poll(self):
            return 0

    class FakeServer:
        web_url, zmq_url, proc = "http://127.0.0.1:7000/static/", "tcp://127.0.0.1:6000", Exited()

        def stop(self):
            pass

    monkeypatch.setattr(scara.replay._meshcat_server, "start_server", lambda host: FakeServer())
    monkeypatch.setattr(scara.replay, "_live_visualizer", lambda url: vis)
    with pytest.raises(ScaraError, match="exited with status 0"):
        scara.replay.replay_file(run)
    return log.commands


def test_live_and_standalone_replays_start_from_the_same_camera(
    short_study, tmp_path, monkeypatch, capsys
) -> None:
    out, _, _ = short_study
    run = out / "control" / "robust_eps_0.005.npz"
    live = _camera_commands(_replay_file_commands(monkeypatch, run, tmp_path, live=True))
    static = _camera_commands(_replay_file_commands(monkeypatch, run, tmp_path, live=False))
    lens = "/cameras/default/rotated/<object>"
    assert {(lens, "position"), (lens, "fov"), ("/meshcat", "matrix"), ("/grid", "matrix")} <= set(
        live
    )
    assert live.keys() == static.keys()
    for key in live:
        np.testing.assert_array_equal(live[key], static[key], err_msg=str(key))
    # and the camera is the one replay_camera computes from the arm and the run's paths
    from scara.replay import replay_camera
    from scara.robot import load_robot
    from scara.runfile import load_npz

    cam = replay_camera(load_robot(), load_npz(run, ("t", "q")))
    eye, fov, shift = _viewer_view(_replay_file_commands(monkeypatch, run, tmp_path, live=False))
    np.testing.assert_allclose(eye - shift[:3, 3], cam.position, atol=1e-6)  # robot frame
    np.testing.assert_allclose(-shift[:3, 3], cam.target, atol=1e-12)
    assert fov == cam.fov


# --- the standalone page: the run's name and its clock ----------------------------------------


def test_standalone_html_names_the_run_and_shows_its_clock(short_study) -> None:
    out, _, _ = short_study
    html = (out / "replay" / "robust_eps_0.005.html").read_text()
    assert "<title>robust_eps_0.005</title>" in html
    assert re.search(r'id="scara-title"[^>]*>Robust control</div>', html)
    assert re.search(r'id="scara-run-name"[^>]*>run robust_eps_0\.005</div>', html)
    assert re.search(r'id="scara-time"[^>]*>t = 0\.00 s of 3\.00 s</div>', html)
    assert "viewer.animator.time" in html  # updated from the animation player's clock


def test_standalone_html_escapes_the_name_and_states_the_speed(robot) -> None:
    from scara.replay import standalone_html

    run = _sweep_run(robot)
    html = standalone_html(robot, run, "<b>a&b</b>", speed=2.0)
    assert "<title>&lt;b&gt;a&amp;b&lt;/b&gt;</title>" in html and "<b>a&b</b>" not in html
    assert re.search(r'id="scara-time"[^>]*>t = 0\.00 s of 4\.00 s \(×2\)</div>', html)


def _admitting_its_scripts(html: str) -> str:
    """``html``, changed by a test (a probe added, commands taken out), with its
    Content-Security-Policy recomputed over the scripts it now holds: the page's policy admits
    only the scripts it was built with (tests/test_faults_pages.py)."""
    from scara._meshcat_static import SCRIPT, content_security_policy

    policy = content_security_policy(SCRIPT.findall(html))
    meta = re.compile(r'(<meta http-equiv="Content-Security-Policy" content=")[^"]*')
    assert meta.search(html), "the replay page has no Content-Security-Policy"
    return meta.sub(lambda m: m.group(1) + policy, html, count=1)


def _probe_page(page: Path, points: np.ndarray, probe: Path, at_ms: int) -> Path:
    """``page`` with a script that, ``at_ms`` after loading and once the animation plays (the
    page's commands, the camera's among them, all applied: checked every 50 ms for up to 3 s
    more, as a loaded machine may take longer), projects ``points`` (robot frame) with the
    viewer's own three.js camera and reads the clock shown."""
    script = f"""<pre id="probe"></pre><script>
var probeTries = 0;
setTimeout(function probe() {{
  if (!(viewer.animator.time > 0.1) && probeTries++ < 60) {{ setTimeout(probe, 50); return; }}
  var T = MeshCat.THREE, points = {json.dumps(points.tolist())};
  viewer.controls.update();
  viewer.camera.updateMatrixWorld(true);
  var root = viewer.scene_tree.find(["meshcat"]).object;
  root.updateMatrixWorld(true);
  var ndc = points.map(function (p) {{
    return new T.Vector3(p[0], p[1], p[2]).applyMatrix4(root.matrixWorld)
      .project(viewer.camera).toArray();
  }});
  document.getElementById("probe").textContent = JSON.stringify({{ndc: ndc,
    aspect: viewer.camera.aspect, time: viewer.animator.time,
    clock: document.getElementById("scara-time").textContent}});
}}, {at_ms});
</script>"""
    html = page.read_text()
    at = html.rindex("</body>")
    probe.write_text(_admitting_its_scripts(html[:at] + script + html[at:]))
    return probe


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium not installed (apt-get install chromium)")
def test_headless_chromium_projects_the_arm_and_path_inside_the_view_and_runs_the_clock(
    robot, short_study, tmp_path
) -> None:
    """The viewer's own camera (three.js, after its orbit controls' update) puts every arm
    corner (at the first frame) and path point inside the view; the clock shows the run's
    time of the animation's current frame."""
    import scara.replay
    from scara.runfile import load_npz

    out, _, _ = short_study
    run = load_npz(out / "control" / "adaptive.npz", ("t", "q"))
    arm = _arm_corners(robot, run["q"][:1])
    path = np.concatenate([run[k][::20, :3] for k in ("x", "x_ref")])
    page = _probe_page(out / "replay" / "adaptive.html", np.concatenate([arm, path]),
                       tmp_path / "probe.html", at_ms=1500)  # fmt: skip
    cmd = [CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'p'}", "--dump-dom", page.as_uri()]
    dom = subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=120).stdout
    found = re.search(r'<pre id="probe">([^<]+)</pre>', dom)
    assert found, dom[-2000:]
    probe = json.loads(found.group(1))
    assert probe["time"] > 0.1  # the animation plays (so the camera is the page's)
    ndc = np.array(probe["ndc"])
    assert probe["aspect"] >= scara.replay.ASPECT - 1e-9  # the window is as wide as framed for
    assert np.abs(ndc[:, :2]).max() <= 1.0 and np.all(ndc[:, 2] < 1.0)  # inside, before far
    assert np.ptp(ndc[: len(arm), 1]) >= 1.0  # the arm: half the view's height or more
    frames = scara.replay.frame_count(run["t"])
    shown = float(re.fullmatch(r"t = ([0-9.]+) s of 3\.00 s", probe["clock"]).group(1))
    expected = min(1.0, probe["time"] * scara.replay.FPS / (frames - 1)) * 3.0
    assert abs(shown - expected) <= 0.05  # one animation frame of lag at most


# --- scara replay on a file that is not a run file --------------------------------------------


@pytest.mark.parametrize(
    ("name", "content", "what"),
    [
        ("summary.json", b'{"control": {}}\n', "JSON text"),
        ("report.html", b"<!DOCTYPE html><html></html>", "HTML or XML text"),
        ("run.npy", None, "a single .npy array, not a .npz archive of arrays"),
        ("empty.npz", b"", "an empty file"),
        ("notes.txt", "θ = 1\n".encode(), "text, not a zip archive"),
        ("noise.npz", bytes(range(256)), "not a zip archive: corrupt or of another format"),
        ("high.npz", bytes(range(129, 256)), "not a zip archive: corrupt or of another format"),
    ],
    ids=lambda v: v if isinstance(v, str) and "." in v else "",
)
def test_replay_of_a_file_that_is_not_a_run_file_says_what_it_expected(
    tmp_path, capsys, name, content, what
) -> None:
    path = tmp_path / name
    if content is None:
        np.save(path, np.zeros(3))
    else:
        path.write_bytes(content)
    assert main(["replay", str(path)]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"scara: error: {path}: not a .npz run file ({what}); expected a run file (.npz)"
        " written by the study, e.g. results/seed-study/control/adaptive.npz\n"
    )


# --- the recorded arm: a run replays on the URDF its plant had ------------------------------


@pytest.fixture(scope="module")
def long_arm_run(tmp_path_factory):
    """A study on the reference arm with link 1 lengthened to 0.6 m (one computed-torque run
    on the 3 s path): (its run file, the edited URDF)."""
    from scara.study import run_study

    from tests.conftest import SHORT_PATH

    root = tmp_path_factory.mktemp("long_arm")
    text = scara.data_path("robots/scara/scara.urdf").read_text()
    old = '<origin xyz="0.5 0 0" rpy="0 0 0"/>'
    assert text.count(old) >= 2
    urdf = root / "long_arm.urdf"  # motor2_mount and joint2: link 1 is 0.6 m long
    urdf.write_text(text.replace(old, '<origin xyz="0.6 0 0" rpy="0 0 0"/>', 2))
    (root / "short_path.toml").write_text(SHORT_PATH)
    (root / "study.toml").write_text(
        'urdf = "long_arm.urdf"\n[study]\npath = "short_path.toml"\npayload = 0.0\n'
        '[[runs]]\nname = "ct"\ncontroller = "computed_torque"\ngains = { kp = 50.0, kd = 150.0 }\n'
    )
    run_study(scenario=root / "study.toml", out=root / "out", figures=False, progress=False)
    return root / "out" / "control" / "ct.npz", urdf


def _drawn_arm(monkeypatch, run, tmp_path, **kwargs):
    """The robot ``scara replay RUN --html`` draws (the one it hands to the page builder)."""
    from scara.views import replay

    drawn = {}
    real = replay.standalone_html

    def spy(robot, *args, **kw):
        drawn["robot"] = robot
        return real(robot, *args, **kw)

    monkeypatch.setattr(replay, "standalone_html", spy)
    replay.replay_file(run, html=tmp_path / "r.html", **kwargs)
    return drawn["robot"]


def test_replay_draws_the_arm_the_run_recorded_with_the_flange_on_its_path(
    long_arm_run, tmp_path, monkeypatch, capsys
) -> None:
    """Forward kinematics of the drawn arm at the run's q gives the run's logged x to 1e-9 m;
    the reference arm (what the replay drew before) is 0.1 m off, and --urdf still wins."""
    from scara.kinematics import pose

    from scara.motion.runfile import load_npz

    npz, urdf = long_arm_run
    data = load_npz(npz, ("t", "q", "x"))
    meta = json.loads(str(data["meta"]))
    assert meta["plant"]["urdf"] == str(urdf) and len(meta["plant"]["sha256"]) == 64
    robot = _drawn_arm(monkeypatch, npz, tmp_path)
    assert robot.urdf_path == urdf
    idx = np.linspace(0, len(data["t"]) - 1, 50).astype(int)
    flange = np.array([pose(robot, data["q"][k])[:3] for k in idx])
    assert np.abs(flange - data["x"][idx, :3]).max() < 1e-9
    reference = scara.load_robot()
    off = np.array([pose(reference, data["q"][k])[:3] for k in idx]) - data["x"][idx, :3]
    assert np.linalg.norm(off, axis=1).max() > 0.05  # the wrong arm would be seen
    assert "warning" not in capsys.readouterr().err
    other = _drawn_arm(monkeypatch, npz, tmp_path, urdf=scara.data_path("robots/scara/scara.urdf"))
    assert other.urdf_path.name == "scara.urdf"


def test_replay_warns_when_the_recorded_urdf_changed_and_refuses_a_missing_one(
    long_arm_run, tmp_path, monkeypatch
) -> None:
    from scara.errors import RunFileError

    npz, urdf = long_arm_run
    copy = tmp_path / "ct.npz"
    copy.write_bytes(npz.read_bytes())
    original = urdf.read_text()
    try:
        urdf.write_text(original.replace("<!--", "<!-- edited -->\n<!--", 1))
        with pytest.warns(UserWarning, match=r"long_arm\.urdf changed since .*ct\.npz"):
            _drawn_arm(monkeypatch, copy, tmp_path)
        urdf.rename(urdf.with_suffix(".moved"))
        with pytest.raises(RunFileError, match=r"long_arm\.urdf cannot be read .*--urdf"):
            _drawn_arm(monkeypatch, copy, tmp_path)
    finally:
        if urdf.with_suffix(".moved").exists():
            urdf.with_suffix(".moved").rename(urdf)
        urdf.write_text(original)


def _lab(rgb) -> np.ndarray:
    """CIE L*a*b* (D65) of an sRGB colour in [0, 1]."""
    rgb = np.asarray(rgb, dtype=float)
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = m @ lin / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def test_desired_path_ghost_and_actual_path_have_distinct_colours_apart_from_the_arm() -> None:
    """CIE76 colour difference: 40 or more between desired path, actual path and ghost (the
    ghost also as it is seen, at its opacity over the white page), 25 or more from every
    material of the reference arm's URDF."""
    import yourdfpy

    from scara.views.replay_scene import COLORS

    rgb = {k: np.array([(v >> 16) & 255, (v >> 8) & 255, v & 255]) / 255 for k, v in COLORS.items()}
    rgb["ghost seen"] = 0.25 * rgb["ghost"] + 0.75
    doc = yourdfpy.URDF.load(str(scara.data_path("robots/scara/scara.urdf")),
                             build_scene_graph=False, load_meshes=False).robot  # fmt: skip
    arm = {m.name: np.array(m.color.rgba[:3]) for m in doc.materials if m.color is not None}
    assert len(arm) >= 3
    names = ["desired", "actual", "ghost", "ghost seen"]
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            if {a, b} != {"ghost", "ghost seen"}:
                assert np.linalg.norm(_lab(rgb[a]) - _lab(rgb[b])) >= 40, (a, b)
        for m, c in arm.items():
            assert np.linalg.norm(_lab(rgb[a]) - _lab(c)) >= 25, (a, m)
