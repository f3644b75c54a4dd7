"""``scara campaign``: Monte-Carlo runs of a study on sampled plants, on Dask."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from scara.cli.argtypes import _counts, _jobs
from scara.cli.output import DEFAULT_OUT

NAME = "campaign"
HELP = "Monte-Carlo runs of a study on sampled plants, on Dask"
EXAMPLES = """examples:
  scara campaign scenarios/campaign.toml
  scara campaign scenarios/campaign.toml --samples 20 --workers 2 --out results/camp20
  scara campaign scenarios/campaign.toml --scheduler tcp://10.0.0.5:8786 --out /shared/camp"""


def add_parser(command: Callable[[str, str, str], argparse.ArgumentParser]) -> None:
    """The command and its options, on the parser that ``command(name, help, examples)`` adds."""
    p = command(NAME, HELP, EXAMPLES)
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run (or resume) the campaign and name its report; the exit status."""
    from scara.apps.campaign.runner import load_campaign, run_campaign

    cfg = load_campaign(args.config, samples=args.samples, seed=args.seed)
    run_campaign(cfg, args.out, workers=args.workers, scheduler=args.scheduler,
                 overwrite=args.overwrite, progress=not args.quiet)  # fmt: skip
    print(f"report: {args.out}/report.html")
    return 0
