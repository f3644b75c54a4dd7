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

Not yet here (issue 15): resuming an interrupted campaign, the initial-state offsets and
per-sample sensor seeds, figures and report, the worst sample's run file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scara.campaign.uncertainty import Uncertainty, perturbed_plant
from scara.errors import ScaraError, ScenarioError, SimulationError
from scara.study_config import RunSpec, StudyConfig, load_study
from scara.study_runs import ControlTask
from scara.trajectory.scenario import read_toml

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


@dataclass(frozen=True)
class CampaignConfig:
    study: StudyConfig
    samples: int
    seed: int
    uncertainty: Uncertainty
    runs: tuple[RunSpec, ...]
    source: Path


def load_campaign(path: str | Path, samples: int | None = None, seed: int | None = None):
    """Read and check a campaign file (see the module docstring); ``samples`` and ``seed``
    override the file's.

    Raises:
        ScenarioError: a bad key or value, naming it.
    """
    src = Path(path)
    data = read_toml(src, "campaign")
    unknown = sorted(set(data) - {"campaign", "uncertainty"})
    if unknown:
        raise ScenarioError(f"{src}: unknown key {unknown[0]!r}; allowed: campaign, uncertainty")
    camp = data.get("campaign", {})
    if not isinstance(camp, dict) or "study" not in camp:
        raise ScenarioError(f"{src}: the [campaign] table must name its study file (study = ...)")
    allowed = {"study", "samples", "seed", "runs"}
    extra = sorted(set(camp) - allowed)
    if extra:
        raise ScenarioError(
            f"{src}: unknown key 'campaign.{extra[0]}'; allowed: {', '.join(sorted(allowed))}"
        )
    if not isinstance(camp["study"], str):
        raise ScenarioError(f"{src}: campaign.study must be a file path (a string)")
    study = load_study(src.parent / camp["study"])
    n = _whole(samples if samples is not None else camp.get("samples", 100), "samples", src, 1)
    s = _whole(seed if seed is not None else camp.get("seed", 0), "seed", src, 0)
    names = camp.get("runs", [r.name for r in study.runs])
    known = {r.name: r for r in study.runs}
    if not isinstance(names, list) or not names or not all(isinstance(x, str) for x in names):
        raise ScenarioError(f"{src}: campaign.runs must be a non-empty list of run names")
    for name in names:
        if name not in known:
            raise ScenarioError(
                f"{src}: campaign.runs: no run {name!r} in {study.source}; runs: {', '.join(known)}"
            )
    unc = Uncertainty.from_dict(data.get("uncertainty", {}), study.nv)
    return CampaignConfig(study, n, s, unc, tuple(known[x] for x in names), src)


def _whole(v: Any, key: str, src: Path, low: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= MAX_SAMPLES:
        raise ScenarioError(
            f"{src}: campaign.{key} must be a whole number in [{low}, {MAX_SAMPLES}], got {v!r}"
        )
    return int(v)


@dataclass(frozen=True)
class SampleTask:
    """One (sample, run) as a worker receives it: the study's task of the run
    (:class:`scara.study_runs.ControlTask`: the files and the run's entry) and the sample."""

    task: ControlTask
    sample: int
    params: tuple[tuple[str, float], ...]

    def __call__(self) -> dict[str, Any]:
        row: dict[str, Any] = {
            "sample": self.sample,
            "run": self.task.run.name,
            **dict(self.params),
        }
        try:
            result = self.simulate()
        except SimulationError as exc:
            return {**row, "status": "diverged", "message": str(exc)[:500]}
        except ScaraError as exc:
            return {**row, "status": "error", "message": str(exc)[:500]}
        m = result.metrics()
        row.update(status="ok", message="")
        for key in ("rms_position_error_m", "max_position_error_m", "max_orientation_error_rad",
                    "torque_squared_integral"):  # fmt: skip
            row[key] = m[key]
        row["peak_torque_fraction"] = max(m["peak_torque_fraction_of_limit"])
        row["saturated_fraction"] = max(m["saturated_fraction"])
        return row

    def simulate(self):
        """The run on the sampled plant (a SimResult)."""
        return self.task.run_on(perturbed_plant(self.task.plant(), dict(self.params)))


def tasks(cfg: CampaignConfig, clik_dir: Path) -> list[SampleTask]:
    """Every (sample, run) of the campaign, samples outermost."""
    st = cfg.study
    urdf = None if st.urdf is None else str(st.urdf)
    out = []
    for i in range(cfg.samples):
        params = tuple(cfg.uncertainty.draw(cfg.seed, i).items())
        for run in cfg.runs:
            ref = None if run.reference is None else str(clik_dir / f"{run.reference}.npz")
            out.append(SampleTask(ControlTask(urdf, str(st.path_file), st.dt, run, ref), i, params))
    return out


def run_campaign(
    cfg: CampaignConfig,
    work: Path,
    workers: int = 2,
    scheduler: str | None = None,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """Run the campaign on Dask; returns its rows sorted by (sample, run order).

    The CLIK references go to ``work/clik`` first (a shared folder: on an external cluster
    the workers must see it). Without ``scheduler`` a LocalCluster of ``workers`` processes
    on 127.0.0.1 runs the tasks and is closed at the end. ``progress``: a tqdm bar with the
    runs done, the failures, the rate and the time left. The worst sample of each run (the
    largest RMS position error among its ``ok`` rows) is run again here and kept as
    ``work/worst/<run>.npz``, a normal run file (``scara replay`` shows it).
    """
    from distributed import Client, LocalCluster, as_completed

    from scara.study_runs import clik_tasks

    needed = {r.reference for r in cfg.runs if r.reference is not None}
    clik_dir = work / "clik"
    for name, task in clik_tasks(cfg.study).items():
        if name in needed:
            task().save(clik_dir / f"{name}.npz")
    todo = tasks(cfg, clik_dir)
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address="127.0.0.1:0")  # fmt: skip
        client = Client(cluster)
    else:
        cluster, client = None, Client(scheduler)
    rows = []
    from tqdm import tqdm

    bar = tqdm(total=len(todo), desc="campaign", unit="run", disable=not progress, leave=False)
    try:
        futures = client.map(_call, todo, pure=False)
        failed = 0
        for future in as_completed(futures):
            rows.append(future.result())
            future.release()
            failed += rows[-1]["status"] != "ok"
            bar.set_postfix(failures=failed, refresh=False)
            bar.update()
    finally:
        bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    order = {r.name: k for k, r in enumerate(cfg.runs)}
    rows.sort(key=lambda r: (r["sample"], order[r["run"]]))
    _keep_worst(todo, rows, work / "worst")
    return rows


def _keep_worst(todo: list[SampleTask], rows: list[dict[str, Any]], folder: Path) -> None:
    """Run each run's worst sample again in this process and save its run file."""
    by_key = {(t.sample, t.task.run.name): t for t in todo}
    for name in dict.fromkeys(r["run"] for r in rows):
        ok = [r for r in rows if r["run"] == name and r["status"] == "ok"]
        if ok:
            worst = max(ok, key=lambda r: r["rms_position_error_m"])
            by_key[(worst["sample"], name)].simulate().save(folder / f"{name}.npz")


def _call(task: SampleTask) -> dict[str, Any]:
    return task()


def summarise(cfg: CampaignConfig, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per run: samples, failures by class, and the 5/50/95/99 percentiles and the worst case
    of each metric over its ``ok`` rows."""
    out: dict[str, Any] = {}
    for run in cfg.runs:
        mine = [r for r in rows if r["run"] == run.name]
        ok = [r for r in mine if r["status"] == "ok"]
        entry: dict[str, Any] = {
            "samples": len(mine),
            "failures": {s: sum(r["status"] == s for r in mine) for s in ("diverged", "error")},
        }
        for key in METRICS:
            values = np.array([r[key] for r in ok if math.isfinite(r[key])])
            if values.size:
                pct = np.percentile(values, PERCENTILES)
                entry[key] = {f"p{p}": float(v) for p, v in zip(PERCENTILES, pct)}
                entry[key]["worst"] = float(values.max())
        out[run.name] = entry
    return out


def write_table(rows: list[dict[str, Any]], path: Path) -> None:
    """The rows as a Parquet table (pyarrow), written atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from scara.io import atomic_path

    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    table = pa.Table.from_pylist([{k: r.get(k) for k in keys} for r in rows])
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
