"""``scara cycle``: the standard cycle's time-optimal timing on an arm, what limits it, the
drives' sizing and whether the controllers hold the arm on it.

:func:`cycle` computes everything in memory (:class:`CycleResult`); :func:`run_cycle`
writes it to an output folder, atomically like the study: ``cycle.json``, the time-optimal
trajectory as a run file (``trajectory.npz``: its exact joint path, :mod:`.reference`,
replayable with ``scara replay``), figures and ``report.md``/``report.html``. Every input is
checked, and the timing solved, before the folder is touched: a bad input writes nothing.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scara.apps.cycle import analysis, sizing, tracking
from scara.apps.cycle.config import CycleSpec, cycle_path, load_spec
from scara.core.errors import InputError
from scara.model.robot import Robot, load_robot
from scara.motion.timing_optimal import JointPath, OptimalTiming, time_optimal

log = logging.getLogger("scara")
STANDARD = "standard"


@dataclass(frozen=True)
class CycleOptions:
    """What ``scara cycle`` runs (None: the cycle file's value, or the default).

    Attributes:
        urdf: the arm.  payload: [kg] at the flange.  path: ``"standard"`` (the shipped
            ``standard_cycle.toml``), a cycle file of that schema, or a planner scenario
            file (its segments, timed anew).  at: (x, y) centre of the move [m].
        stroke, travel: [m].  grid_step: TOPP-RA's grid along the path [m].
        controllers: run the registered controllers on the cycle.  sizing: the gear sweeps.
        sweep_points: gear ratios per joint in the sweep.  slowdowns: time factors of the
            controller runs.  dt: the controllers' step [s].
    """

    urdf: str | None = None
    payload: float | None = None
    path: str = STANDARD
    at: tuple[float, float] | None = None
    stroke: float | None = None
    travel: float | None = None
    grid_step: float = 1e-3
    controllers: bool = True
    sizing: bool = True
    sweep_points: int = 9
    slowdowns: tuple[float, ...] = (1.0, 1.1, 1.25, 1.5)
    dt: float = 1e-3
    study: str | None = None


@dataclass
class CycleResult:
    """The cycle computed by :func:`cycle`: the robot, its timing, the summary of
    ``cycle.json`` and the arrays the figures draw."""

    robot: Robot
    timing: OptimalTiming
    summary: dict[str, Any]
    motion: dict[str, np.ndarray]
    reference: Any = None  # the ClikResult on the optimal trajectory
    sweeps: list[dict[str, Any]] = field(default_factory=list)
    runs: dict[str, Any] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)


def _spec_and_primitives(
    o: CycleOptions, robot_for_path: Robot
) -> tuple[CycleSpec | None, list, str]:
    from scara import data as shipped
    from scara.core.io import check_path_argument
    from scara.motion.trajectory.scenario import read_toml

    if o.path == STANDARD:
        file = shipped.path("scenarios/standard_cycle.toml")
    else:
        file = check_path_argument(o.path, "the cycle path")
    keys = read_toml(file, what="cycle or scenario")
    if "waypoints" in keys:  # a planner scenario: its segments, timed anew
        if o.at is not None or o.stroke is not None or o.travel is not None:
            raise InputError("--at, --stroke and --travel apply to a cycle file, not to a "
                             f"scenario of waypoints ({file})")  # fmt: skip
        from scara.motion.trajectory.scenario import load

        traj = load(file)
        return None, traj.primitives, traj.elbow
    spec = load_spec(file).with_options(at=o.at, stroke=o.stroke, travel=o.travel,
                                        payload=o.payload)  # fmt: skip
    return spec, cycle_path(robot_for_path, spec), spec.elbow


def solve(robot: Robot, path: JointPath, grid_step: float) -> OptimalTiming:
    """The time-optimal timing of ``path`` on ``robot`` (an arm of the path's kinematics)."""
    return time_optimal(robot, path, grid_step=grid_step)


def cycle(options: CycleOptions | None = None, progress: bool = False) -> CycleResult:
    """Compute the cycle (see the module docstring).

    Raises:
        ScaraError: a bad option, an arm that is not a SCARA, a path outside the workspace,
            unbounded limits, a payload the arm cannot hold, an infeasible timing.
    """
    o = options or CycleOptions()
    start = time.perf_counter()
    if o.urdf is not None:
        check_scara_urdf(Path(o.urdf))
    probe = load_robot(o.urdf)
    spec, prims, elbow = _spec_and_primitives(o, probe)
    payload = o.payload if o.payload is not None else (spec.payload if spec else 2.0)
    if not (np.isfinite(payload) and payload >= 0.0):
        raise InputError(f"payload must be >= 0 kg, got {payload:g}")
    robot = load_robot(o.urdf, payload=payload)
    runs = tracking.load_runs(o.study, robot.urdf_path) if o.controllers else None  # up front
    path = JointPath(robot, prims, elbow)
    timing = solve(robot, path, o.grid_step)
    t_solve = time.perf_counter() - start
    log.info("cycle: %.4g s on %s with %g kg (timing solved in %.1f s)", timing.duration,
             robot.urdf_path.name, payload, t_solve)  # fmt: skip
    motion = analysis.recomputed(robot, timing)
    summary: dict[str, Any] = {
        "cycle_time_s": timing.duration,
        "payload_kg": payload,
        "urdf": str(robot.urdf_path),
        "cycle": None if spec is None else _spec_record(robot, spec),
        "segments": analysis.segment_table(robot, timing),
        "joints": analysis.joint_table(robot, motion),
        "timing": {"solve_s": t_solve},
    }
    result = CycleResult(robot, timing, summary, motion)
    say = _progress(progress)
    say(f"time-optimal timing: {timing.duration:.4g} s")
    if o.sizing:
        t0 = time.perf_counter()
        result.sweeps = sizing.sweep(robot, timing,
                                     lambda arm: solve(arm, path, o.grid_step).duration,
                                     points=o.sweep_points, progress=say)  # fmt: skip
        summary["gear_sweep"] = {"joints": result.sweeps,
                                 "first_to_change": sizing.first_to_change(result.sweeps,
                                                                           timing.duration)}  # fmt: skip
        summary["timing"]["sizing_s"] = time.perf_counter() - t0
    if o.controllers:
        t0 = time.perf_counter()
        table, result.runs = tracking.track(robot, timing, o.slowdowns, dt=o.dt,
                                            study=runs, progress=say)  # fmt: skip
        summary["controllers"] = table
        summary["timing"]["controllers_s"] = time.perf_counter() - t0
    return result


def check_scara_urdf(path: Path) -> None:
    """Refuse, in one line and before loading it, a URDF whose movable joints are not a
    SCARA's revolute, revolute, prismatic, revolute (the cycle's geometry is a SCARA's)."""
    from scara.core.errors import NotScaraError
    from scara.model.urdf import parse_xml, read_urdf

    root = parse_xml(read_urdf(path), path)
    kinds = [j.get("type") for j in root.iter("joint") if j.get("type") not in ("fixed", None)]
    letters = "".join({"revolute": "R", "continuous": "R", "prismatic": "P"}.get(k, "?")
                      for k in kinds)  # fmt: skip
    if letters != "RRPR":
        raise NotScaraError(
            f"{path}: not a SCARA: its movable joints are {', '.join(kinds) or 'none'}; "
            "scara cycle times an arm of joints revolute, revolute, prismatic, revolute"
        )


def _progress(on: bool):
    def say(text: str) -> None:
        if on:
            log.info("cycle: %s", text)

    return say


def _spec_record(robot: Robot, spec: CycleSpec) -> dict[str, Any]:
    from scara.apps.cycle.config import default_place

    centre, z = default_place(robot, spec)
    return {"stroke_m": spec.stroke, "travel_m": spec.travel,
            "corner_radius_m": spec.corner_radius, "phi_rad": spec.phi, "elbow": spec.elbow,
            "at_m": centre.tolist(), "z_m": z, "at_default": spec.at is None}  # fmt: skip


def run_cycle(options: CycleOptions | None = None, out: str | Path = "results/cycle",
              overwrite: bool = False, progress: bool = False,
              figures: bool = True) -> CycleResult:  # fmt: skip
    """:func:`cycle`, written to ``out`` (replaced atomically with ``overwrite``)."""
    from scara import data as shipped
    from scara.apps import outdir, provenance
    from scara.core.io import write_text

    o = options or CycleOptions()
    result = cycle(o, progress=progress)
    path_file = shipped.path("scenarios/standard_cycle.toml") if o.path == STANDARD else o.path
    with outdir.replacing(out, overwrite=overwrite, kind="cycle") as work:
        result.summary["provenance"] = provenance.collect(result.robot.urdf_path, path_file,
                                                          path_file)  # fmt: skip
        _write_runs(result, work)
        _progress(progress)("figures and report" if figures else "report")
        from scara.views import cycle_report

        if figures:
            result.summary["figures"] = cycle_report.write_figures(result, work)
        cycle_report.write_report(result, work)
        text = json.dumps(result.summary, indent=2, allow_nan=False)
        write_text(work / "cycle.json", text + "\n")
    return result


def _write_runs(result: CycleResult, work: Path) -> None:
    from scara.apps.cycle.reference import exact_reference
    from scara.core.io import write_text
    from scara.motion.trajectory.profile import scenario_text

    ref = exact_reference(result.robot, result.timing)
    result.reference = ref
    ref.save(work / "trajectory.npz")
    path = result.timing.path
    text = scenario_text("time_optimal_cycle", path.primitives, result.timing.profile(),
                         path.elbow, path.orientation_length,
                         comment=f"The time-optimal timing of scara cycle on "
                         f"{result.robot.urdf_path.name} with {result.robot.payload:g} kg: "
                         f"{result.timing.duration:.6g} s.\nA study file names it as its "
                         "study.path; scara.trajectory.load reads it.")  # fmt: skip
    write_text(work / "trajectory.toml", text)
    result.summary["files"] = {"trajectory": "trajectory.npz", "scenario": "trajectory.toml"}
