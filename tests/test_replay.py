"""Meshcat replay: standalone HTML built in-process (no process, no socket), the frame and
host checks, and a headless-Chromium look at the page."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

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


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium not installed (apt-get install chromium)")
def test_headless_chromium_shows_the_arm(short_study, tmp_path) -> None:
    out, _, _ = short_study
    page = out / "replay" / "operational_space_integral.html"
    html = page.read_text()
    assert len(COMMAND.findall(html)) > 10  # the scene and its animation, as Meshcat commands
    empty = tmp_path / "empty.html"
    empty.write_text(COMMAND.sub("", html))  # the same viewer with nothing in the scene
    shot = _screenshot(page, tmp_path / "shot.png", tmp_path / "p1")
    blank = _screenshot(empty, tmp_path / "blank.png", tmp_path / "p2")
    differ = np.abs(shot - blank).max(axis=2) > 0.1
    rows, cols = np.nonzero(differ)
    assert differ.sum() > 5000  # the arm covers about 3 % of the 800 x 600 view
    assert rows.max() - rows.min() > 150  # column and quill: a tall object, not a stray line
    assert cols.max() - cols.min() > 50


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
