"""The stopping signals while a command runs: Ctrl-C (SIGINT) raises ``KeyboardInterrupt`` and
SIGTERM or SIGHUP :class:`Terminated` in the main thread, so that ``finally`` blocks stop the
workers and remove the temporaries; the command then exits with 130 or 128 + the signal
number (:data:`STOPPED`).

Python runs a signal's handler between two instructions of the main thread, wherever it is:
also inside a callback whose exceptions Python cannot raise to anyone, only print ("Exception
ignored in ..."): a garbage-collector callback (Dask's scheduler, which a local campaign runs
in this process, has one on every collection), a ``__del__``, a weakref's callback. The
exception raised there would be lost, and the command would run on to its end, with that
traceback printed. :func:`_unraisable` (``sys.unraisablehook`` while a command runs) sends the
signal again to the main thread instead, which raises it at a later instruction; once the
command stops it drops what such callbacks raise, as ``logging.disable`` drops the libraries'
log records (main restores logging).
"""

from __future__ import annotations

import logging
import os
import signal
import sys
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
    exc = KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)
    _STOP.update(signum=signum, raised=exc)
    raise exc


_MAIN_PID = os.getpid()
_SIGNALS = [signal.SIGINT, signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
_STOP: dict[str, Any] = {"signum": None, "raised": None, "timer": None}  # the last signal
_HOOKS: list[Any] = []  # the unraisable hook that :func:`install_handlers` replaced

#: exit statuses after a stopping signal (Ctrl-C, SIGTERM, SIGHUP)
STOPPED = {130, 128 + signal.SIGTERM, 128 + signal.SIGHUP}

RESEND_AFTER = 0.01
"""[s] after an exception of :func:`_on_signal` was lost in a callback, the signal goes to the
main thread again (from a timer thread: by then the callback and its hook have returned)."""


def _unraisable(info: Any) -> None:
    """``sys.unraisablehook`` while a command runs: until a stopping signal, the previous
    hook's; the exception of :func:`_on_signal` lost in a callback, its signal sent again to
    the main thread (its handler installed again), as often as it gets lost; after the
    signal, whatever else such callbacks raise (a callback the exception cut short may fail
    on every later call) is dropped."""
    if _STOP["signum"] is None:
        (_HOOKS[-1] if _HOOKS else sys.__unraisablehook__)(info)
        return
    if (
        info.exc_value is not _STOP["raised"]
        or threading.current_thread() is not threading.main_thread()
    ):
        return
    signum = _STOP["signum"]
    signal.signal(signum, _on_signal)
    main = threading.main_thread().ident
    resend = getattr(signal, "pthread_kill", None)
    if resend is None:  # not POSIX: to the process
        timer = threading.Timer(RESEND_AFTER, signal.raise_signal, (signum,))
    else:
        timer = threading.Timer(RESEND_AFTER, resend, (main, signum))
    _STOP["timer"] = timer
    timer.start()


def install_handlers() -> dict[signal.Signals, Any]:
    """In the main thread, this process's handlers of the stopping signals (a worker forked
    later just ends on one) and :func:`_unraisable`; the handlers they replace, to restore
    (none in another thread)."""
    old: dict[signal.Signals, Any] = {}
    if threading.current_thread() is threading.main_thread():
        global _MAIN_PID
        _MAIN_PID = os.getpid()
        _STOP.update(signum=None, raised=None, timer=None)
        for s in _SIGNALS:
            old[s] = signal.signal(s, _on_signal)
        _HOOKS.append(sys.unraisablehook)
        sys.unraisablehook = _unraisable
    return old


def restore_handlers(old: dict[signal.Signals, Any]) -> None:
    """The handlers :func:`install_handlers` replaced, put back (a signal still to be sent
    again by :func:`_unraisable` no longer is: the command has ended)."""
    if _STOP["timer"] is not None:
        _STOP["timer"].cancel()
    for sig, handler in old.items():
        signal.signal(sig, handler)
    if old and _HOOKS:
        sys.unraisablehook = _HOOKS.pop()
