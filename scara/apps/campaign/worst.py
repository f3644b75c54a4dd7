"""Each run's worst sample (the largest RMS position error, the lowest sample on a tie),
saved as a run file without running it again: each worker keeps the worst run it computed
(:func:`_call`, the campaign's task on a worker), the client asks the workers which they
hold (:func:`_collect_worst`) and the one holding the worst of a run writes it, or sends
it; :func:`_keep_worst` puts the files into the result (a resumed campaign runs a worst
sample again there).
"""

from __future__ import annotations

import contextlib
import logging
import os
from pathlib import Path
from typing import Any

from scara.apps.campaign.store import disk_full, write_error
from scara.apps.campaign.tasks import SampleTask, _short
from scara.apps.campaign.workers import _unpinned, default_workers
from scara.core.errors import OutputError

_WORST: dict[tuple[str, str], tuple[float, int, Any]] = {}
"""In each worker: (campaign key, run) -> (RMS error, sample, SimResult) of the worst sample
it ran, so that the client need not run it again (:func:`_keep_worst`)."""


def _call(task: SampleTask, campaign: str = "") -> dict[str, Any]:
    """A worker's task: the row; the run kept if it is this worker's worst of its run (the
    largest RMS error, the lowest sample on a tie, as :func:`_keep_worst` chooses)."""
    row, result = task.evaluate()
    if result is not None:
        slot = (campaign, row["run"])
        old = _WORST.get(slot)
        if old is None or _badness(row) > (old[0], -old[1]):
            _WORST[slot] = (row["rms_position_error_m"], row["sample"], result)
    return row


def _worst_index(key: str) -> dict[str, tuple[float, int]]:
    """In a worker: run -> (RMS error, sample) of the worst runs it keeps for ``key``."""
    return {run: (v[0], v[1]) for (k, run), v in _WORST.items() if k == key}


def _take_worst(key: str, run: str | None = None) -> Any:
    """In a worker: the kept SimResult of ``run`` (removed), or with ``run`` None forget
    every kept run of ``key``."""
    if run is not None:
        return _WORST.pop((key, run))[2]
    for slot in [s for s in _WORST if s[0] == key]:
        del _WORST[slot]
    return None


def _save_kept(key: str, wanted: dict[str, str]) -> tuple[bool, str] | None:
    """In a worker, as a task pinned to it: save the kept run of each ``wanted`` run (run ->
    file path) and forget it. The files are compressed in threads (zlib releases the GIL),
    one per usable core. A file it cannot write is returned, not raised (Dask would log the
    task's traceback): (a full disk?, the one-line error naming the file)."""
    try:
        with _unpinned():
            _save_all([(_WORST[(key, run)][2], path) for run, path in wanted.items()])
    except OSError as exc:
        return disk_full(exc), str(write_error(None, exc, resumable=True))
    for run in wanted:
        del _WORST[(key, run)]
    return None


def _save_all(items: list[tuple[Any, str | Path]]) -> None:
    """Save each (SimResult, path), in up to one thread per usable core; an OSError names
    the file it was writing."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max(1, min(len(items), default_workers()))) as pool:
        for future, path in [(pool.submit(result.save, path), path) for result, path in items]:
            try:
                future.result()
            except OSError as exc:
                exc.filename = str(path) if exc.filename is None else exc.filename
                raise


def _collect_worst(client, key: str, rows: list[dict[str, Any]], folder: Path) -> dict[str, Any]:
    """run -> the worst sample of each run that a worker kept, as a run file in ``folder``
    (a path) that the worker holding it wrote (the workers see the campaign's folder: they
    read its CLIK references), the workers in parallel; a worker that cannot write there
    sends the run itself (a SimResult). The other kept runs are dropped."""
    want = _worst_rows(rows)
    by_worker: dict[str, dict[str, str]] = {}
    for addr, index in client.run(_worst_index, key).items():
        for run, (_, sample) in index.items():
            taken = any(run in w for w in by_worker.values())
            if run in want and want[run]["sample"] == sample and not taken:
                by_worker.setdefault(addr, {})[run] = str(folder / f"{run}.npz")
    futures = {
        addr: client.submit(
            _save_kept, key, runs, workers=[addr], allow_other_workers=False, pure=False
        )  # fmt: skip
        for addr, runs in by_worker.items()
    }
    out: dict[str, Any] = {}
    try:
        for addr, future in futures.items():
            try:
                failed = future.result()
            except Exception as exc:  # the task itself failed
                failed = (False, _short(exc))
            if failed is None:
                out.update({run: Path(path) for run, path in by_worker[addr].items()})
                continue
            if failed[0]:  # a full disk: the client cannot write its own copy either
                raise OutputError(failed[1])
            logging.getLogger("scara").info(  # another folder than the client's: it sends them
                "worker %s could not write the worst runs into %s (%s); it sends them instead",
                addr, folder, failed[1],
            )  # fmt: skip
            for run in by_worker[addr]:
                with contextlib.suppress(Exception):
                    out[run] = client.run(_take_worst, key, run, workers=[addr])[addr]
    finally:
        with contextlib.suppress(Exception):
            client.run(_take_worst, key)
    return out


def _worst_rows(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """run -> its worst row: the largest RMS position error among the rows with metrics, the
    lowest sample on a tie."""
    out: dict[str, dict[str, Any]] = {}
    for r in rows:
        if "rms_position_error_m" in r:
            best = out.get(r["run"])
            if best is None or _badness(r) > _badness(best):
                out[r["run"]] = r
    return out


def _badness(row: dict[str, Any]) -> tuple[float, int]:
    """The order of the worst rows: the RMS position error, then the lower sample."""
    return row["rms_position_error_m"], -row["sample"]


def _keep_worst(todo, rows, folder: Path, kept: dict[str, Any] | None = None) -> None:
    """Save each run's worst sample (:func:`_worst_rows`) as ``folder/<run>.npz``: the run
    file a worker wrote or the run it sent (``kept``: run -> path or SimResult of that
    sample) or, if none did (a resumed campaign), the sample run again here."""
    by_key = {(t.sample, t.task.run.name): t for t in todo}
    folder.mkdir(parents=True, exist_ok=True)
    to_save = []
    for name, worst in _worst_rows(rows).items():
        result = (kept or {}).get(name)
        if isinstance(result, Path):
            os.replace(result, folder / f"{name}.npz")
            continue
        if result is None:
            result = by_key[(worst["sample"], name)].simulate()
        to_save.append((result, folder / f"{name}.npz"))
    _save_all(to_save)
