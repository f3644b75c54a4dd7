"""The ``scara`` command: ``info``, ``study``, ``campaign``, ``identify`` and ``replay``.

Every failure is one line on stderr: exit status 2 for bad input, refused or unwritable
output and resource limits, 3 for an internal error (``SCARA_DEBUG=1`` shows its
traceback), 130 after Ctrl-C and 128 + the signal number after SIGTERM or SIGHUP (the
study's workers are stopped and its temporary folder removed first).
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from typing import Any, NoReturn

from scara.core.errors import ScaraError
from scara.core.version import __version__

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


def _info(args: argparse.Namespace) -> int:
    from scara.model.robot import load_robot
    from scara.views.info import describe

    robot = load_robot(
        args.urdf, payload=args.payload, ee_frame=args.ee_frame, strict=not args.lenient
    )
    print(describe(robot))
    return 0


def _output(args: argparse.Namespace, kind: str) -> tuple[str, bool]:
    """(--out, overwrite): a folder the user names is replaced only with --overwrite; the
    default folder is replaced when it holds a previous result of the same command (so
    that the quick start can be run again), and refused otherwise."""
    if args.out is not None:
        return args.out, args.overwrite
    from pathlib import Path

    from scara.apps.outdir import read_marker

    out = DEFAULT_OUT[kind]
    marker = read_marker(Path(out))
    previous = marker is not None and marker.get("kind") == kind
    # said once the run has replaced it (a refusal, e.g. a file of the user's in the folder
    # or another run holding its lock, is then the only line)
    args.replaced_default = previous and not args.overwrite
    return out, args.overwrite or previous


def _said_replaced(args: argparse.Namespace, kind: str, out: str) -> None:
    if getattr(args, "replaced_default", False):
        log.info("replaced the previous %s in %s (the default folder)", kind, out)


def _study(args: argparse.Namespace) -> int:
    from scara.apps.study import run_study

    out, overwrite = _output(args, "study")
    log.debug("study: scenario %s, urdf %s, out %s, jobs %s", args.scenario or "the seed study",
              args.urdf or "the study file's", out, args.jobs or "all cores")  # fmt: skip
    run_study(
        scenario=args.scenario,
        out=out,
        figures=not args.no_figures,
        overwrite=overwrite,
        progress=not args.quiet,
        jobs=args.jobs,
        urdf=args.urdf,
    )
    _said_replaced(args, "study", out)
    print(f"report: {out}/report.html" if not args.no_figures else f"summary: {out}/summary.json")
    return 0


def _campaign(args: argparse.Namespace) -> int:
    from scara.apps.campaign.runner import load_campaign, run_campaign

    cfg = load_campaign(args.config, samples=args.samples, seed=args.seed)
    run_campaign(cfg, args.out, workers=args.workers, scheduler=args.scheduler,
                 overwrite=args.overwrite, progress=not args.quiet)  # fmt: skip
    print(f"report: {args.out}/report.html")
    return 0


def _identify(args: argparse.Namespace) -> int:
    from scara.apps.identification.pipeline import IdentifyOptions, run_identify

    out, overwrite = _output(args, "identify")
    opts = IdentifyOptions(urdf=args.urdf, payload=args.payload, noise_scale=args.noise_scale,
                           counts=args.counts or None, seed=args.seed, harmonics=args.harmonics,
                           base_frequency=args.base_frequency, periods=args.periods,
                           lenient=args.lenient, ee_frame=args.ee_frame)  # fmt: skip
    log.debug("identify: %s, out %s", opts, out)
    result = run_identify(opts, out, overwrite=overwrite, progress=not args.quiet,
                          figures=not args.no_figures)  # fmt: skip
    _said_replaced(args, "identify", out)
    s = result.summary
    c = s["condition_number"]
    seed = "" if c["seed_path"] is None else f"seed path {c['seed_path']:.4g}, "
    line = f"condition number: {seed}start {c['initial']:.4g}, optimised {c['optimised']:.4g}"
    if s["payload_kg"]:
        p = s["payload_kg"]
        line += f"; payload {p['estimate']:.4g} +- {p['std']:.2g} kg (true {p['true']:g})"
    log.info(line)
    log.info("identification written to %s in %.0f s", out, s["timing"]["total_s"])
    print(f"report: {out}/report.html" if not args.no_figures
          else f"summary: {out}/identification.json")  # fmt: skip
    return 0


def _replay(args: argparse.Namespace) -> int:
    from scara.views.replay import replay_file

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


def _whole_number(minimum: int, of: str = ""):
    """An argparse type: a whole number >= ``minimum`` (``of``: what it counts, for the
    message on text that is not a number)."""

    def parse(text: str) -> int:
        try:
            if not _WHOLE.fullmatch(text.strip()):  # int() reads "1_0" and other scripts' digits
                raise ValueError(text)
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be a whole number {of}>= {minimum}, got {text!r}"
            ) from None
        if n < minimum:
            raise argparse.ArgumentTypeError(f"must be a whole number >= {minimum}, got {n}")
        return n

    return parse


#: --jobs, --samples, --workers (more jobs than usable cores are capped by the study);
#: --harmonics, --periods; --counts and --seed
_jobs = _whole_number(1, "of worker processes ")
_whole = _whole_number(1)
_counts = _whole_number(0)


#: what the command line takes as numbers: ASCII digits, no "_" separators (which int() and
#: float() accept, as they do the digits of other scripts)
_WHOLE = re.compile(r"[+-]?[0-9]+", re.ASCII)
_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:inf|nan)",
                      re.ASCII | re.IGNORECASE)  # fmt: skip


def _decimal(text: str) -> float:
    """A number in ASCII digits (inf and nan too: the command checks its range itself)."""
    if not _DECIMAL.fullmatch(text.strip()):
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}")
    return float(text)


def _number(text: str) -> float:
    v = _decimal(text)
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


DEFAULT_OUT = {"study": "results/seed-study", "campaign": "results/campaign",
               "identify": "results/identify"}  # fmt: skip

EXAMPLES = {
    "info": """examples:
  scara info
  scara info --urdf robots/scara/scara_coulomb.urdf --payload 3
  scara info --urdf ur5_robot.urdf --ee-frame tool0 --lenient""",
    "study": """examples:
  scara study                                       # the seed study into results/seed-study
  scara study --scenario scenarios/fast_cycle.toml --out results/fast-cycle
  scara study --urdf my_arm.urdf --out results/my-arm --jobs 1 --no-figures

Without --out, results/seed-study is replaced when it holds a previous study (and only
then); an --out you name needs --overwrite to replace a previous result.""",
    "campaign": """examples:
  scara campaign scenarios/campaign.toml
  scara campaign scenarios/campaign.toml --samples 20 --workers 2 --out results/camp20
  scara campaign scenarios/campaign.toml --scheduler tcp://10.0.0.5:8786 --out /shared/camp""",
    "identify": """examples:
  scara identify                                    # into results/identify
  scara identify --noise-scale 0 --counts 0 --out results/id-clean
  scara identify --urdf robots/scara/scara_coulomb.urdf --payload 5 --out results/id-coulomb

Without --out, results/identify is replaced when it holds a previous identification.""",
    "replay": """examples:
  scara replay results/seed-study/control/adaptive.npz
  scara replay results/seed-study/control/adaptive.npz --html adaptive.html
  scara replay results/identify/runs/excitation.npz --speed 4 --no-ghost""",
}


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Examples kept as written; each option's default shown unless its help says it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if (
            "default" in text
            or d is None
            or d is False
            or d is argparse.SUPPRESS
            or action.nargs == 0
            or not action.option_strings
        ):
            return text
        return f"{text} (default: %(default)s)"


def _common() -> argparse.ArgumentParser:
    """-v/--verbose and -q/--quiet, shared by every command."""
    common = argparse.ArgumentParser(add_help=False)
    group = common.add_argument_group("messages")
    group.add_argument("-v", "--verbose", action="store_true",
                       help="diagnostic messages too (logging level DEBUG)")  # fmt: skip
    group.add_argument("-q", "--quiet", action="store_true",
                       help="no progress display and no messages but errors and warnings")  # fmt: skip
    return common


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="scara",
        description="Analysis and control of a 4-DOF SCARA arm: the study, Monte-Carlo "
        "campaigns, identification and Meshcat replays.",
        epilog="Run 'scara COMMAND --help' for a command's options and examples.",
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = [_common()]

    def command(name: str, help: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=help[0].upper() + help[1:] + ".",
                              epilog=EXAMPLES[name], formatter_class=_Formatter,
                              parents=common)  # fmt: skip

    p = command("info", "print joints, limits, masses, motor data and the DH table")
    p.add_argument("--urdf", default=None, help="URDF file (default: the reference SCARA)")
    p.add_argument("--payload", type=_number, default=0.0, help="point mass at the flange [kg]")
    p.add_argument("--ee-frame", default="flange", help="end-effector frame name")
    p.add_argument(
        "--lenient", action="store_true", help="accept robots without motor data (other arms)"
    )
    p.set_defaults(func=_info)

    p = command("study", "run the whole seed study and write its report")
    p.add_argument("--scenario", default=None, help="study scenario TOML (default: the seed study)")
    p.add_argument(
        "--urdf",
        default=None,
        help="the arm's URDF, instead of the study file's urdf (default: the reference SCARA)",
    )
    p.add_argument(
        "--out",
        default=None,
        help=f"output folder (default: {DEFAULT_OUT['study']}): new, empty, or a previous "
        "result (never the current folder, a parent of it, or the home folder)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip figures, replays and report")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a previous result (a folder marked .scara-output) atomically",
    )
    p.add_argument(
        "--jobs", type=_jobs, default=None, help="worker processes (default and most: all cores)"
    )
    p.set_defaults(func=_study)

    p = command("campaign", "Monte-Carlo runs of a study on sampled plants, on Dask")
    p.add_argument("config", help="campaign TOML ([campaign] study, samples, seed; [uncertainty])")
    p.add_argument("--out", default=DEFAULT_OUT["campaign"], help="output folder")
    p.add_argument("--samples", type=_jobs, default=None, help="samples (default: the file's)")
    p.add_argument("--seed", type=_counts, default=None, help="seed (default: the file's)")
    p.add_argument("--workers", type=_jobs, default=None,
                   help="local worker processes (default: one per usable core)")  # fmt: skip
    p.add_argument("--scheduler", default=None,
                   help="an existing Dask scheduler, tcp://HOST:PORT (default: a local cluster)")  # fmt: skip
    p.add_argument("--overwrite", action="store_true",
                   help="start afresh: drop an interrupted campaign's rows, replace a complete "
                   "one (without it an interrupted campaign resumes)")  # fmt: skip
    p.set_defaults(func=_campaign)

    p = command("identify", "identify the dynamic parameters from simulated experiments: "
                "excitation, estimation, validation")  # fmt: skip
    p.add_argument("--urdf", default=None, help="the arm (default: the reference SCARA)")
    p.add_argument("--payload", type=_non_negative, default=3.0,
                   help="unknown payload of the second experiment [kg] (0: none)")  # fmt: skip
    p.add_argument("--noise-scale", type=_non_negative, default=1.0,
                   help="times the default sensor and current noise (0: none)")  # fmt: skip
    p.add_argument("--counts", type=_counts, default=4096,
                   help="encoder counts per motor revolution (0: no quantisation)")  # fmt: skip
    p.add_argument("--seed", type=_counts, default=0, help="seed of the noise")
    p.add_argument("--harmonics", type=_whole, default=5,
                   help="harmonics of the Fourier excitation (2 to 20)")  # fmt: skip
    p.add_argument("--base-frequency", type=_positive, default=0.1,
                   help="base frequency of the excitation [Hz] (its period is 1 / f)")  # fmt: skip
    p.add_argument("--periods", type=_whole, default=2,
                   help="periods of the excitation in each experiment")  # fmt: skip
    p.add_argument("--ee-frame", default="flange", help="end-effector frame name")
    p.add_argument("--lenient", action="store_true",
                   help="accept robots without motor data (other arms)")  # fmt: skip
    p.add_argument("--out", default=None,
                   help=f"output folder (default: {DEFAULT_OUT['identify']})")  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="replace a previous result")
    p.add_argument("--no-figures", action="store_true", help="skip figures and report")
    p.set_defaults(func=_identify)

    p = command("replay", "replay a saved run in Meshcat (live or standalone HTML)")
    p.add_argument("run", help="a run file (.npz) written by the study")
    p.add_argument("--html", default=None, help="write a standalone HTML file instead of serving")
    p.add_argument("--speed", type=_decimal, default=1.0, help="playback speed factor")
    p.add_argument("--urdf", default=None, help="URDF of the arm (default: the reference SCARA)")
    p.add_argument("--no-ghost", action="store_true", help="do not draw the reference ghost")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address the live viewer listens on (others warn)",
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
