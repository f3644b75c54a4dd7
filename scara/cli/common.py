"""What every ``scara`` command shares: its exit statuses, its ``scara: ...`` messages and
warnings, and the one line that an error becomes."""

from __future__ import annotations

import argparse
import logging
import os
import re
import sys
from typing import Any

from scara.core.errors import ScaraError

EXIT_ERROR, EXIT_INTERNAL = 2, 3
log = logging.getLogger("scara")


def _setup_logging(args: argparse.Namespace) -> None:
    """Messages as ``scara: ...`` on stderr: INFO by default, DEBUG with -v, WARNING with -q."""
    verbose, quiet = getattr(args, "verbose", False), getattr(args, "quiet", False)
    level = logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("scara: %(message)s"))
    log.handlers[:] = [handler]
    log.setLevel(level)
    log.propagate = False


class _Warnings:
    """Python warnings (NumPy's and ours) as one line each; held back until success if asked."""

    def __init__(self, hold: bool) -> None:
        self.hold, self.pid = hold, os.getpid()
        self.held: list[str] = []

    def show(self, message: Any, category: type, *args: Any, **kwargs: Any) -> None:
        kind = "" if category is UserWarning else f"{category.__name__}: "
        text = f"scara: warning: {kind}{_one_line(str(message))}"
        if self.hold and os.getpid() == self.pid:  # forked workers print at once
            if text not in self.held:
                self.held.append(text)
        else:
            print(text, file=sys.stderr, flush=True)

    def flush(self) -> None:
        for text in self.held:
            print(text, file=sys.stderr)
        self.held.clear()


def _one_line(text: str) -> str:
    return re.sub(r"\s*\n\s*", " ", text.strip())


def _describe_os_error(exc: OSError) -> str:
    if exc.filename is None:
        return _one_line(str(exc))
    names = f"{exc.filename}" + (f" -> {exc.filename2}" if exc.filename2 is not None else "")
    return f"{names}: {exc.strerror or exc}"


def _error_line(exc: Exception) -> tuple[str, int]:
    if isinstance(exc, ScaraError):
        return f"scara: error: {_one_line(str(exc))}", EXIT_ERROR
    if isinstance(exc, MemoryError):
        detail = f" ({_one_line(str(exc))})" if str(exc) else ""
        return f"scara: error: out of memory{detail}", EXIT_ERROR
    if isinstance(exc, OSError):
        return f"scara: error: {_describe_os_error(exc)}", EXIT_ERROR
    return (
        f"scara: internal error: {type(exc).__name__}: {_one_line(str(exc))} "
        "(set SCARA_DEBUG=1 for the traceback)",
        EXIT_INTERNAL,
    )
