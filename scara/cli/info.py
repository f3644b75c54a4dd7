"""``scara info``: an arm's joints, limits, masses, motor data and DH table."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from scara.cli.argtypes import _number

NAME = "info"
HELP = "print joints, limits, masses, motor data and the DH table"
EXAMPLES = """examples:
  scara info
  scara info --urdf robots/scara/scara_coulomb.urdf --payload 3
  scara info --urdf ur5_robot.urdf --ee-frame tool0 --lenient"""


def add_parser(command: Callable[[str, str, str], argparse.ArgumentParser]) -> None:
    """The command and its options, on the parser that ``command(name, help, examples)`` adds."""
    p = command(NAME, HELP, EXAMPLES)
    p.add_argument("--urdf", default=None, help="URDF file (default: the reference SCARA)")
    p.add_argument("--payload", type=_number, default=0.0, help="point mass at the flange [kg]")
    p.add_argument("--ee-frame", default="flange", help="end-effector frame name")
    p.add_argument(
        "--lenient", action="store_true", help="accept robots without motor data (other arms)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the arm's description; the exit status."""
    from scara.model.robot import load_robot
    from scara.views.info import describe

    robot = load_robot(
        args.urdf, payload=args.payload, ee_frame=args.ee_frame, strict=not args.lenient
    )
    print(describe(robot))
    return 0
