"""The ``scara`` command: ``info``, ``study`` and ``replay``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from scara.errors import ScaraError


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
    )
    return 0


def _replay(args: argparse.Namespace) -> int:
    from scara.replay import replay_file

    replay_file(args.run, html=args.html, speed=args.speed, urdf=args.urdf, ghost=not args.no_ghost)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="scara", description=__doc__)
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
    p.add_argument("--out", default="results/seed-study", help="output folder")
    p.add_argument("--no-figures", action="store_true", help="skip figures, replays and report")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    p.set_defaults(func=_study)

    p = sub.add_parser("replay", help="replay a saved run in Meshcat (live or standalone HTML)")
    p.add_argument("run", help="a run file (.npz) written by the study")
    p.add_argument("--html", default=None, help="write a standalone HTML file instead of serving")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed factor")
    p.add_argument("--urdf", default=None, help="URDF of the arm (default: the reference SCARA)")
    p.add_argument("--no-ghost", action="store_true", help="do not draw the reference ghost")
    p.set_defaults(func=_replay)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input)."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ScaraError as exc:
        print(f"scara: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("scara: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
