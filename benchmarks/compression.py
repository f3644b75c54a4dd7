"""The cost of compressing the study's run files: the whole seed study with the run files
deflated at scara.runfile.COMPRESS_LEVEL against stored (level 0), in interleaved rounds on
the same machine; prints the median wall times, their ratio and the output sizes.

    python benchmarks/compression.py [--rounds 3] [--out /tmp/scara-compression]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import time
from pathlib import Path


def size(folder: Path, pattern: str = "**/*.npz") -> int:
    return sum(p.stat().st_size for p in folder.glob(pattern))


def main() -> None:
    from scara.study import run_study

    from scara import runfile

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", default="/tmp/scara-compression")
    args = parser.parse_args()
    level = runfile.COMPRESS_LEVEL
    root = Path(args.out)
    shutil.rmtree(root, ignore_errors=True)
    times: dict[int, list[float]] = {0: [], level: []}
    sizes: dict[int, tuple[int, int]] = {}
    run_study(out=root / "warm", progress=False)  # Numba's cache and the file cache, once
    for r in range(args.rounds):
        for lv in (0, level) if r % 2 == 0 else (level, 0):
            runfile.COMPRESS_LEVEL = lv
            out = root / f"level{lv}-{r}"
            t0 = time.perf_counter()
            run_study(out=out, progress=False)
            times[lv].append(time.perf_counter() - t0)
            sizes[lv] = (size(out), size(out, "**/*"))
            shutil.rmtree(out)
    runfile.COMPRESS_LEVEL = level
    stored, packed = statistics.median(times[0]), statistics.median(times[level])
    print(f"cores: {len(os.sched_getaffinity(0))}, rounds: {args.rounds}")
    print(f"stored (level 0):  median {stored:.1f} s  {times[0]}")
    print(f"deflate level {level}:  median {packed:.1f} s  {times[level]}")
    print(f"ratio {packed / stored:.3f}")
    for lv, (npz, total) in sizes.items():
        print(f"level {lv}: run files {npz / 1e6:.0f} MB, whole output {total / 1e6:.0f} MB")
    shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
