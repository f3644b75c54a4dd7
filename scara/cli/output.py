"""The commands' output folders: the default ones, and when a previous result there may be
replaced."""

from __future__ import annotations

import argparse

from scara.cli.common import log

DEFAULT_OUT = {"study": "results/seed-study", "campaign": "results/campaign",
               "identify": "results/identify", "cycle": "results/cycle"}  # fmt: skip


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
