"""``scara replay``: a saved run in Meshcat, live or as a standalone HTML file."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from scara.cli.argtypes import _decimal

NAME = "replay"
HELP = "replay a saved run in Meshcat (live or standalone HTML)"
EXAMPLES = """examples:
  scara replay results/seed-study/control/adaptive.npz
  scara replay results/seed-study/control/adaptive.npz --html adaptive.html
  scara replay results/identify/runs/excitation.npz --speed 4 --no-ghost"""


def add_parser(command: Callable[[str, str, str], argparse.ArgumentParser]) -> None:
    """The command and its options, on the parser that ``command(name, help, examples)`` adds."""
    p = command(NAME, HELP, EXAMPLES)
    p.add_argument("run", help="a run file (.npz) written by the study")
    p.add_argument(
        "--html",
        default=None,
        help="write a standalone HTML file instead of serving (default: serve the live viewer)",
    )
    p.add_argument("--speed", type=_decimal, default=1.0, help="playback speed factor")
    p.add_argument(
        "--urdf",
        default=None,
        help="URDF of the arm to draw (default: the one the run file records, else the"
        " reference SCARA)",
    )
    p.add_argument("--no-ghost", action="store_true", help="do not draw the reference ghost")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address the live viewer listens on (others warn)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Serve the replay (until stopped) or write its HTML file; the exit status."""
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
