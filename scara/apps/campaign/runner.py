"""A Monte-Carlo campaign on Dask: every run of a study on every sampled plant.

A campaign file names a study file (its arm, path and ``[[runs]]``), the samples and the
uncertainty (:class:`scara.campaign.uncertainty.Uncertainty`); :func:`load_campaign` reads
and checks it (the file's keys: :mod:`scara.apps.campaign.config`).

:func:`run_campaign` computes the study's CLIK references once, then sends one small
picklable task per (sample, run) to a Dask cluster: a ``distributed.LocalCluster`` of
processes (one thread each, dashboard on 127.0.0.1) by default, or an existing scheduler.
Results stream back as they finish (``as_completed``): one row each, metrics and status, a
failed run a row (``diverged`` or ``error``), never a crashed campaign. Sample ``i`` draws
from ``SeedSequence([seed, i])``, so the table does not depend on the workers or the order.

The output folder, the resumable batches and the worst runs: :func:`run_campaign`.

This module is the orchestration; its parts are modules beside it: the campaign file
(:mod:`scara.apps.campaign.config`), the tasks and their rows
(:mod:`scara.apps.campaign.tasks`), the cluster (:mod:`scara.apps.campaign.cluster`) and
its workers (:mod:`scara.apps.campaign.workers`), the worst runs
(:mod:`scara.apps.campaign.worst`), the table and its summary
(:mod:`scara.apps.campaign.table`) and the resumable store
(:mod:`scara.apps.campaign.store`). Their public names import from here too, as before.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from scara.apps.campaign.cluster import (  # noqa: F401 (also scara.campaign.runner's names)
    SCHEDULER_TIMEOUT,
    SCHEMES,
    START_TIMEOUT,
    _Cluster,
    _compute,
    check_scheduler,
    schemes,
    start_timeout,
)
from scara.apps.campaign.config import (  # noqa: F401 (also scara.campaign.runner's names)
    MAX_SAMPLES,
    SATURATED_OUT,
    CampaignConfig,
    _check_current_folder,
    _is_whole,
    _whole_arg,
    load_campaign,
)
from scara.apps.campaign.store import (  # noqa: F401 (read_table: scara.campaign.runner's too)
    Partial,
    campaign_key,
    campaign_parts,
    read_table,
    resume_hint,
    write_table,
)
from scara.apps.campaign.table import (  # noqa: F401 (also scara.campaign.runner's names)
    FAILURES,
    PERCENTILES,
    _final_rows,
    _info,
    _provenance,
    columns,
    summarise,
)
from scara.apps.campaign.tasks import (  # noqa: F401 (also scara.campaign.runner's names)
    METRICS,
    SampleTask,
    _write_references,
    metrics_row,
    tasks,
)
from scara.apps.campaign.workers import (  # noqa: F401 (also scara.campaign.runner's names)
    PIN_LOCAL_WORKERS,
    QUIET_WORKERS,
    WORKERS_PER_CORE,
    _unpinned,
    core_plan,
    default_workers,
    max_workers,
    pin_worker,
)
from scara.apps.campaign.worst import _WORST, _collect_worst, _keep_worst  # noqa: F401
from scara.apps.study_config import RunSpec, run_labels
from scara.core.errors import InputError, OutputError
from scara.core.validate import describe


def run_campaign(
    cfg: CampaignConfig,
    out: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    overwrite: bool = False,
    progress: bool = False,
    batch_rows: int | None = None,
    report: bool = True,
) -> list[dict[str, Any]]:
    """Run the campaign on Dask into the folder ``out``; returns its rows sorted by (sample,
    run order).

    ``out`` ends up holding ``runs.parquet``, ``summary.json``, ``worst/<run>.npz`` and (with
    ``report``) ``figures/`` and ``report.md``/``.html``; it replaces a previous result only
    when complete (:mod:`scara.outdir`). Until then rows go in batches to a partial folder
    beside it (:mod:`scara.campaign.store`): an interrupted campaign started again on the
    same ``out`` computes only the missing pairs; ``overwrite`` starts afresh (and allows
    replacing a complete campaign).

    Without ``scheduler`` a LocalCluster of ``workers`` processes (default: the usable cores)
    on 127.0.0.1 runs the tasks and is closed at the end; with one, the workers of that
    cluster must see ``out``'s folder (the CLIK references are there). ``progress``: a tqdm
    bar with the runs done, the failures, the rate and the time left. ``batch_rows``: rows
    per batch file (default: about 1/50 of the campaign, 1 to 64; a batch is also written
    every 10 s). The cluster must start, and an existing scheduler have a worker, within
    :data:`START_TIMEOUT` (120 s; the environment variable ``SCARA_START_TIMEOUT``, in
    seconds, sets another: a cluster manager whose workers wait in a queue).

    Raises:
        InputError: ``cfg`` is not a :func:`load_campaign` result, ``out`` not a path,
            ``workers`` not a whole number in [1, :func:`max_workers`], ``scheduler`` not a
            Dask address (:func:`check_scheduler`), ``batch_rows`` not a whole number >= 1,
            or a flag not True or False, or ``SCARA_START_TIMEOUT`` not a number of seconds;
            all before any cluster starts.
        OutputError: ``out`` refused, the current folder deleted, an interrupted campaign
            of another configuration there (naming what changed), or a file that cannot be
            written (naming it and the cause: "no space left on device").
        ScaraError: the cluster did not start, or the scheduler has no worker, in time.
    """
    from scara.apps import outdir

    check_run_arguments(cfg, out, workers, scheduler, batch_rows,
                        overwrite=overwrite, progress=progress, report=report)  # fmt: skip
    timeout = start_timeout()
    if scheduler is None:  # the local workers' processes start in the current folder
        _check_current_folder("cannot start the local Dask cluster")
    workers = None if workers is None else int(workers)
    parts = campaign_parts(cfg)
    key = campaign_key(cfg, parts)
    labels = _labels(cfg.runs) if report else None  # before the runs: never a crash after them
    with outdir.locked(out) as target:
        start = _open_partial(cfg, out, target, key, parts, overwrite, batch_rows)
        computed = _computed(cfg, start, key, workers, scheduler, timeout, progress)
        with computed as (rows, todo, kept):  # the cluster closes while the outputs are written
            try:
                with outdir.building(out, target, "campaign", start.had_old) as work:
                    finish(cfg, rows, work, todo, report=report, kept=kept, labels=labels)
            except OutputError as exc:  # the rows stay in the partial folder
                raise OutputError(f"{exc}{resume_hint(None)}") from None
        start.partial.remove()
    return rows


class _Start(NamedTuple):
    """Where a campaign starts from (:func:`_open_partial`)."""

    partial: Partial  # its partial folder, new or resumed
    had_old: bool  # ``out`` holds a previous result (or anything) already
    have: set[tuple[int, str]]  # the (sample, run) pairs done
    missing: int  # how many of the campaign's pairs are not


def _open_partial(
    cfg: CampaignConfig,
    out: str | Path,
    target: Path,
    key: str,
    parts: dict[str, tuple[str, str]],
    overwrite: bool,
    batch_rows: int | None,
) -> _Start:
    """The partial folder of the campaign ``key`` beside ``target`` (``out`` resolved), new
    or resumed (logged), with ``batch_rows`` rows per batch (default: about 1/50 of the
    campaign, 1 to 64); without a resume, ``out`` checked as a target
    (:func:`scara.outdir.check_target`)."""
    from scara.apps import outdir

    total = cfg.samples * len(cfg.runs)
    rows_per_batch = int(batch_rows) if batch_rows is not None else min(64, max(1, total // 50))
    partial, resumed = Partial.open(out, target, key, overwrite, rows_per_batch, parts=parts)
    done = partial.rows()
    if not resumed:
        had_old = outdir.check_target(out, target, overwrite)
    else:
        had_old = os.path.lexists(target)
    have = {(int(r["sample"]), str(r["run"])) for r in done}
    n_missing = sum((i, run.name) not in have for i in range(cfg.samples) for run in cfg.runs)
    if resumed:
        logging.getLogger("scara").info(
            "resuming the campaign in %s: %d of %d runs already done",
            out, total - n_missing, total,
        )  # fmt: skip
    return _Start(partial, had_old, have, n_missing)


@contextlib.contextmanager
def _computed(
    cfg: CampaignConfig,
    start: _Start,
    key: str,
    workers: int | None,
    scheduler: str | None,
    timeout: float,
    progress: bool,
) -> Iterator[tuple[list[dict[str, Any]], list[SampleTask], dict[str, Any]]]:
    """The pairs ``start`` misses computed on a :class:`_Cluster` (none started if none is
    missing): yields (the rows sorted, :func:`_final_rows`; every task; the worst runs the
    workers kept, :func:`_collect_worst`) while the cluster closes, closed when the block
    ends whatever happened."""
    partial = start.partial
    kept: dict[str, Any] = {}
    with (
        _Cluster(workers, scheduler, timeout) if start.missing else contextlib.nullcontext()
    ) as cluster:
        # the cluster starts while the samples are drawn and the references computed
        todo = tasks(cfg, partial.folder / "clik")
        missing = [t for t in todo if (t.sample, t.task.run.name) not in start.have]
        if missing:
            _write_references(cfg, partial.folder / "clik")
            client = cluster.client()
            _compute(missing, partial, key, client, progress)
        rows = _final_rows(cfg, partial.rows())
        if missing:
            kept = _collect_worst(client, key, rows, partial.folder / "worst")
            cluster.close_soon()  # while the outputs are written
        yield rows, todo, kept


def _labels(runs: tuple[RunSpec, ...]) -> list[tuple[str, str]]:
    """(name, label) per run for the figures and the report (:func:`run_labels`); where it
    cannot word a run's gains (a list that differs from run to run), the controller's title
    and the run's name."""
    try:
        return run_labels(runs)
    except (TypeError, ValueError):
        titles = [getattr(r.controller_class(), "title", r.controller) for r in runs]
        return [(r.name, f"{title} ({r.name})") for r, title in zip(runs, titles)]


def check_run_arguments(
    cfg: object,
    out: object,
    workers: object = None,
    scheduler: object = None,
    batch_rows: object = None,
    **flags: object,
) -> None:
    """The arguments of :func:`run_campaign` (see there), or :class:`InputError` naming the
    first wrong one."""
    if not isinstance(cfg, CampaignConfig):
        hint = ""
        if isinstance(cfg, str | bytes | os.PathLike):  # a campaign file, not yet read
            try:
                path = repr(os.fsdecode(cfg))
            except Exception:  # an os.PathLike whose __fspath__ fails
                path = "path"
            hint = f"; read the file first: run_campaign(load_campaign({path}), out)"
        raise InputError(
            f"cfg must be a campaign loaded by scara.campaign.runner.load_campaign, got "
            f"{describe(cfg)}{hint}"
        )
    if isinstance(out, bytes) or not isinstance(out, str | os.PathLike):
        raise InputError(f"out must be a folder path (str or pathlib.Path), got {describe(out)}")
    if workers is not None:
        most = max_workers()
        if not _is_whole(workers) or not 1 <= workers <= most:
            raise InputError(
                f"workers must be a whole number in [1, {most}] (local processes: 8, or "
                f"{WORKERS_PER_CORE} per usable core if more), got {describe(workers)}"
            )
    check_scheduler(scheduler)
    if batch_rows is not None:
        _whole_arg(batch_rows, "batch_rows", 1, MAX_SAMPLES)
    for name, flag in flags.items():
        if not isinstance(flag, bool | np.bool_):
            raise InputError(f"{name} must be True or False, got {describe(flag)}")


def finish(
    cfg: CampaignConfig, rows, work: Path, todo, report: bool = True, kept=None, labels=None
) -> dict[str, Any]:
    """Write the complete campaign into ``work``: the table, the summary, the worst sample of
    each run, and (with ``report``) the figures and the report (the runs in words:
    ``labels``, default :func:`_labels`). Returns the summary."""
    from scara.core.io import write_json

    write_table(rows, work / "runs.parquet", columns=columns(cfg, rows))
    info = _info(cfg)
    summary = {"campaign": info, "runs": summarise(cfg, rows), "provenance": _provenance(cfg)}
    write_json(work / "summary.json", summary)
    _keep_worst(todo, rows, work / "worst", kept)
    if report:
        from scara.views.campaign_figures import campaign_figures
        from scara.views.campaign_report import write_report

        labels = _labels(cfg.runs) if labels is None else labels
        figures = campaign_figures(rows, labels, work)
        write_report(work, summary, rows, labels, figures, info=info)
    return summary
