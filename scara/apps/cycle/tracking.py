"""Can the controllers hold the arm on the time-optimal cycle? Each run of the demanding
scenario (``fast_cycle.toml``: every registered controller with its gains, saturation at
the effort limits, hard stops, quantised and noisy encoders, a filtered velocity, one period
of delay), or of a study file, on the cycle at the optimal timing and slowed.

The plant is the cycle's arm with its payload, and so is the controllers' model (an
integrator sets the payload of the cycle he times; ``known_payload=False`` hides it from
the model, as the demanding scenario does). A joint-space controller tracks the
exact joint path of the slowed timing (:mod:`.reference`), an operational-space one its
trajectory.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from scara.apps.cycle.reference import exact_reference
from scara.model.robot import Robot, load_robot
from scara.motion.timing_optimal import OptimalTiming

THRESHOLDS = (1e-4, 1e-3)  # [m] the worst position errors the report asks about


def load_runs(study: str | Path | None, urdf: str | Path | None) -> Any:
    """The study whose runs go on the cycle (default: the demanding scenario), checked."""
    from scara import data as shipped
    from scara.apps.study_config import load_study

    path = shipped.path("scenarios/fast_cycle.toml") if study is None else study
    return load_study(path, urdf=urdf)


def track(robot: Robot, timing: OptimalTiming, slowdowns: tuple[float, ...], dt: float = 1e-3,
          study: Any = None, known_payload: bool = True,
          progress: Callable[[str], None] | None = None) -> tuple[dict[str, Any], dict]:  # fmt: skip
    """Run every run of the study (a file, or what :func:`load_runs` read) at each slowdown;
    ``{"slowdowns", "runs": {name: [row per slowdown]}, "first_to": {threshold: {run,
    slowdown, error} or None}}`` and the SimResults."""
    from scara.motion.simulation import simulate

    cfg = study if hasattr(study, "runs") else load_runs(study, robot.urdf_path)
    model = load_robot(robot.urdf_path, payload=robot.payload if known_payload else 0.0)
    rows: dict[str, list[dict[str, Any]]] = {r.name: [] for r in cfg.runs}
    sims: dict[str, Any] = {}
    for f in slowdowns:
        traj = timing.scaled(f).trajectory(name=f"time_optimal_x{f:g}")
        ref = exact_reference(model, timing.scaled(f), dt=dt)
        for run in cfg.runs:
            cls = run.controller_class()
            ctrl = cls(model.copy(), **run.gains)
            ctrl.expect_sensors(run.sensor_options())  # the gains' checks see the delay
            reference = ref if cls.reference_kind == "joint" else traj
            sim = simulate(robot, ctrl, reference, dt=dt, name=f"{run.name} x{f:g}",
                           plant_options=run.plant_options(),
                           sensors=dataclasses.replace(run.sensor_options()),
                           progress=False)  # fmt: skip
            rows[run.name].append(_row(sim, f))
            sims[f"{run.name}_x{f:g}"] = sim
        if progress is not None:
            progress(f"controllers at {f:g} x the optimal time: {len(cfg.runs)} runs")
    return {"slowdowns": list(slowdowns), "runs": rows, "first_to": first_to(rows)}, sims


def _row(sim: Any, factor: float) -> dict[str, Any]:
    e = np.linalg.norm(sim.error()[:, :3], axis=1)
    cmd = sim.tau if sim.tau_cmd is None else sim.tau_cmd
    saturated = np.any(cmd != sim.tau, axis=1)
    dt = float(np.median(np.diff(sim.t)))
    return {"slowdown": factor, "max_position_error_m": float(e.max()),
            "rms_position_error_m": float(np.sqrt(np.mean(e**2))),
            "saturated_time_s": float(saturated.sum() * dt),
            "saturated_fraction": float(saturated.mean()), "controller": sim.controller}  # fmt: skip


def first_to(rows: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Per threshold: the run that reaches it at the smallest slowdown (the fastest timing
    where its worst position error is within it), ties by the smaller error; or None."""
    out: dict[str, Any] = {}
    for thr in THRESHOLDS:
        best = None
        for name, per in rows.items():
            for r in per:
                if r["max_position_error_m"] <= thr:
                    key = (r["slowdown"], r["max_position_error_m"])
                    if best is None or key < best[0]:
                        best = (key, name)
                    break
        out[f"{thr:g}"] = None if best is None else {"run": best[1], "slowdown": best[0][0],
                                                     "max_position_error_m": best[0][1]}  # fmt: skip
    return out
