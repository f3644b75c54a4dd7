"""The live replay's Meshcat server: on loopback only, and it ends with ``scara replay``.

Every test here starts real processes (``scara replay`` and its server); each is stopped by
its pid in ``finally``. The servers listen on 127.0.0.1 or ::1 only.
"""

from __future__ import annotations

import itertools
import selectors
import signal
import subprocess
import sys
import time
import urllib.request
import uuid
from pathlib import Path

import numpy as np
import psutil
import pytest

LOOPBACK = {"127.0.0.1", "::1"}
GONE_WITHIN = 5.0  # [s] for every process of the tree to end after its parent is stopped


@pytest.fixture(scope="module")
def run_file(tmp_path_factory, robot) -> Path:
    """A 2 s run (51 animation frames) that sweeps every joint inside its limits."""
    t = np.linspace(0.0, 2.0, 201)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    q = lo + (hi - lo) * (0.5 + 0.3 * np.sin(np.outer(t, [1.0, 2.0, 3.0, 4.0])))
    path = tmp_path_factory.mktemp("run") / "sweep.npz"
    np.savez(path, t=t, q=q)
    return path


def _start_replay(run: Path, *options: str) -> tuple[subprocess.Popen, str]:
    """``scara replay RUN`` in a subprocess; returns it and the line it prints once serving."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "scara.cli", "replay", str(run), *options],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        bufsize=0,
    )
    assert proc.stdout is not None
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout=60):
            _kill([psutil.Process(proc.pid), *psutil.Process(proc.pid).children(recursive=True)])
            pytest.fail("scara replay printed nothing within 60 s")
    line = proc.stdout.readline().decode()
    assert "Meshcat replay of" in line, (
        line,
        proc.stderr.read() if proc.poll() is not None else "",
    )
    return proc, line


def _tree(proc: subprocess.Popen) -> list[psutil.Process]:
    parent = psutil.Process(proc.pid)
    return [parent, *parent.children(recursive=True)]


def _alive(p: psutil.Process) -> bool:
    """Running (a zombie runs no code and holds no socket: it only waits to be reaped)."""
    try:
        return p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _survivors(procs: list[psutil.Process], within: float) -> list[psutil.Process]:
    deadline = time.monotonic() + within
    while any(_alive(p) for p in procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    return [p for p in procs if _alive(p)]


def _kill(procs: list[psutil.Process]) -> None:
    for p in procs:
        if _alive(p):
            p.kill()


def _listening(procs: list[psutil.Process]) -> list[tuple[str, int]]:
    return [
        (c.laddr.ip, c.laddr.port)
        for p in procs
        for c in p.net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN
    ]


@pytest.mark.slow
def test_live_replay_listens_on_loopback_only_where_it_says(run_file) -> None:
    proc, line = _start_replay(run_file)
    tree = _tree(proc)
    try:
        assert len(tree) == 2  # scara replay and its server, nothing else
        sockets = _listening(tree)
        assert len(sockets) == 2, sockets  # the web viewer and the ZeroMQ port
        assert {ip for ip, _ in sockets} <= LOOPBACK, sockets
        url = line.split(" at ")[1].split()[0]
        assert url.startswith("http://127.0.0.1:")
        port = int(url.split(":")[2].split("/")[0])
        assert ("127.0.0.1", port) in sockets  # the printed URL is where it listens
        with urllib.request.urlopen(url, timeout=10) as page:
            assert b"meshcat" in page.read().lower()  # and the viewer answers there
    finally:
        _kill(tree)


@pytest.mark.slow
def test_live_replay_on_ipv6_loopback_listens_there_without_warning(run_file) -> None:
    proc, line = _start_replay(run_file, "--host", "::1")
    tree = _tree(proc)
    try:
        sockets = _listening(tree)
        web = [port for ip, port in sockets if ip == "::1"]
        assert len(web) == 1 and {ip for ip, _ in sockets} == LOOPBACK, sockets  # ZeroMQ on v4
        assert f"http://[::1]:{web[0]}/static/" in line
    finally:
        _kill(tree)
    proc.wait(timeout=10)
    assert proc.stderr is not None and b"warning" not in proc.stderr.read()


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 0)])
def test_sigterm_or_sigint_of_replay_ends_the_whole_tree(run_file, sig, status) -> None:
    proc, _ = _start_replay(run_file)
    tree = _tree(proc)
    try:
        assert len(tree) == 2
        proc.send_signal(sig)
        assert _survivors(tree, GONE_WITHIN) == []
        assert proc.wait(timeout=1) == status
        assert proc.stderr is not None and b"Traceback" not in proc.stderr.read()
    finally:
        _kill(tree)


@pytest.mark.slow
def test_server_exits_by_itself_when_replay_is_killed(run_file) -> None:
    proc, _ = _start_replay(run_file)
    tree = _tree(proc)
    try:
        server = tree[1:]
        assert len(server) == 1 and all(_alive(p) for p in server)
        proc.kill()  # SIGKILL: no handler, no finally runs in the parent
        proc.wait(timeout=5)
        assert _survivors(server, GONE_WITHIN) == []
    finally:
        _kill(tree)


@pytest.mark.slow
def test_static_html_is_the_page_the_meshcat_server_writes(robot, run_file, monkeypatch) -> None:
    """Same scene into the in-process recorder and into a real server: byte-identical pages.

    Meshcat names every geometry and material with a fresh ``uuid1``; both builds draw the
    names from the same counter, so that any other difference would show.
    """
    import meshcat.geometry
    from scara._meshcat_server import start_server
    from scara.runfile import load_npz

    from scara import replay

    run = load_npz(run_file, ("t", "q"))

    def page(vis) -> str:
        names = itertools.count()
        monkeypatch.setattr(meshcat.geometry.uuid, "uuid1", lambda: uuid.UUID(int=next(names)))
        replay.build_scene(vis, robot, run)
        return vis.static_html()

    in_process = page(replay._static_visualizer())
    server = start_server()
    try:
        served = page(replay._live_visualizer(server.zmq_url))
    finally:
        server.stop()
    assert server.proc.poll() is not None
    assert in_process.count("handle_command_bytearray") > 20  # the arm, paths, animation
    assert in_process == served


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_replay_file_stops_its_server_on_sigint_and_sigterm(run_file, monkeypatch, capsys, sig):
    """In-process: replay_file stops its server itself (its parent, the test, lives on).

    The signal is delivered by calling the handler that is installed while the replay is
    live, from the replay's own wait loop, as Python would on a real signal.
    """
    import scara._meshcat_server
    import scara.replay

    started: list = []
    real_sleep, real_start = time.sleep, scara._meshcat_server.start_server

    def start(host):
        started.append(real_start(host))
        return started[-1]

    def signal_once(seconds):
        if started[0].proc.poll() is None and not hasattr(signal_once, "done"):
            signal_once.done = True  # type: ignore[attr-defined]
            handler = signal.getsignal(sig)
            assert callable(handler), f"no handler for {sig!r} while the replay is live"
            handler(sig, None)
        real_sleep(seconds)

    monkeypatch.setattr(scara._meshcat_server, "start_server", start)
    monkeypatch.setattr(scara.replay.time, "sleep", signal_once)
    try:
        if sig == signal.SIGINT:
            scara.replay.replay_file(run_file)  # Ctrl-C: the normal end of a live replay
        else:
            with pytest.raises(SystemExit) as exit_info:
                scara.replay.replay_file(run_file)
            assert exit_info.value.code == 128 + signal.SIGTERM
        assert hasattr(signal_once, "done") and len(started) == 1
        assert started[0].proc.poll() is not None  # stopped and reaped before returning
        assert "Meshcat replay of" in capsys.readouterr().out
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handler restored
    finally:
        for server in started:
            server.stop()


@pytest.mark.slow
def test_host_that_is_not_this_machines_fails_at_once_with_one_line(run_file) -> None:
    host = "198.51.100.77"  # TEST-NET-2 (RFC 5737): on no machine's interface
    local = {a.address for addrs in psutil.net_if_addrs().values() for a in addrs}
    if host in local:  # pragma: no cover
        pytest.skip(f"{host} is an address of this machine")
    start = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "scara.cli", "replay", str(run_file), "--host", host],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr == (
        f"scara: error: the Meshcat server did not start: cannot listen on {host}:"
        " Cannot assign requested address\n"
    )
    assert time.monotonic() - start < 20  # not a thousand ports tried one by one
