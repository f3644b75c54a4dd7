"""What the plant's rotor coupling costs per run: each demanding-cycle run with and without it.

Run: python benchmarks/rotor_coupling.py [--repeats N]

Each run of scenarios/fast_cycle.toml (its plant: Coulomb friction, stiction, saturation,
hard stops, sensors) is timed with ``plant.rotor_coupling`` off and on, back to back in each
repeat (so a slow spell of a shared machine falls on both), after one warm-up; the figures
are medians of the repeats and their ratio. No number here is asserted by the tests.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from scara.study_config import load_study  # noqa: E402

import scara  # noqa: E402
from scara.apps.study_runs import ControlTask  # noqa: E402
from scara.cli import main  # noqa: E402


def main_(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    fast = scara.data_path("scenarios/fast_cycle.toml")
    cfg = load_study(fast)
    with tempfile.TemporaryDirectory() as tmp:  # the CLIK references the runs track
        out = Path(tmp) / "fast"
        assert main(["study", "--scenario", str(fast), "--out", str(out), "--no-figures",
                     "--quiet"]) == 0  # fmt: skip
        urdf = None if cfg.urdf is None else str(cfg.urdf)
        print(f"{'run':28s} {'off [s]':>8s} {'on [s]':>8s} {'on / off':>8s}")
        ratios = []
        for spec in cfg.runs:
            ref = str(out / "clik" / f"{spec.reference}.npz") if spec.reference else None
            twin = dataclasses.replace(spec, plant={**spec.plant, "rotor_coupling": True})
            tasks = [ControlTask(urdf, cfg.path_task(), cfg.dt, s, ref) for s in (spec, twin)]
            for t in tasks:
                t()  # warm-up: compiled and cached
            times: list[list[float]] = [[], []]
            for _ in range(args.repeats):
                for i, t in enumerate(tasks):
                    t0 = time.perf_counter()
                    t()
                    times[i].append(time.perf_counter() - t0)
            off, on = (statistics.median(x) for x in times)
            ratios.append(on / off)
            print(f"{spec.name:28s} {off:8.3f} {on:8.3f} {on / off:8.2f}")
        print(f"median ratio on / off: {statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main_()
