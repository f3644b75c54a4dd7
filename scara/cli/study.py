"""``scara study``: the whole study of a study file (default the seed study) and its report."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from scara.cli.argtypes import _jobs
from scara.cli.common import log
from scara.cli.output import DEFAULT_OUT, _output, _said_replaced

NAME = "study"
HELP = "run the whole seed study and write its report"
EXAMPLES = """examples:
  scara study                                       # the seed study into results/seed-study
  scara study --scenario scenarios/fast_cycle.toml --out results/fast-cycle
  scara study --urdf my_arm.urdf --out results/my-arm --jobs 1 --no-figures

Without --out, results/seed-study is replaced when it holds a previous study (and only
then); an --out you name needs --overwrite to replace a previous result."""


def add_parser(command: Callable[[str, str, str], argparse.ArgumentParser]) -> None:
    """The command and its options, on the parser that ``command(name, help, examples)`` adds."""
    p = command(NAME, HELP, EXAMPLES)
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
    p.add_argument(
        "--no-figures",
        action="store_true",
        help="skip figures and replays (the report keeps its tables and text)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a previous result (a folder marked .scara-output) atomically",
    )
    p.add_argument(
        "--jobs", type=_jobs, default=None, help="worker processes (default and most: all cores)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the study into its output folder and name its report; the exit status."""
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
    print(f"report: {out}/report.html")  # with --no-figures too: its tables and text
    return 0
