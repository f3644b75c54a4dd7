"""The stopping signals while a command runs: Ctrl-C (SIGINT) raises ``KeyboardInterrupt`` and
SIGTERM or SIGHUP :class:`Terminated` in the main thread, so that ``finally`` blocks stop the
workers and remove the temporaries; the command then exits with 130 or 128 + the signal
number (:data:`STOPPED`)."""

from __future__ import annotations

import logging
import os
import signal
import threading
from typing import Any


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM or SIGHUP, so that ``finally`` blocks clean up."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


def _on_signal(signum: int, frame: object) -> None:
    if os.getpid() != _MAIN_PID:  # a worker forked before it reset its handlers: just end
        os._exit(128 + signum)
    for s in _SIGNALS:  # the cleanup that follows runs undisturbed by a second signal
        signal.signal(s, signal.SIG_IGN)
    # the libraries' own records while they are stopped (Dask's "Exception in callback" and
    # "Couldn't gather keys" from the client's loop thread as its futures are cancelled) are
    # not for the user: the command's one line says what happened (main restores logging)
    logging.disable(logging.CRITICAL)
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


_MAIN_PID = os.getpid()
_SIGNALS = [signal.SIGINT, signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])

#: exit statuses after a stopping signal (Ctrl-C, SIGTERM, SIGHUP)
STOPPED = {130, 128 + signal.SIGTERM, 128 + signal.SIGHUP}


def install_handlers() -> dict[signal.Signals, Any]:
    """In the main thread, this process's handlers of the stopping signals (a worker forked
    later just ends on one); the handlers they replace, to restore (none in another thread)."""
    old: dict[signal.Signals, Any] = {}
    if threading.current_thread() is threading.main_thread():
        global _MAIN_PID
        _MAIN_PID = os.getpid()
        for s in _SIGNALS:
            old[s] = signal.signal(s, _on_signal)
    return old


def restore_handlers(old: dict[signal.Signals, Any]) -> None:
    """The handlers :func:`install_handlers` replaced, put back."""
    for sig, handler in old.items():
        signal.signal(sig, handler)
