"""The campaign's direct way against an older source tree's, in turn: the runs per second
of each and the ratio (``python benchmarks/run.py --only-campaign --campaign-before TREE``).
TREE is e.g. a git worktree of an older commit: ``git worktree add ../before COMMIT``."""

from __future__ import annotations

import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scara.campaign.runner import load_campaign


def campaign_against(tree: Path, samples: int, rounds: int, direct: str, root: Path) -> None:
    """The direct way (the script ``direct``, run.py's DIRECT: one fresh process, the CLIK
    references, then every (sample, run) in turn) of this tree (``root``) against the same
    in the source tree ``tree`` (each with its own scenarios/campaign.toml and its own
    ``PYTHONPATH``), ``rounds`` pairs in turn (``tree``, this one, ``tree``, ...) so that a
    slow spell of the shared machine falls on both: each round's times and runs per second,
    and the median of the rounds' ratios. The rows' common columns are checked to agree to
    1e-9 relative (the columns of one tree only are named)."""
    tree = tree.resolve()
    if (
        not (tree / "scara" / "campaign" / "runner.py").exists()
        and not (tree / "scara" / "apps" / "campaign" / "runner.py").exists()
    ):
        raise SystemExit(f"--campaign-before: {tree} is not a source tree of scara")
    n_runs = samples * len(
        load_campaign(root / "scenarios" / "campaign.toml", samples=samples).runs
    )
    wall: dict[str, list[float]] = {"before": [], "now": []}
    rows: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "direct.py").write_text(direct)
        for r in range(rounds):
            for way, src in (("before", tree), ("now", root)):
                out = Path(tmp) / f"{way}{r}"
                out.mkdir()
                env = {**os.environ, "PYTHONPATH": str(src)}
                cmd = [sys.executable, str(Path(tmp) / "direct.py"),
                       str(src / "scenarios" / "campaign.toml"), str(samples), str(out)]  # fmt: skip
                t0 = time.perf_counter()
                if subprocess.run(cmd, env=env, stderr=subprocess.DEVNULL).returncode:
                    raise SystemExit(f"the direct way of {src} failed")
                wall[way].append(time.perf_counter() - t0)
                rows[way] = pickle.loads((out / "rows.pkl").read_bytes())
            print(f"round {r + 1}: before {wall['before'][-1]:.1f} s, now {wall['now'][-1]:.1f} s: "
                  f"{wall['before'][-1] / wall['now'][-1]:.2f}x", flush=True)  # fmt: skip
    worst = _largest_difference(rows["before"], rows["now"])
    ratios = [b / a for b, a in zip(wall["before"], wall["now"])]
    print(f"\ncampaign, direct: {samples} samples x {n_runs // samples} seed runs = {n_runs} runs "
          f"of 60 s, each a fresh process; {rounds} rounds in turn")  # fmt: skip
    for way in wall:
        ts = wall[way]
        print(f"  {way:7s} {' '.join(f'{t:.1f}' for t in ts)} s  "
              f"(median {n_runs / statistics.median(ts):.3f} runs/s)")  # fmt: skip
    print(f"  ratio per round {' '.join(f'{x:.2f}' for x in ratios)}: "
          f"median {statistics.median(ratios):.2f}x the runs per second of {tree}")  # fmt: skip
    print(f"  largest relative difference of a metric: {worst:.2g}")
    if worst > 1e-9:
        raise SystemExit("the two trees' rows differ beyond 1e-9 relative")


def _largest_difference(a: list[dict], b: list[dict]) -> float:
    """The largest relative difference between the numbers of the columns two lists of rows
    share (their other values equal); the columns of one of them only are printed."""
    worst = 0.0
    assert len(a) == len(b), "rows"
    only = set()
    for x, y in zip(a, b):
        only |= set(x) ^ set(y)
        for k in set(x) & set(y):
            u, v = x[k], y[k]
            if isinstance(u, float) and isinstance(v, float) and u != v:
                if not (np.isnan(u) and np.isnan(v)):
                    worst = max(worst, abs(u - v) / max(abs(u), abs(v)))
            else:
                assert u == v, k
    if only:
        print(f"  columns of one tree only: {', '.join(sorted(only))}")
    return worst
