"""The ``scara`` console script's first module: the stopping signals are handled from its
first line, before the command line module and its imports load (about 20 ms).

Until :func:`scara.cli.main` installs its own handlers, nothing has started (no worker, no
temporary file, no output), so a SIGINT, SIGTERM or SIGHUP ends the process at once with one
line and the usual status (128 + the signal). What comes before this module, the Python
interpreter's own start (its ``site`` import, some 10-60 ms), is the interpreter's: a
Ctrl-C there gets Python's message, whatever a package does.
"""

from __future__ import annotations

import os
import signal
from typing import NoReturn

_SIGNALS = [signal.SIGINT, signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])


def _early(signum: int, frame: object) -> None:
    what = "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
    try:
        os.write(2, f"scara: {what}\n".encode())
    except OSError:
        pass
    os._exit(128 + signum)


def entry() -> NoReturn:
    """Handle the stopping signals, then run :func:`scara.cli.entry`."""
    for s in _SIGNALS:
        if signal.getsignal(s) is not signal.SIG_IGN:  # an ignored one stays ignored
            signal.signal(s, _early)
    from scara.cli import entry as cli_entry

    cli_entry()
