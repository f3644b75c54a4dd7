"""The campaign's tasks: one (sample, run) as a worker receives it (:class:`SampleTask`),
and the row it returns: the sample, the run, its status and message, the sampled
parameters and the metrics (:func:`metrics_row`).

A task is small and picklable: the study's task of the run
(:class:`scara.study_runs.ControlTask`), the sample's index and parameters. The CLIK
references the runs track are computed once (:func:`_write_references`) into a folder every
worker reads. A run that fails is a row (``diverged`` or ``error``), never an exception.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scara.apps.campaign.config import SATURATED_OUT, CampaignConfig
from scara.apps.campaign.store import writing
from scara.apps.study_runs import ControlTask
from scara.core.errors import ScaraError, SimulationError
from scara.model.uncertainty import perturbed_plant

METRICS = (
    "rms_position_error_m",
    "max_position_error_m",
    "max_orientation_error_rad",
    "settled_max_position_error_m",
    "settled_max_orientation_error_rad",
    "peak_torque_fraction",
    "saturated_fraction",
    "normalized_effort_s",
)
#: the ``settled_`` maxima leave out this fraction of the run: the initial transient, where the
#: sampled initial offset (``q0_offset``) alone decides the error
TRANSIENT_FRACTION = 0.1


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
    """A run's metrics as table columns: those of :data:`METRICS` (the largest over the
    joints for ``peak_torque_fraction`` and ``saturated_fraction``; the ``settled_`` maxima
    after the first :data:`TRANSIENT_FRACTION` of the run), then every finite scalar the
    run's controller adds (``cls.metrics``), under its own name."""
    m = result.metrics()
    out = {k: float(m[k]) for k in ("rms_position_error_m", "max_position_error_m",
                                     "max_orientation_error_rad")}  # fmt: skip
    out.update(settled_maxima(result))
    effort = m.get("normalized_effort_s")
    out["normalized_effort_s"] = math.nan if effort is None else float(effort)
    out["peak_torque_fraction"] = float(max(m["peak_torque_fraction_of_limit"]))
    out["saturated_fraction"] = float(max(m["saturated_fraction"]))
    for key, value in cls.metrics(result).items():
        if isinstance(value, int | float) and not isinstance(value, bool) and key not in out:
            if math.isfinite(value):
                out[str(key)] = float(value)
    return out


def settled_maxima(result, fraction: float = TRANSIENT_FRACTION) -> dict[str, float]:
    """The largest position [m] and orientation [rad] errors of ``result`` after the first
    ``fraction`` of its span (the initial transient left out)."""
    import numpy as np

    t = np.asarray(result.t, dtype=float)
    late = t >= t[0] + fraction * (t[-1] - t[0])
    e = result.error()[late]
    return {
        "settled_max_position_error_m": float(np.linalg.norm(e[:, :3], axis=1).max()),
        "settled_max_orientation_error_rad": float(np.abs(e[:, 3]).max()),
    }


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


def _write_references(cfg: CampaignConfig, folder: Path) -> None:
    """The study's CLIK references the runs track, once, for every worker to read."""
    from scara.apps.study_runs import clik_tasks

    needed = {r.reference for r in cfg.runs if r.reference is not None}
    for name, task in clik_tasks(cfg.study).items():
        if name in needed:
            path = folder / f"{name}.npz"
            with writing(path):
                task().save(path)
