"""``scara identify``: the arm's dynamic parameters identified from simulated experiments."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from scara.cli.argtypes import _counts, _non_negative, _positive, _whole
from scara.cli.common import log
from scara.cli.output import DEFAULT_OUT, _output, _said_replaced

NAME = "identify"
HELP = (
    "identify the dynamic parameters from simulated experiments: excitation, estimation, validation"
)
EXAMPLES = """examples:
  scara identify                                    # into results/identify
  scara identify --noise-scale 0 --counts 0 --out results/id-clean
  scara identify --urdf robots/scara/scara_coulomb.urdf --payload 5 --out results/id-coulomb

Without --out, results/identify is replaced when it holds a previous identification."""


def add_parser(command: Callable[[str, str, str], argparse.ArgumentParser]) -> None:
    """The command and its options, on the parser that ``command(name, help, examples)`` adds."""
    p = command(NAME, HELP, EXAMPLES)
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
    p.add_argument(
        "--no-figures",
        action="store_true",
        help="skip the figures (the report keeps its tables and text)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the identification, say its condition numbers and payload estimate and name its
    report; the exit status."""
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
    print(f"report: {out}/report.html")  # with --no-figures too: its tables and text
    return 0
