"""The ``scara`` command: ``info``, ``study``, ``campaign``, ``identify``, ``cycle`` and
``replay``.

Every failure is one line on stderr: exit status 2 for bad input, refused or unwritable
output and resource limits, 3 for an internal error (``SCARA_DEBUG=1`` shows its
traceback), 130 after Ctrl-C and 128 + the signal number after SIGTERM or SIGHUP (the
study's workers are stopped and its temporary folder removed first).

One module per command (:mod:`scara.cli.info`, :mod:`~scara.cli.study`,
:mod:`~scara.cli.campaign`, :mod:`~scara.cli.identify`, :mod:`~scara.cli.cycle`,
:mod:`~scara.cli.replay`: its
options, examples and what it runs), the parser that gathers them
(:mod:`scara.cli.parser`, its number types in :mod:`scara.cli.argtypes`), and what they
share: messages, warnings and the error line (:mod:`scara.cli.common`), the output folders
(:mod:`scara.cli.output`) and the stopping signals (:mod:`scara.cli.signals`).
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Sequence
from typing import NoReturn

# the names of the command line module before it became a package, re-exported
from scara.cli.common import (  # noqa: F401
    EXIT_ERROR,
    EXIT_INTERNAL,
    _error_line,
    _one_line,
    _setup_logging,
    _Warnings,
    log,
)
from scara.cli.output import DEFAULT_OUT, _output  # noqa: F401
from scara.cli.parser import EXAMPLES, build_parser  # noqa: F401
from scara.cli.signals import STOPPED, Terminated, install_handlers, restore_handlers


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input, 3 internal error)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed on one line
        return exc.code if isinstance(exc.code, int) else EXIT_ERROR
    _setup_logging(args)
    for stream in (sys.stdout, sys.stderr):  # a name the terminal's encoding cannot show
        if hasattr(stream, "reconfigure"):  # is written escaped (\u2192), not a crash
            stream.reconfigure(errors="backslashreplace")
    # the libraries every command loads, loaded before the stopping signals raise: a signal
    # raised inside an import can be swallowed (trimesh's optional imports catch
    # BaseException) or leave a half-registered extension (Pinocchio's); until main's
    # handlers are in, the console script's end the process at once (scara._entry)
    import pinocchio  # noqa: F401
    import yourdfpy  # noqa: F401

    debug = os.environ.get("SCARA_DEBUG", "") not in ("", "0")
    # batch commands hold warnings back: an error is then the only line on stderr
    shown = _Warnings(hold=args.command != "replay")
    old_show = warnings.showwarning
    old_handlers = install_handlers()
    if not debug:
        warnings.showwarning = shown.show
    try:
        status = int(args.func(args))
        shown.flush()
        return status
    except KeyboardInterrupt:
        print("scara: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print(f"scara: stopped by {exc}", file=sys.stderr)
        return 128 + exc.signum
    except Exception as exc:
        if debug:
            raise
        line, status = _error_line(exc)
        print(line, file=sys.stderr)
        return status
    finally:
        warnings.showwarning = old_show
        restore_handlers(old_handlers)


def entry() -> NoReturn:
    """The console script: :func:`main`, then exit with its status.

    After a stopping signal, :func:`main` has already stopped the workers and removed the
    temporaries; the process then ends at once (``os._exit`` after flushing its streams)
    instead of running the interpreter's shutdown, whose joins of a process pool's helper
    threads can wait forever once a signal interrupted the pool (an exception raised by the
    signal handler may leave one of its locks held).
    """
    status = main()
    if status in STOPPED:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(status)
    sys.exit(status)
