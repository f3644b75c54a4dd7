"""The Meshcat server on loopback, tied to its parent (run as a script: ``python FILE``).

meshcat 0.3.2 starts its server (``meshcat.servers.zmqserver``) with tornado's ``listen(port)``
and no address, so the web viewer listens on every interface (0.0.0.0 and [::]). This launcher
runs the same ``ZMQWebSocketBridge`` with the web server bound to ``--host`` (127.0.0.1 unless
the user widens it) and ZeroMQ always on ``tcp://127.0.0.1`` (only the parent talks to it).

The server ends with its parent: the parent stops it on exit (:meth:`MeshcatServer.stop`);
if the parent is killed outright, the kernel sends the server SIGTERM (``PR_SET_PDEATHSIG``),
and a watchdog thread that sees the parent pid change exits within a second as a fallback.

The process runs this file by path (``runpy.run_path``), not as ``scara._meshcat_server``:
importing the ``scara`` package (Pinocchio, yourdfpy, Numba) would add 2 s and 180 MB to a
server that needs none of it. So this module imports only the standard library at the top.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import errno
import functools
import ipaddress
import os
import selectors
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
WATCH_PERIOD = 0.5  # [s] between two looks at the parent pid
START_TIMEOUT = 30.0  # [s] for the server to report its addresses


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an IP address or ``localhost``) is a loopback address.

    Raises:
        ScaraError: ``host`` is neither an IP address nor ``localhost``.
    """
    from scara.core.errors import ScaraError

    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        raise ScaraError(f"--host must be an IP address or localhost, got {host!r}") from None


def url_host(host: str) -> str:
    """``host`` as it goes in a URL (an IPv6 address in brackets)."""
    return f"[{host}]" if ":" in host else host


@dataclass
class MeshcatServer:
    """A running server process and where it listens."""

    proc: subprocess.Popen
    zmq_url: str  # tcp://127.0.0.1:PORT
    web_url: str  # http://HOST:PORT/static/

    def stop(self, timeout: float = 3.0) -> None:
        """SIGTERM, then SIGKILL after ``timeout`` seconds; wait until the process is gone."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()


def start_server(host: str = "127.0.0.1", timeout: float = START_TIMEOUT) -> MeshcatServer:
    """Start the server process; return once it listens (its addresses read from its stdout)."""
    run_this_file = "import runpy, sys; runpy.run_path(sys.argv.pop(1), run_name='__main__')"
    cmd = [sys.executable, "-u", "-c", run_this_file, __file__, "--parent-pid", str(os.getpid())]
    proc = subprocess.Popen(
        [*cmd, "--host", host],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        bufsize=0,  # unbuffered: readline() never holds a line back from select()
        stderr=subprocess.DEVNULL,  # tornado logs each browser connection; errors come on stdout
        start_new_session=True,  # a Ctrl-C reaches the parent, which stops the server
    )
    server = MeshcatServer(proc, "", "")
    try:
        fields = _read_addresses(proc, timeout)
    except BaseException:  # a timeout, or SIGTERM / Ctrl-C while waiting
        server.stop()
        raise
    server.zmq_url, server.web_url = fields["zmq_url"], fields["web_url"]
    return server


def _read_addresses(proc: subprocess.Popen, timeout: float) -> dict[str, str]:
    """The ``key=value`` lines the server prints once it listens (``zmq_url``, ``web_url``)."""
    from scara.core.errors import ScaraError

    fields: dict[str, str] = {}
    deadline = time.monotonic() + timeout
    assert proc.stdout is not None
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        while "web_url" not in fields:
            if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
                raise ScaraError(f"the Meshcat server did not start within {timeout:g} s")
            raw = proc.stdout.readline()
            if not raw:  # end of file: the server exited
                raise ScaraError(f"the Meshcat server exited with status {proc.wait()}")
            key, _, value = raw.decode("utf-8", "replace").strip().partition("=")
            if key == "error":
                raise ScaraError(f"the Meshcat server did not start: {value}")
            fields[key] = value
    return fields


def _die_with_parent(parent_pid: int) -> None:
    """Exit when ``parent_pid`` is no longer our parent (killed, even by SIGKILL)."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the watchdog alone
        pass
    if os.getppid() != parent_pid:  # the parent died before the line above
        os._exit(0)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(WATCH_PERIOD)
        os._exit(0)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _listen(listen, host: str, port: int, **kwargs):
    """tornado's ``Application.listen`` on ``host``; a port in use is the only error retried.

    meshcat tries the next port on any ``OSError``; an address that is not this machine's
    would be tried on a thousand ports, so it becomes an error at once.
    """
    try:
        return listen(port, address=host, **kwargs)
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            raise
        raise RuntimeError(f"cannot listen on {host}: {exc.strerror or exc}") from None


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="scara/_meshcat_server.py", description=__doc__)
    parser.add_argument("--parent-pid", type=int, required=True, help="exit when this pid ends")
    parser.add_argument("--host", default="127.0.0.1", help="address of the web viewer")
    args = parser.parse_args(argv)
    _die_with_parent(args.parent_pid)
    try:
        from meshcat.servers import zmqserver

        class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
            def make_app(self):
                app = super().make_app()
                app.listen = functools.partial(_listen, app.listen, args.host)
                return app

        bridge = LoopbackBridge(host="127.0.0.1")  # ZeroMQ: tcp://127.0.0.1:PORT
        bridge.web_url = f"http://{url_host(args.host)}:{bridge.fileserver_port}/static/"
    except Exception as exc:  # reported to the parent as one line
        print(f"error={exc}".replace("\n", " "), flush=True)
        sys.exit(1)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
