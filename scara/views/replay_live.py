"""The live replay's viewer: a Meshcat server process on loopback, the visualizer connected to
it, and SIGTERM turned into an exit so that the server is always stopped."""

from __future__ import annotations

import contextlib
import io
import signal
import threading
from collections.abc import Iterator

from scara.views import _meshcat_server
from scara.views.replay_arm import _meshcat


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
