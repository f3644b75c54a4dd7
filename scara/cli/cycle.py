"""``scara cycle``: the standard cycle's time-optimal cycle time on an arm, what limits it,
the drives' sizing and the controllers on it."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from scara.cli.argtypes import _number, _positive, _whole_number
from scara.cli.common import log
from scara.cli.output import DEFAULT_OUT, _output, _said_replaced

NAME = "cycle"
HELP = "time the standard pick-and-place cycle optimally: what limits it, drive sizing, tracking"
EXAMPLES = """examples:
  scara cycle                                       # into results/cycle
  scara cycle --payload 1 --at 0.6 0.2 --out results/cycle-1kg
  scara cycle --urdf my_arm.urdf --no-controllers --out results/cycle-my-arm
  scara cycle --path scenarios/fast_cycle_path.toml --no-sizing --out results/cycle-fast

The standard cycle is scenarios/standard_cycle.toml: 25 mm up, 305 mm across, 25 mm down and
back, corners rounded, 2 kg. --path FILE takes a cycle file of that schema or a scenario of
waypoints (its segments, timed anew). Without --out, results/cycle is replaced when it holds
a previous cycle."""

_sweep_points = _whole_number(3, "of gear ratios ")


def add_parser(command: Callable[[str, str, str], argparse.ArgumentParser]) -> None:
    """The command and its options, on the parser that ``command(name, help, examples)`` adds."""
    p = command(NAME, HELP, EXAMPLES)
    p.add_argument("--urdf", default=None, help="the arm (default: the reference SCARA)")
    p.add_argument("--payload", type=_number, default=None,
                   help="payload at the flange [kg] (default: the cycle file's, 2 kg)")  # fmt: skip
    p.add_argument("--path", default="standard",
                   help="'standard' (scenarios/standard_cycle.toml), a cycle file or a "
                   "scenario of waypoints")  # fmt: skip
    p.add_argument("--at", nargs=2, type=_number, metavar=("X", "Y"), default=None,
                   help="centre of the move in the base plane [m] (default: in front of the "
                   "arm at the reach where the elbow is at 90 degrees)")  # fmt: skip
    p.add_argument("--stroke", type=_number, default=None, help="up and down [m] (default 0.025)")
    p.add_argument("--travel", type=_number, default=None, help="across [m] (default 0.305)")
    p.add_argument("--study", default=None,
                   help="study file whose runs the controllers are (default: "
                   "scenarios/fast_cycle.toml, every registered controller)")  # fmt: skip
    p.add_argument("--slowdowns", nargs="+", type=_positive, default=[1.0, 1.1, 1.25, 1.5],
                   help="time factors of the controller runs (1: the optimal timing)")  # fmt: skip
    p.add_argument("--sweep-points", type=_sweep_points, default=9,
                   help="gear reductions per joint from 0.5 to 2 times the URDF's")  # fmt: skip
    p.add_argument("--grid-step", type=_positive, default=1e-3,
                   help="TOPP-RA's grid along the path [m]")  # fmt: skip
    p.add_argument("--no-controllers", action="store_true", help="skip the controller runs")
    p.add_argument("--no-sizing", action="store_true", help="skip the gear sweeps")
    p.add_argument("--out", default=None, help=f"output folder (default: {DEFAULT_OUT['cycle']})")
    p.add_argument("--overwrite", action="store_true", help="replace a previous result")
    p.add_argument("--no-figures", action="store_true", help="skip figures (the report is kept)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the cycle, say its time and what limits it, name its report; the exit status."""
    from scara.apps.cycle.pipeline import CycleOptions, run_cycle

    out, overwrite = _output(args, "cycle")
    opts = CycleOptions(urdf=args.urdf, payload=args.payload, path=args.path,
                        at=None if args.at is None else (args.at[0], args.at[1]),
                        stroke=args.stroke, travel=args.travel, grid_step=args.grid_step,
                        controllers=not args.no_controllers, sizing=not args.no_sizing,
                        sweep_points=args.sweep_points, slowdowns=tuple(args.slowdowns),
                        study=args.study)  # fmt: skip
    log.debug("cycle: %s, out %s", opts, out)
    result = run_cycle(opts, out, overwrite=overwrite, progress=not args.quiet,
                       figures=not args.no_figures)  # fmt: skip
    _said_replaced(args, "cycle", out)
    s = result.summary
    worst = max(s["joints"], key=lambda r: r["peak_torque_fraction"])
    log.info("cycle time %.4g s with %g kg; %s at %.0f %% of its effort limit",
             s["cycle_time_s"], s["payload_kg"], worst["joint"],
             100 * worst["peak_torque_fraction"])  # fmt: skip
    print(f"report: {out}/report.html")
    return 0
