"""A Monte-Carlo campaign on Dask: every run of a study on every sampled plant.

A campaign file names a study file (its arm, path and ``[[runs]]``), the samples and the
uncertainty (:class:`scara.campaign.uncertainty.Uncertainty`)::

    [campaign]
    study = "seed_study.toml"        # relative to this file
    samples = 200
    seed = 0
    runs = ["computed_torque", "pd_gravity"]   # optional: a subset of the study's runs
    [uncertainty]
    mass_scale = { dist = "truncnormal", mean = 1.0, std = 0.1, low = 0.7, high = 1.3 }

:func:`run_campaign` computes the study's CLIK references once, then sends one small
picklable task per (sample, run) to a Dask cluster: a ``distributed.LocalCluster`` of
processes (one thread each, dashboard on 127.0.0.1) by default, or an existing scheduler.
Results stream back as they finish (``as_completed``): one row each, metrics and status, a
failed run a row (``diverged`` or ``error``), never a crashed campaign. Sample ``i`` draws
from ``SeedSequence([seed, i])``, so the table does not depend on the workers or the order.

The output folder, the resumable batches and the worst runs: :func:`run_campaign`.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import numbers
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scara.apps.campaign.store import (
    campaign_key,
    campaign_parts,
    disk_full,
    read_table,  # noqa: F401 (scara.campaign.runner.read_table, as before)
    resume_hint,
    write_error,
    write_table,
    writing,
)
from scara.apps.study_config import RunSpec, StudyConfig, load_study, run_labels
from scara.apps.study_runs import ControlTask
from scara.core.errors import InputError, OutputError, ScaraError, ScenarioError, SimulationError
from scara.core.validate import describe
from scara.model.uncertainty import Uncertainty, perturbed_plant
from scara.motion.trajectory.scenario import read_toml

METRICS = (
    "rms_position_error_m",
    "max_position_error_m",
    "max_orientation_error_rad",
    "peak_torque_fraction",
    "saturated_fraction",
    "torque_squared_integral",
)
PERCENTILES = (5, 50, 95, 99)
MAX_SAMPLES = 1_000_000
SATURATED_OUT = 0.25  # a run whose most saturated joint is at its limit longer is saturated-out


@dataclass(frozen=True)
class CampaignConfig:
    study: StudyConfig
    samples: int
    seed: int
    uncertainty: Uncertainty
    runs: tuple[RunSpec, ...]
    source: Path
    saturated_out: float = SATURATED_OUT


def load_campaign(path: str | Path, samples: int | None = None, seed: int | None = None):
    """Read and check a campaign file (see the module docstring); ``samples`` and ``seed``
    (whole numbers, NumPy's too) override the file's, whose own values are checked all the
    same.

    Raises:
        ScenarioError: a bad key or value in the file (or its study), naming it.
        InputError: ``path`` is not a path, or ``samples`` or ``seed`` is not a whole number
            in its range.
    """
    if isinstance(path, bytes) or not isinstance(path, str | os.PathLike):
        raise InputError(
            f"path must be a campaign file path (str or pathlib.Path), got {describe(path)}"
        )
    try:
        src = Path(path)
    except Exception as exc:  # an os.PathLike whose __fspath__ fails, or is not text
        raise InputError(f"path: {type(path).__name__} is not a usable path: {exc}") from None
    if not src.is_absolute():
        _check_current_folder(f"cannot read the campaign file {src}", ScenarioError)
    if samples is not None:
        samples = _whole_arg(samples, "samples", 1)
    if seed is not None:
        seed = _whole_arg(seed, "seed", 0)
    data = read_toml(src, "campaign")
    unknown = sorted(set(data) - {"campaign", "uncertainty"})
    if unknown:
        raise ScenarioError(f"{src}: unknown key {unknown[0]!r}; allowed: campaign, uncertainty")
    camp = data.get("campaign", {})
    if not isinstance(camp, dict) or "study" not in camp:
        raise ScenarioError(f"{src}: the [campaign] table must name its study file (study = ...)")
    allowed = {"study", "samples", "seed", "runs", "saturated_out"}
    extra = sorted(set(camp) - allowed)
    if extra:
        raise ScenarioError(
            f"{src}: unknown key 'campaign.{extra[0]}'; allowed: {', '.join(sorted(allowed))}"
        )
    if not isinstance(camp["study"], str):
        raise ScenarioError(f"{src}: campaign.study must be a file path (a string)")
    # the file's own values are checked even when the arguments replace them
    n = _whole(camp.get("samples", 100), "samples", src, 1)
    s = _whole(camp.get("seed", 0), "seed", src, 0)
    n, s = samples if samples is not None else n, seed if seed is not None else s
    sat = camp.get("saturated_out", SATURATED_OUT)
    if isinstance(sat, bool) or not isinstance(sat, numbers.Real) or not 0.0 <= sat <= 1.0:
        raise ScenarioError(
            f"{src}: campaign.saturated_out must be a fraction of the run in [0, 1], got {sat!r}"
        )
    study = load_study(src.parent / camp["study"])
    names = camp.get("runs", [r.name for r in study.runs])
    known = {r.name: r for r in study.runs}
    if not isinstance(names, list) or not names or not all(isinstance(x, str) for x in names):
        raise ScenarioError(f"{src}: campaign.runs must be a non-empty list of run names")
    for k, name in enumerate(names):
        if name not in known:
            raise ScenarioError(
                f"{src}: campaign.runs: no run {name!r} in {study.source}; runs: {', '.join(known)}"
            )
        if name in names[:k]:
            raise ScenarioError(
                f"{src}: campaign.runs: run {name!r} is listed twice (at {names.index(name)} "
                f"and {k}); list each run once"
            )
    unc = Uncertainty.from_dict(data.get("uncertainty", {}), study.nv, f"{src}: uncertainty")
    runs = tuple(known[x] for x in names)
    if isinstance(unc.mass_scale, tuple) or unc.payload is not None:
        from scara.model.robot import load_robot

        unc.check_robot(load_robot(study.urdf), max(float(r.payload) for r in runs),
                        f"{src}: uncertainty")  # fmt: skip
    return CampaignConfig(study, n, s, unc, runs, src, float(sat))


def _is_whole(v: Any) -> bool:
    """An integer, Python's or NumPy's (not a bool)."""
    return isinstance(v, numbers.Integral) and not isinstance(v, bool | np.bool_)


def _whole(v: Any, key: str, src: Path, low: int) -> int:
    if not _is_whole(v) or not low <= v <= MAX_SAMPLES:
        raise ScenarioError(
            f"{src}: campaign.{key} must be a whole number in [{low}, {MAX_SAMPLES}], got {v!r}"
        )
    return int(v)


def _whole_arg(v: Any, key: str, low: int, high: int = MAX_SAMPLES) -> int:
    """An argument that must be a whole number in [low, high] (NumPy's integers too)."""
    if not _is_whole(v) or not low <= v <= high:
        raise InputError(f"{key} must be a whole number in [{low}, {high}], got {describe(v)}")
    return int(v)


@dataclass(frozen=True)
class SampleTask:
    """One (sample, run) as a worker receives it: the study's task of the run
    (:class:`scara.study_runs.ControlTask`: the files and the run's entry), the sample and
    its parameters, and the saturated-time fraction above which the run is ``saturated-out``."""

    task: ControlTask
    sample: int
    params: tuple[tuple[str, float], ...]
    saturated_out: float = SATURATED_OUT

    def __call__(self) -> dict[str, Any]:
        return self.evaluate()[0]

    def evaluate(self) -> tuple[dict[str, Any], Any]:
        """(row, SimResult or None): the run's row (its status, message, parameters and
        metrics) and the run itself when it has metrics."""
        row: dict[str, Any] = {
            "sample": self.sample,
            "run": self.task.run.name,
            **dict(self.params),
        }
        try:
            result = self.simulate()
            row.update(metrics_row(result, self.task.run.controller_class()))
        except SimulationError as exc:
            return {**row, "status": "diverged", "message": _short(exc)}, None
        except ScaraError as exc:
            return {**row, "status": "error", "message": _short(exc)}, None
        if row["saturated_fraction"] > self.saturated_out:
            frac = row["saturated_fraction"]
            row.update(status="saturated-out", message=(
                f"run {self.task.run.name!r}: a joint was at its effort limit {frac:.0%} of the "
                f"time (above {self.saturated_out:.0%})"))  # fmt: skip
        else:
            row.update(status="ok", message="")
        return row, result

    def simulate(self):
        """The run on the sampled plant and initial state (a SimResult)."""
        p = dict(self.params)
        nominal = self.task.plant()
        offset = [p.get(f"q0_offset_{k + 1}", 0.0) for k in range(nominal.model.nv)]
        seed = p.get("noise_seed")
        result = self.task.run_on(
            perturbed_plant(nominal, p),
            q0_offset=offset if any(offset) else None,
            noise_seed=None if seed is None else int(seed),
        )
        # the plant as it can be rebuilt (scara.estimates.plant_of): nominal, then the sample
        sample = {k: v for k, v in p.items() if not k.startswith(("q0_offset", "noise_seed"))}
        result.plant = {**result.plant, "payload": float(nominal.payload), "sample": sample}
        return result


def _short(exc: Exception) -> str:
    return " ".join(str(exc).split())[:500]


def metrics_row(result, cls) -> dict[str, float]:
    """A run's metrics as table columns: the six of :data:`METRICS` (the largest over the
    joints for ``peak_torque_fraction`` and ``saturated_fraction``), then every finite
    scalar the run's controller adds (``cls.metrics``), under its own name."""
    m = result.metrics()
    out = {k: float(m[k]) for k in ("rms_position_error_m", "max_position_error_m",
                                     "max_orientation_error_rad", "torque_squared_integral")}  # fmt: skip
    out["peak_torque_fraction"] = float(max(m["peak_torque_fraction_of_limit"]))
    out["saturated_fraction"] = float(max(m["saturated_fraction"]))
    for key, value in cls.metrics(result).items():
        if isinstance(value, int | float) and not isinstance(value, bool) and key not in out:
            if math.isfinite(value):
                out[str(key)] = float(value)
    return out


def tasks(cfg: CampaignConfig, clik_dir: Path) -> list[SampleTask]:
    """Every (sample, run) of the campaign, samples outermost."""
    st = cfg.study
    urdf = None if st.urdf is None else str(st.urdf)
    out = []
    for i in range(cfg.samples):
        params = tuple(cfg.uncertainty.draw(cfg.seed, i).items())
        for run in cfg.runs:
            ref = None if run.reference is None else str(clik_dir / f"{run.reference}.npz")
            task = ControlTask(urdf, str(st.path_file), st.dt, run, ref)
            out.append(SampleTask(task, i, params, cfg.saturated_out))
    return out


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
    from scara.apps.campaign.store import Partial

    check_run_arguments(cfg, out, workers, scheduler, batch_rows,
                        overwrite=overwrite, progress=progress, report=report)  # fmt: skip
    timeout = start_timeout()
    if scheduler is None:  # the local workers' processes start in the current folder
        _check_current_folder("cannot start the local Dask cluster")
    workers = None if workers is None else int(workers)
    total = cfg.samples * len(cfg.runs)
    rows_per_batch = int(batch_rows) if batch_rows is not None else min(64, max(1, total // 50))
    parts = campaign_parts(cfg)
    key = campaign_key(cfg, parts)
    labels = _labels(cfg.runs) if report else None  # before the runs: never a crash after them
    with outdir.locked(out) as target:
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
        kept: dict[str, Any] = {}
        with (
            _Cluster(workers, scheduler, timeout) if n_missing else contextlib.nullcontext()
        ) as cluster:
            # the cluster starts while the samples are drawn and the references computed
            todo = tasks(cfg, partial.folder / "clik")
            missing = [t for t in todo if (t.sample, t.task.run.name) not in have]
            if missing:
                _write_references(cfg, partial.folder / "clik")
                client = cluster.client()
                _compute(missing, partial, key, client, progress)
            rows = _final_rows(cfg, partial.rows())
            if missing:
                kept = _collect_worst(client, key, rows, partial.folder / "worst")
                cluster.close_soon()  # while the outputs are written
            try:
                with outdir.building(out, target, "campaign", had_old) as work:
                    finish(cfg, rows, work, todo, report=report, kept=kept, labels=labels)
            except OutputError as exc:  # the rows stay in the partial folder
                raise OutputError(f"{exc}{resume_hint(None)}") from None
        partial.remove()
    return rows


def _labels(runs: tuple[RunSpec, ...]) -> list[tuple[str, str]]:
    """(name, label) per run for the figures and the report (:func:`run_labels`); where it
    cannot word a run's gains (a list that differs from run to run), the controller's title
    and the run's name."""
    try:
        return run_labels(runs)
    except (TypeError, ValueError):
        titles = [getattr(r.controller_class(), "title", r.controller) for r in runs]
        return [(r.name, f"{title} ({r.name})") for r, title in zip(runs, titles)]


def _check_current_folder(what: str, error: type[ScaraError] = OutputError) -> None:
    """The current folder exists (a relative path needs it, and so does a local worker's
    process, which starts there), or an ``error`` that begins with ``what``."""
    try:
        os.getcwd()
    except FileNotFoundError:
        try:  # Linux names the deleted folder; elsewhere the shell's $PWD may
            name = " " + os.readlink("/proc/self/cwd").removesuffix(" (deleted)")
        except OSError:
            pwd = os.environ.get("PWD", "")
            name = f" {pwd}" if os.path.isabs(pwd) and not os.path.isdir(pwd) else ""
        raise error(
            f"{what}: the current folder{name} no longer exists (it was deleted); change to an "
            "existing folder and run the command again"
        ) from None


def start_timeout() -> float:
    """[s] how long a cluster may take to start, and an existing scheduler to have a
    worker: ``SCARA_START_TIMEOUT`` if set, else :data:`START_TIMEOUT`.

    Raises:
        InputError: ``SCARA_START_TIMEOUT`` is not a number of seconds in (0, 86400].
    """
    text = os.environ.get("SCARA_START_TIMEOUT", "").strip()
    if not text:
        return START_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 < value <= 86400.0:
        raise InputError(
            f"SCARA_START_TIMEOUT must be a number of seconds in (0, 86400], got {text[:40]!r}"
        )
    return value


def _write_references(cfg: CampaignConfig, folder: Path) -> None:
    """The study's CLIK references the runs track, once, for every worker to read."""
    from scara.apps.study_runs import clik_tasks

    needed = {r.reference for r in cfg.runs if r.reference is not None}
    for name, task in clik_tasks(cfg.study).items():
        if name in needed:
            path = folder / f"{name}.npz"
            with writing(path):
                task().save(path)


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


SCHEDULER_TIMEOUT = 20.0  # [s] to connect to an existing scheduler
SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "ucxx")
"""The protocols a remote Dask scheduler may speak (those of distributed's comm backends,
less ``inproc``, which only reaches a scheduler in this process); :func:`schemes` keeps the
ones this installation can connect with."""


def schemes() -> tuple[str, ...]:
    """The protocols of :data:`SCHEMES` whose backend this installation of distributed
    registers and can make a connector of (its ``ucx`` is a stub without distributed-ucxx)."""
    try:
        from distributed.comm.registry import get_backend
    except Exception:  # distributed missing or broken: Client() says so
        return SCHEMES
    usable = []
    for scheme in SCHEMES:
        try:
            get_backend(scheme).get_connector()
        except Exception:  # not registered (ValueError), or a stub
            continue
        usable.append(scheme)
    return tuple(usable) or ("tcp",)


def check_scheduler(address: str | None) -> None:
    """A scheduler address is ``PROTOCOL://HOST:PORT`` (``tcp://10.0.0.5:8786``), PROTOCOL
    one of :func:`schemes` (tcp, tls, ws, wss; ucx with distributed-ucxx).

    Raises:
        InputError: it is not.
    """
    if address is None:
        return
    if not isinstance(address, str):
        raise InputError(
            f"--scheduler must be a Dask scheduler address PROTOCOL://HOST:PORT (a str) such "
            f"as tcp://127.0.0.1:8786, got {describe(address)}"
        )
    proto, _, rest = address.partition("://")
    host, _, port = rest.rpartition(":")
    port_ok = port.isascii() and port.isdigit() and 0 < int(port) < 65536
    host_ok = bool(host) and not any(c.isspace() or c in "/?#@" for c in host)
    if not (proto and host_ok and port_ok):
        raise InputError(
            f"--scheduler must be a Dask scheduler address PROTOCOL://HOST:PORT such as "
            f"tcp://127.0.0.1:8786, got {describe(address)}"
        )
    known = schemes()
    if proto not in known:
        raise InputError(
            f"--scheduler {address!r}: protocol {proto!r} is not one Dask reaches a scheduler "
            f"with here; use {', '.join(known)} (PROTOCOL://HOST:PORT such as "
            "tcp://127.0.0.1:8786)"
        )


QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.worker.memory.monitor-interval": "5s",
    # the Nanny sets MALLOC_TRIM_THRESHOLD_=65536 in its workers: glibc then hands memory back
    # after nearly every free, and a run's short-lived arrays fault their pages in again
    # (measured: 6 times the page faults, a run about 1-5 % slower); None leaves it unset
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}
"""Dask settings of the local workers: a run is a Python loop that holds the GIL, and the
worker's own thread (its statistical profiler every 10 ms, its event-loop tick every 20 ms,
its monitors) takes the GIL from it: with Dask's defaults a run took 16-25 % longer in a
worker's task thread than in its main thread, with these about the same. Without the
Nanny's malloc setting, a run in a worker took 0-3 % longer than in a plain process timed at
the same moment (benchmarks/run.py measures the whole campaign). The dashboard's profile
page stays empty; workers use about 25 MB more memory."""


def default_workers() -> int:
    """The usable cores of this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


WORKERS_PER_CORE = 4
"""Local workers allowed per usable core (:func:`max_workers`): each is a process of its own
(a few hundred MB); beyond a few per core they only compete for the cores and the memory."""


def max_workers() -> int:
    """The most local workers a campaign starts: :data:`WORKERS_PER_CORE` per usable core,
    and at least 8."""
    return max(8, WORKERS_PER_CORE * default_workers())


class _Cluster:
    """A Dask client started in a thread (so that it starts while the references are
    computed): without ``scheduler`` on a new LocalCluster of ``workers`` processes (one
    thread each, 127.0.0.1, :data:`QUIET_WORKERS`), else on that scheduler; its workers
    import the toolkit at once. :meth:`close_soon` closes it in that thread (while the
    outputs are written); leaving the ``with`` block waits for that, and closes whatever is
    still open whatever happened. ``timeout`` [s] (default :data:`START_TIMEOUT`) bounds the
    start, and the wait for an existing scheduler's first worker."""

    def __init__(
        self, workers: int | None, scheduler: str | None, timeout: float | None = None
    ) -> None:
        self.workers, self.scheduler = workers, scheduler
        self.timeout = START_TIMEOUT if timeout is None else float(timeout)
        self.made: list[Any] = []
        self.connected = math.inf  # time.monotonic() when the scheduler answered
        self.started = _in_thread(self._start)
        self.closing: Any = None
        self.hung = False  # the start did not end within the timeout

    def _start(self):
        from distributed import Client, LocalCluster

        plan = None
        if self.scheduler is None:
            import dask

            n = self.workers or default_workers()
            plan = core_plan(n)
            if plan is not None and plan[1]:
                # this thread's cores are inherited by the threads and processes it starts:
                # the cluster's scheduler, the Nanny and the workers (until each is pinned)
                os.sched_setaffinity(0, plan[1])
            with dask.config.set(QUIET_WORKERS):  # the workers take the config they start with
                self.made.append(LocalCluster(n_workers=n, threads_per_worker=1,
                                              processes=True, host="127.0.0.1",
                                              dashboard_address="127.0.0.1:0"))  # fmt: skip
            self.made.append(Client(self.made[0]))
        else:
            try:
                self.made.append(Client(self.scheduler, timeout=SCHEDULER_TIMEOUT))
                self.connected = time.monotonic()
            except OSError as exc:
                raise ScaraError(
                    f"cannot reach the Dask scheduler {self.scheduler}: {exc}; is it running "
                    "(dask scheduler), and is the address right?"
                ) from None
            except Exception as exc:  # a protocol it cannot use, a bad address, ...
                text = " ".join(str(exc).split())[:300]
                raise ScaraError(
                    f"cannot connect to the Dask scheduler --scheduler {self.scheduler}: "
                    f"{type(exc).__name__}: {text}"
                ) from None
        # each worker, also those joining later; the local ones pinned to a core each
        local = self.scheduler is None
        self.made[-1].register_plugin(_PrepareWorker(None if plan is None else plan[0], local))
        return self.made[-1]

    def client(self):
        """The client, once started (its start's error raised here, and a start that takes
        longer than the timeout: a scheduler that takes the connection and never answers),
        and on an existing scheduler once it has a worker (none within the timeout of the
        connection: an error naming the address)."""
        from concurrent.futures import TimeoutError as FutureTimeout

        try:
            client = self.started.result(timeout=self.timeout)
        except FutureTimeout:
            self.hung = True
            where = (
                "the local Dask cluster did not start"
                if self.scheduler is None
                else f"the Dask scheduler {self.scheduler} took the connection but did not answer"
            )
            raise ScaraError(f"{where} within {self.timeout:g} s") from None
        if self.scheduler is not None:
            left = self.timeout - (time.monotonic() - self.connected)
            try:
                client.wait_for_workers(1, timeout=max(left, 0.01))
            except TimeoutError:  # distributed's WorkerStartTimeoutError
                raise ScaraError(
                    f"the Dask scheduler {self.scheduler} has no workers: none joined within "
                    f"{self.timeout:g} s; start some (dask worker {self.scheduler} --nthreads "
                    "1), or set SCARA_START_TIMEOUT [s] to wait longer"
                ) from None
            except Exception as exc:  # the scheduler lost meanwhile
                raise ScaraError(
                    f"lost the Dask scheduler {self.scheduler} while waiting for a worker: "
                    f"{type(exc).__name__}: {_short(exc)[:300]}"
                ) from None
        return client

    def _close(self) -> None:
        while self.made:
            with contextlib.suppress(Exception):
                self.made.pop().close()

    def close_soon(self) -> None:
        started = self.started
        self.closing = _in_thread(lambda: (_wait(started, self.timeout), self._close()))

    def __enter__(self) -> _Cluster:
        return self

    def __exit__(self, *exc: object) -> None:
        # a start or a close under way ends first, within bounds: a start that hangs (a
        # scheduler that never answers) is left to its daemon thread
        _wait(self.started, 0.0 if self.hung else self.timeout)
        if self.closing is not None:
            _wait(self.closing, self.timeout)
        self._close()


START_TIMEOUT = 120.0  # [s] for a cluster to start, a scheduler to answer and have a worker


def _in_thread(fn: Any) -> Any:
    """``fn()`` in a daemon thread, as a Future: unlike a ThreadPoolExecutor's thread, one
    that hangs does not hold up the end of the process."""
    import threading
    from concurrent.futures import Future

    future: Future = Future()

    def run() -> None:
        if future.set_running_or_notify_cancel():
            try:
                future.set_result(fn())
            except BaseException as exc:  # handed to whoever waits for the result
                future.set_exception(exc)

    threading.Thread(target=run, name="scara-cluster", daemon=True).start()
    return future


def _wait(future: Any, timeout: float) -> None:
    """Wait for ``future`` at most ``timeout`` seconds, whatever its outcome."""
    from concurrent.futures import wait

    wait([future], timeout=timeout)


def _prepare_worker() -> None:
    """In each worker as it joins: import what the runs need (the controllers' modules), and
    remove Dask's garbage-collector diagnosis, a Python callback on every collection (the
    runs make many short-lived objects; in one experiment runs were 6-7 % faster without it,
    though the whole campaign's overhead in benchmarks/run.py did not move measurably). Only
    Dask's log lines about long collections are lost."""
    from distributed.gc import disable_gc_diagnosis

    import scara.motion.control  # noqa: F401
    import scara.motion.simulation  # noqa: F401

    disable_gc_diagnosis(force=True)


PIN_LOCAL_WORKERS = True
"""Pin each worker of a local cluster to a core of its own when there are no more workers
than usable cores, and keep the cluster's own threads (scheduler, Nannies) on the cores
left over, if any (:func:`core_plan`); an external cluster's workers are left as they are.

Measured on the 2-core development machine, 6 rounds of 24 runs, 1 worker: unpinned, a run
took a median 10 % longer than in a plain process (5-17 %); with the worker on one core and
the rest on the other, 1 % less (-3 to +7 %). Why is not established: the unpinned worker
moved between the cores only 0-6 times in 8 runs (``nr_migrations``), too few by itself."""


def core_plan(workers: int) -> tuple[tuple[int, ...], set[int]] | None:
    """Where a local cluster of ``workers`` runs: (the core of each worker, the cores left for
    the cluster's own threads; empty: no core to spare, they go anywhere), the workers on the
    last usable cores (the first takes most interrupts); None: not pinned (more workers than
    cores, :data:`PIN_LOCAL_WORKERS` off, or no ``os.sched_getaffinity``)."""
    if not PIN_LOCAL_WORKERS or not hasattr(os, "sched_getaffinity"):
        return None
    cores = sorted(os.sched_getaffinity(0))
    if not 0 < workers <= len(cores):
        return None
    return tuple(cores[::-1][:workers]), set(cores[: len(cores) - workers])


def pin_worker(index: int, cores: tuple[int, ...]) -> int | None:
    """In the local worker ``index`` (its name): pin its threads, and so those it starts
    later, to ``cores[index]`` (:func:`core_plan`); returns that core (None: no such index).
    :func:`_unpinned` lets a thread use every core of the plan again."""
    global _UNPINNED
    if not 0 <= index < len(cores):
        return None
    _UNPINNED = set(os.sched_getaffinity(0)) | set(cores)
    for tid in os.listdir("/proc/self/task"):
        with contextlib.suppress(OSError):  # a thread that just ended
            os.sched_setaffinity(int(tid), {cores[index]})
    return cores[index]


_UNPINNED: set[int] | None = None  # in a pinned worker: the cores of the whole cluster


@contextlib.contextmanager
def _unpinned():
    """In a pinned worker: the calling thread (and the threads it starts) may use every core
    of the cluster inside the block (the campaign's end, when it saves its worst runs in
    threads: the other workers are idle then)."""
    if _UNPINNED is None:
        yield
        return
    mine = os.sched_getaffinity(0)
    os.sched_setaffinity(0, _UNPINNED)
    try:
        yield
    finally:
        os.sched_setaffinity(0, mine)


def _plugin_base() -> type:
    from distributed.diagnostics.plugin import WorkerPlugin

    return WorkerPlugin


class _PrepareWorker(_plugin_base()):  # type: ignore[misc]
    """The worker plugin that runs :func:`_prepare_worker` on each worker; on the workers of
    a local cluster (``local``) it pins each to its core of ``cores`` (:func:`pin_worker`;
    None: not) and keeps their log quiet while they close (:func:`_quiet_while_closing`)."""

    name = "scara-campaign-prepare"

    def __init__(self, cores: tuple[int, ...] | None = None, local: bool = False) -> None:
        self.cores, self.local = cores, local

    def setup(self, worker) -> None:
        _prepare_worker()
        if self.local:
            _ignore_interrupts()
            _quiet_while_closing(worker)
        if self.cores is not None and isinstance(worker.name, int):
            pin_worker(worker.name, self.cores)


def _ignore_interrupts() -> None:
    """A local worker ignores SIGINT from now on: a terminal's Ctrl-C goes to the whole
    process group, the local workers too, and they are the client's to stop (it closes the
    cluster); a worker that took it would print its own KeyboardInterrupt traceback under
    the campaign's one-line message. (While a worker starts, before this, it still would.)"""
    with contextlib.suppress(ValueError):  # not the main thread: not a Nanny's worker
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _quiet_while_closing(worker) -> None:
    """Drop the log records of a local ``worker`` once it closes: a campaign interrupted or
    stopped by an error closes its cluster with runs under way, and each worker then logs the
    runs it cancels and the scheduler it has lost, under the campaign's own one-line message.
    Until then its warnings and errors are printed as Dask prints them."""
    from distributed.core import Status

    closing = {Status.closing, Status.closing_gracefully, Status.closed, Status.failed}

    def open_yet(record: logging.LogRecord) -> bool:
        return worker.status not in closing

    for handler in logging.getLogger("distributed").handlers:
        handler.addFilter(open_yet)


def _compute(missing, partial, key, client, progress) -> None:
    """Run ``missing`` on ``client``'s cluster, a bounded window of tasks in flight (so that
    the client's memory does not grow with the campaign); each row goes to ``partial`` as it
    arrives, and the last ones when all are done."""
    from distributed import as_completed
    from tqdm import tqdm

    bar = tqdm(total=len(missing), desc="campaign", unit="run", disable=not progress,
               leave=False, dynamic_ncols=True)  # fmt: skip
    try:
        pending = iter(missing)
        window = max(64, 4 * sum(client.nthreads().values()))  # tasks in flight at most
        first = [t for _, t in zip(range(window), pending)]
        running = as_completed(client.map(_call, first, campaign=key, pure=False))
        failed = 0
        for future in running:
            row = future.result()
            future.release()
            for task in itertools.islice(pending, 1):  # keep the window full
                running.add(client.submit(_call, task, campaign=key, pure=False))
            partial.add(row)
            _test_hook(partial)
            failed += row["status"] != "ok"
            bar.set_postfix(failures=failed, refresh=False)
            bar.update()
        partial.flush()
    finally:
        bar.close()


def _test_hook(partial) -> None:
    """Tests only: ``SCARA_TEST_KILL_AFTER_BATCHES=k`` kills this process with SIGKILL once
    ``k`` batch files are written."""
    k = os.environ.get("SCARA_TEST_KILL_AFTER_BATCHES")
    if k is not None and partial.count >= int(k):
        os.kill(os.getpid(), signal.SIGKILL)


def _final_rows(cfg: CampaignConfig, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of the campaign's pairs, each once, sorted by (sample, run order)."""
    order = {r.name: k for k, r in enumerate(cfg.runs)}
    rows = [r for r in rows if r["run"] in order and 0 <= r["sample"] < cfg.samples]
    rows.sort(key=lambda r: (r["sample"], order[r["run"]]))
    return rows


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


def _provenance(cfg: CampaignConfig) -> dict[str, Any]:
    """The study's provenance record (:func:`scara.provenance.collect`), the campaign file's
    and the versions of Dask and pyarrow."""
    from importlib.metadata import version

    from scara.apps import provenance
    from scara.model.robot import load_robot

    st = cfg.study
    urdf = load_robot(None if st.urdf is None else st.urdf).urdf_path
    out = provenance.collect(urdf, st.source, st.path_file)
    out["campaign_file"] = provenance.file_record(cfg.source)
    for lib in ("dask", "distributed", "pyarrow"):
        out[lib] = version(lib)
    return out


def _info(cfg: CampaignConfig) -> dict[str, Any]:
    return {
        "samples": cfg.samples,
        "seed": cfg.seed,
        "runs": [r.name for r in cfg.runs],
        "parameters": list(cfg.uncertainty.draw(cfg.seed, 0)),
        "saturated_out": cfg.saturated_out,
        "config": str(cfg.source),
    }


def columns(cfg: CampaignConfig, rows: list[dict[str, Any]]) -> list[str]:
    """The table's columns in a fixed order: sample, run, status, message, the sampled
    parameters, the metrics, then the controllers' own metrics sorted by name."""
    first = ["sample", "run", "status", "message", *cfg.uncertainty.draw(cfg.seed, 0), *METRICS]
    rest = sorted({k for r in rows for k in r} - set(first))
    return first + rest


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


FAILURES = ("diverged", "saturated-out", "error")


def summarise(cfg: CampaignConfig, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per run: samples, failures by class (:data:`FAILURES`), and the 5/50/95/99 percentiles
    and the worst case (largest) of each metric over the rows that have it: the ``ok`` and
    the ``saturated-out`` ones (a diverged or failed run has no metrics)."""
    out: dict[str, Any] = {}
    for run in cfg.runs:
        mine = [r for r in rows if r["run"] == run.name]
        entry: dict[str, Any] = {
            "samples": len(mine),
            "ok": sum(r["status"] == "ok" for r in mine),
            "failures": {s: sum(r["status"] == s for r in mine) for s in FAILURES},
        }
        for key in METRICS:
            values = np.array([r[key] for r in mine if r.get(key) is not None])
            values = values[np.isfinite(values)]
            if values.size:
                pct = np.percentile(values, PERCENTILES)
                entry[key] = {f"p{p}": float(v) for p, v in zip(PERCENTILES, pct)}
                entry[key]["worst"] = float(values.max())
        out[run.name] = entry
    return out
