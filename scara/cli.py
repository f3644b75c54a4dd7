"""The ``scara`` command: ``info``, ``study``, ``campaign``, ``identify`` and ``replay``.

Every failure is one line on stderr: exit status 2 for bad input, refused or unwritable
output and resource limits, 3 for an internal error (``SCARA_DEBUG=1`` shows its
traceback), 130 after Ctrl-C and 128 + the signal number after SIGTERM or SIGHUP (the
study's workers are stopped and its temporary folder removed first).
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from typing import Any, NoReturn

from scara import __version__
from scara.errors import ScaraError

EXIT_ERROR, EXIT_INTERNAL = 2, 3


def _info(args: argparse.Namespace) -> int:
    from scara.info import describe
    from scara.robot import load_robot

    robot = load_robot(
        args.urdf, payload=args.payload, ee_frame=args.ee_frame, strict=not args.lenient
    )
    print(describe(robot))
    return 0


def _study(args: argparse.Namespace) -> int:
    from scara.study import run_study

    run_study(
        scenario=args.scenario,
        out=args.out,
        figures=not args.no_figures,
        overwrite=args.overwrite,
        progress=not args.quiet,
        jobs=args.jobs,
        urdf=args.urdf,
    )
    return 0


def _campaign(args: argparse.Namespace) -> int:
    from scara.campaign.runner import load_campaign, run_campaign

    cfg = load_campaign(args.config, samples=args.samples, seed=args.seed)
    run_campaign(cfg, args.out, workers=args.workers, scheduler=args.scheduler,
                 overwrite=args.overwrite, progress=not args.quiet)  # fmt: skip
    if not args.quiet:
        print(f"campaign written to {args.out} (report: {args.out}/report.html)", file=sys.stderr)
    return 0


def _identify(args: argparse.Namespace) -> int:
    from scara.identification.pipeline import IdentifyOptions, run_identify

    opts = IdentifyOptions(urdf=args.urdf, payload=args.payload, noise_scale=args.noise_scale,
                           counts=args.counts or None, seed=args.seed, harmonics=args.harmonics,
                           base_frequency=args.base_frequency, periods=args.periods)  # fmt: skip
    result = run_identify(opts, args.out, overwrite=args.overwrite, progress=not args.quiet,
                          figures=not args.no_figures)  # fmt: skip
    if not args.quiet:
        s = result.summary
        c = s["condition_number"]
        seed = "" if c["seed_path"] is None else f"seed path {c['seed_path']:.4g}, "
        line = f"condition number: {seed}start {c['initial']:.4g}, optimised {c['optimised']:.4g}"
        if s["payload_kg"]:
            p = s["payload_kg"]
            line += f"; payload {p['estimate']:.4g} +- {p['std']:.2g} kg (true {p['true']:g})"
        print(line, file=sys.stderr)
        print(f"identification written to {args.out} ({s['timing']['total_s']:.0f} s)",
              file=sys.stderr)  # fmt: skip
    return 0


def _replay(args: argparse.Namespace) -> int:
    from scara.replay import replay_file

    replay_file(
        args.run,
        html=args.html,
        speed=args.speed,
        urdf=args.urdf,
        ghost=not args.no_ghost,
        host=args.host,
    )
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``scara study: error: argument --jobs: ...``."""

    def error(self, message: str) -> NoReturn:
        hint = "" if message.startswith("argument ") else f" (see '{self.prog} --help')"
        self.exit(EXIT_ERROR, f"{self.prog}: error: {_one_line(message)}{hint}\n")


def _jobs(text: str) -> int:
    """``--jobs``: a whole number >= 1 (more than the usable cores is capped by the study)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be a whole number of worker processes >= 1, got {text!r}"
        ) from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {n}")
    return n


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return v


def _non_negative(text: str) -> float:
    v = _number(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return v


def _positive(text: str) -> float:
    v = _number(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return v


def _counts(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {n}")
    return n


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="scara", description=__doc__.split("\n\n")[0])
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("info", help="print joints, limits, masses, motor data and the DH table")
    p.add_argument("--urdf", default=None, help="URDF file (default: the reference SCARA)")
    p.add_argument("--payload", type=float, default=0.0, help="point mass at the flange [kg]")
    p.add_argument("--ee-frame", default="flange", help="end-effector frame name")
    p.add_argument(
        "--lenient", action="store_true", help="accept robots without motor data (other arms)"
    )
    p.set_defaults(func=_info)

    p = sub.add_parser("study", help="run the whole seed study and write its report")
    p.add_argument("--scenario", default=None, help="study scenario TOML (default: the seed study)")
    p.add_argument(
        "--urdf",
        default=None,
        help="the arm's URDF, instead of the study file's urdf (default: the reference SCARA)",
    )
    p.add_argument(
        "--out",
        default="results/seed-study",
        help="output folder: new, empty, or a previous result (never the current folder, a "
        "parent of it, or the home folder)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip figures, replays and report")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a previous result (a folder marked .scara-output) atomically",
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument(
        "--jobs", type=_jobs, default=None, help="worker processes (default and most: all cores)"
    )
    p.set_defaults(func=_study)

    p = sub.add_parser("campaign", help="Monte-Carlo runs of a study on sampled plants, on Dask")
    p.add_argument("config", help="campaign TOML ([campaign] study, samples, seed; [uncertainty])")
    p.add_argument("--out", default="results/campaign", help="output folder")
    p.add_argument("--samples", type=_jobs, default=None, help="samples (default: the file's)")
    p.add_argument("--seed", type=int, default=None, help="seed (default: the file's)")
    p.add_argument("--workers", type=_jobs, default=None,
                   help="local worker processes (default: one per usable core)")  # fmt: skip
    p.add_argument("--scheduler", default=None, help="an existing Dask scheduler, tcp://HOST:PORT")
    p.add_argument("--overwrite", action="store_true",
                   help="start afresh: drop an interrupted campaign's rows, replace a complete "
                   "one (without it an interrupted campaign resumes)")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no messages")
    p.set_defaults(func=_campaign)

    p = sub.add_parser("identify", help="identify the dynamic parameters from simulated "
                       "experiments: excitation, estimation, validation")  # fmt: skip
    p.add_argument("--urdf", default=None, help="the arm (default: the reference SCARA)")
    p.add_argument("--payload", type=_non_negative, default=3.0,
                   help="[kg] unknown payload of the second experiment (0: none; default 3)")
    p.add_argument("--noise-scale", type=_non_negative, default=1.0,
                   help="times the default sensor and current noise (0: none; default 1)")
    p.add_argument("--counts", type=_counts, default=4096,
                   help="encoder counts per motor revolution (0: no quantisation; default 4096)")
    p.add_argument("--seed", type=_counts, default=0, help="seed of the noise (default 0)")
    p.add_argument("--harmonics", type=_jobs, default=5,
                   help="harmonics of the Fourier excitation (default 5)")
    p.add_argument("--base-frequency", type=_positive, default=0.1,
                   help="[Hz] of the excitation (its period is 1 / f; default 0.1)")
    p.add_argument("--periods", type=_jobs, default=2,
                   help="periods of the excitation in each experiment (default 2)")
    p.add_argument("--out", default="results/identify", help="output folder")
    p.add_argument("--overwrite", action="store_true", help="replace a previous result")
    p.add_argument("--no-figures", action="store_true", help="skip figures and report")
    p.add_argument("--quiet", action="store_true", help="no progress display or summary")
    p.set_defaults(func=_identify)

    p = sub.add_parser("replay", help="replay a saved run in Meshcat (live or standalone HTML)")
    p.add_argument("run", help="a run file (.npz) written by the study")
    p.add_argument("--html", default=None, help="write a standalone HTML file instead of serving")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed factor")
    p.add_argument("--urdf", default=None, help="URDF of the arm (default: the reference SCARA)")
    p.add_argument("--no-ghost", action="store_true", help="do not draw the reference ghost")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address the live viewer listens on (default 127.0.0.1; others warn)",
    )
    p.set_defaults(func=_replay)
    return parser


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
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


_MAIN_PID = os.getpid()
_SIGNALS = [signal.SIGINT, signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])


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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input, 3 internal error)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed on one line
        return exc.code if isinstance(exc.code, int) else EXIT_ERROR
    debug = os.environ.get("SCARA_DEBUG", "") not in ("", "0")
    # batch commands hold warnings back: an error is then the only line on stderr
    shown = _Warnings(hold=args.command != "replay")
    old_show = warnings.showwarning
    old_handlers: dict[signal.Signals, Any] = {}
    if threading.current_thread() is threading.main_thread():
        global _MAIN_PID
        _MAIN_PID = os.getpid()
        for s in _SIGNALS:
            old_handlers[s] = signal.signal(s, _on_signal)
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
        for sig, handler in old_handlers.items():
            signal.signal(sig, handler)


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


#: exit statuses after a stopping signal (Ctrl-C, SIGTERM, SIGHUP)
STOPPED = {130, 128 + signal.SIGTERM, 128 + signal.SIGHUP}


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


if __name__ == "__main__":
    entry()
