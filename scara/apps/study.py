"""The whole seed study in one call: kinematics, trajectory, CLIK, dynamics, control, report.

The output folder is built beside its final place and swapped in only when every file is
written (see :mod:`scara.outdir`): a crash or a kill leaves the complete old or the complete
new study, never a mix, and a folder that holds anything but a previous result is refused.
"""

from __future__ import annotations

import os
import re
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from scara.apps import outdir, provenance, study_runs
from scara.apps.study_config import StudyConfig, load_study_and_model
from scara.core import kernels as _kernels
from scara.core.errors import NotScaraError, ScaraError
from scara.core.io import write_json
from scara.core.numbers import plural
from scara.core.validate import as_int, describe
from scara.model import dynamics
from scara.model import kinematics as kin
from scara.model.robot import load_robot
from scara.motion.reversals import torque_reversals
from scara.motion.simulation import SimResult
from scara.views import plots

SAVE_THREADS = 2  # run files compressed at once (zlib releases the GIL)


class Progress:
    """One line per section on stderr: ``[3/8] CLIK second_order ... 2.1 s``."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled, self.i = total, enabled, 0
        self.t0 = time.perf_counter()

    def __call__(self, label: str) -> None:
        self.i += 1
        if self.enabled:
            print(
                f"[{self.i}/{self.total}] {label}  (t = {time.perf_counter() - self.t0:.1f} s)",
                file=sys.stderr,
                flush=True,
            )


def run_study(
    scenario: str | Path | None = None,
    out: str | Path = "results/seed-study",
    figures: bool = True,
    overwrite: bool = False,
    progress: bool = True,
    jobs: int | None = None,
    urdf: str | Path | None = None,
) -> dict[str, Any]:
    """Run every section of the study and write its files under ``out``; returns the summary.

    ``jobs`` worker processes share the independent runs (default: the usable cores); the
    results do not depend on it. ``urdf`` overrides the study file's arm.
    """
    from scara.core.errors import InputError, OutputError

    if isinstance(out, bytes) or not isinstance(out, str | os.PathLike):
        raise OutputError(f"out must be a folder path (str or os.PathLike), got {describe(out)}")
    for name, flag in (("figures", figures), ("overwrite", overwrite), ("progress", progress)):
        if not isinstance(flag, bool | np.bool_):  # "no" would be true, and overwrite
            raise InputError(f"{name} must be True or False, got {describe(flag)}")
    for name, path in (("scenario", scenario), ("urdf", urdf)):
        if path is not None and (
            isinstance(path, bytes) or not isinstance(path, str | os.PathLike)
        ):
            raise InputError(
                f"{name} must be a file path (str or os.PathLike) or None, got {describe(path)}"
            )
    cores = study_runs.default_jobs()
    requested = None if jobs is None else as_int(jobs, "jobs", minimum=1)
    jobs = cores if requested is None else min(requested, cores)
    # every value checked before any work or output, on the model the study then uses
    cfg, model = load_study_and_model(scenario, jobs=jobs, urdf=urdf)
    target = outdir.resolve_target(out)
    for what, used in (("scenario", cfg.source), ("path", cfg.path_file), ("URDF", cfg.urdf)):
        if used is not None and target in Path(os.path.realpath(used)).parents:
            raise OutputError(
                f"the study's {what} {used} is inside the output folder {out}, which the study "
                "replaces; move it out or choose another --out"
            )
    with outdir.replacing(out, overwrite=overwrite, kind="study") as work:
        if progress and requested is not None and requested > cores:
            print(
                f"      --jobs {requested}: only {plural(cores, 'usable core')}, using {cores}",
                file=sys.stderr,
            )
        with plots.run_order([r.name for r in cfg.runs]):  # a run's colour in every figure
            summary = _run(cfg, work, figures, progress, jobs, model)
    return summary


def _run(
    cfg: StudyConfig, out: Path, figures: bool, show: bool, jobs: int, model=None
) -> dict[str, Any]:
    """The study's stages in order, each writing its part of the summary (and, with
    ``figures``, its figures); then the replays, the report and ``summary.json``. ``model``:
    the controllers' model the study was checked on (default: loaded from ``cfg.urdf``)."""
    step = Progress(8 if figures else 6, show)
    model = load_robot(cfg.urdf) if model is None else model
    plant = load_robot(cfg.urdf, payload=cfg.payload)
    fig_dir = out / "figures" if figures else None
    if figures:  # Matplotlib and the style sheet, before the workers fork (once, not per worker)
        plots.style_params()
    summary: dict[str, Any] = {
        "study": {
            "name": cfg.name,
            "scenario": str(cfg.source),
            "path": str(cfg.path_file),
            "dt": cfg.dt,
            "payload_kg": cfg.payload,
        }
    }
    summary["provenance"] = provenance.collect(
        model.urdf_path, cfg.source, cfg.path_file, cfg.sha256
    )
    step("kinematics and manipulability ellipsoids")
    summary["kinematics"] = _kinematics(model, cfg)
    if fig_dir is not None:
        plots.save_ellipsoid_figures(model, cfg.ellipsoid_th2_deg, fig_dir)
        plots.save_manipulability_figure(model, fig_dir)
    step("trajectory")
    summary["trajectory"] = _trajectory_stage(cfg, model, fig_dir)
    names = ", ".join(n.replace("_", " ") for n in cfg.clik)
    step(f"CLIK: {names} ({_processes(jobs, len(cfg.clik))})")
    runs = _clik_stage(cfg, out, fig_dir, show, jobs)
    summary["clik"] = {k: {**r.metrics(), "gains": r.gains} for k, r in runs.items()}
    step("dynamic model")
    summary["dynamics"] = _dynamics(model, plant, runs[cfg.reference_scheme].q[0])
    ctrl_runs, captions = _control_stage(cfg, out, fig_dir, summary, model, step, show, jobs)
    if fig_dir is not None:
        step("Meshcat replays")
        from scara.views.replay import write_replays

        write_replays({n: out / "control" / f"{n}.npz" for n in ctrl_runs}, out / "replay", model)
    step("report")  # also without figures: its tables and text
    from scara.views.report import write_report

    write_report(summary, out, cfg, captions, model, figures)
    write_json(out / "summary.json", summary)
    return summary


def _processes(jobs: int, tasks: int) -> str:
    """The processes a stage of ``tasks`` runs uses (:func:`scara.apps.study_runs.run_all`:
    this one alone for a single run), in words: ``1 process``, ``2 processes``."""
    used = 1 if jobs <= 1 or tasks <= 1 else min(jobs, tasks)
    return plural(used, "process", "processes")


def _trajectory_stage(cfg: StudyConfig, model, fig_dir: Path | None) -> dict[str, Any]:
    """The path's summary (duration, segments, speeds, distance to the singularities) and,
    with ``fig_dir``, its two figures."""
    traj = cfg.path_trajectory()  # as read with the study file
    feas = traj.check_feasible(model)
    s = traj.sample(np.arange(0.0, traj.duration + cfg.dt / 2, cfg.dt))
    if fig_dir is not None:
        plots.save(plots.trajectory_3d_figure(traj), fig_dir / "trajectory_3d.png")
        plots.save(plots.trajectory_time_figure(traj), fig_dir / "trajectory_time.png")
    return {
        "duration_s": traj.duration,
        "waypoints": len(traj.waypoints),
        "segments": len(traj.primitives),
        "blended_waypoints": [k + 1 for k in traj.blended],
        "max_speed_m_s": float(np.linalg.norm(s.xdot[:, :3], axis=1).max()),
        "max_phi_rate_rad_s": float(np.abs(s.xdot[:, 3]).max()),
        "min_singularity_distance": feas.min_singularity_distance,
        "min_abs_sin_th2": feas.min_abs_sin_th2,
    }


def _clik_stage(cfg: StudyConfig, out: Path, fig_dir: Path | None, show: bool, jobs: int):
    """The CLIK runs on ``jobs`` processes, their run files written (the controllers read
    them) and, with ``fig_dir``, their figures."""
    if show and not _kernels.cached():
        note = "compiling the hot loops once (Numba; about 20 s, cached for later runs)"
        print(f"      {note}", file=sys.stderr, flush=True)
    runs = study_runs.run_all(study_runs.clik_tasks(cfg), jobs, progress=show, desc="CLIK")
    with ThreadPoolExecutor(SAVE_THREADS) as saver:  # the controllers read them: wait here
        done = [saver.submit(r.save, out / "clik" / f"{k}.npz") for k, r in runs.items()]
    for f in done:
        f.result()
    if fig_dir is not None:
        plots.save(plots.clik_error_figure(runs), fig_dir / "clik_errors.png")
        pair = {k: runs[k] for k in ("inverse", "pseudoinverse", "pseudoinverse_joint_range")
                if k in runs}  # fmt: skip
        plots.save(plots.clik_manipulability_figure(pair), fig_dir / "clik_manipulability.png")
    return runs


def _control_stage(cfg, out, fig_dir, summary, model, step, show, jobs):
    """The controller runs (and, with figures, their sweeps) on ``jobs`` processes: their run
    files, metrics, the comparison and, with ``fig_dir``, every controller's figures;
    returns (runs by name, captions by controller for the report)."""
    figures = fig_dir is not None
    names = ", ".join(r.name for r in cfg.runs)
    sweeps = [f"{r.name} for each {r.sweep[0]}" for r in cfg.runs if r.sweep and figures]
    if cfg.rotor_coupling_row:
        sweeps.append("each run with the rotors' coupling in the plant")
    if cfg.seed_gain_runs():
        sweeps.append("each run the seed study has with the seed's gains")
    tasks = study_runs.control_tasks(cfg, sweep=figures, clik_dir=out / "clik")
    step(
        f"control: {plural(len(cfg.runs), 'run')} ({names}){'; sweeps: ' if sweeps else ''}"
        f"{', '.join(sweeps)} ({_processes(jobs, len(tasks))})"
    )
    results = study_runs.run_all(tasks, jobs, progress=show, desc="control runs")
    ctrl_runs: dict[str, SimResult] = {r.name: results[r.name] for r in cfg.runs}
    summary["control"] = {}
    captions: dict[str, list[tuple[str, str]]] = {}
    # the run files are compressed while the figures are drawn (zlib releases the GIL)
    with ThreadPoolExecutor(SAVE_THREADS) as saver:  # waits for every write, also on error
        saved = [saver.submit(r.save, out / "control" / f"{n}.npz") for n, r in ctrl_runs.items()]
        for spec in cfg.runs:
            run = ctrl_runs[spec.name]
            summary["control"][spec.name] = {
                **control_metrics(run, spec.controller_class()),
                "controller": spec.controller,
                "gains": run.gains,
            }

        if cfg.rotor_coupling_row:
            summary["rotor_coupling"] = coupling_row(cfg, summary["control"], results, model)
        if cfg.seed_gains_row:
            summary["seed_gains"] = seed_gains_row(cfg, summary["control"], results)
        from scara.views import comparison

        table = comparison.rows(summary["control"])
        summary["comparison"] = {"runs": table, "best": comparison.best(table)}
        if figures:
            step("figures")
            captions = _sweeps_and_figures(cfg, results, ctrl_runs, summary, model, fig_dir)
    for f in saved:
        f.result()  # a failed write raises here
    return ctrl_runs, captions


def _sweeps_and_figures(cfg, results, ctrl_runs, summary, model, fig_dir: Path):
    """The sweeps' entries of the summary, every controller's figures and the comparison's."""
    from scara.views import comparison

    sweeps = {s.name: _sweep(s, results, ctrl_runs) for s in cfg.runs if s.sweep}
    for name, sweep in sweeps.items():
        spec = next(s for s in cfg.runs if s.name == name)
        cls, (key, values) = spec.controller_class(), spec.sweep
        summary[spec.sweep_id] = {
            label: {**_scalar_gains(spec.gains), key: float(v), **control_metrics(r, cls)}
            for (label, r), v in zip(sweep.items(), values)
        }
    captions = _control_figures(cfg, ctrl_runs, sweeps, model, fig_dir)
    plots.save(comparison.error_figure(ctrl_runs), fig_dir / "comparison_errors.png")
    plots.save(comparison.bar_figure(summary["control"]), fig_dir / "comparison_bars.png")
    return captions


#: the errors the rotor-coupling row compares
COUPLING_METRICS = ("rms_position_error_m", "max_position_error_m", "max_orientation_error_rad")


def coupling_row(cfg: StudyConfig, control: dict, results: dict, model) -> dict[str, Any]:
    """The summary's ``rotor_coupling``: the coupling matrix B_c the plant added
    (:func:`scara.model.rotors.coupling_matrix`) and, per run, its errors without (``off``,
    the run itself) and with the rotors' coupling in the plant (``on``)."""
    from scara.model.rotors import coupling_matrix

    runs = {}
    for name, twin in cfg.coupling_runs().items():
        on = results[twin.name].metrics()
        runs[name] = {"off": {k: control[name][k] for k in COUPLING_METRICS},
                      "on": {k: on[k] for k in COUPLING_METRICS}}  # fmt: skip
    return {"coupling_matrix": coupling_matrix(model).tolist(), "runs": runs}


#: what the seed-gains row compares (per joint: the table shows the largest and its joint)
SEED_GAIN_METRICS = ("rms_position_error_m", "max_position_error_m",
                     "torque_sign_changes_per_s", "time_at_limit_fraction")  # fmt: skip


def seed_gains_row(cfg: StudyConfig, control: dict, results: dict) -> dict[str, Any]:
    """The summary's ``seed_gains``: per run, its metrics with the common tuning (``common``,
    the run itself) and with the seed study's gains on the same plant, sensors and path
    (``seed``, None for a run the seed study does not have or whose seed gains were refused
    here: ``refused`` gives the reason), and those gains (``seed_gains``)."""
    twins = cfg.seed_gain_runs()
    runs = {}
    for spec in cfg.runs:
        seed = None
        if spec.name in twins:
            m = control_metrics(results[twins[spec.name].name], spec.controller_class())
            seed = {k: m[k] for k in SEED_GAIN_METRICS}
        runs[spec.name] = {
            "common": {k: control[spec.name][k] for k in SEED_GAIN_METRICS},
            "seed": seed,
            "seed_gains": cfg.seed_gains.get(spec.name),
            "refused": cfg.seed_gains_refused.get(spec.name),
        }
    return {"runs": runs}


def control_metrics(run: SimResult, cls: type | None = None) -> dict[str, Any]:
    """The run's metrics, the chattering index, the late z error, the error by thirds, and
    what the run's controller class adds (:meth:`scara.control.Controller.metrics`; default
    the class registered under ``run.controller``)."""
    from scara.motion.control import CONTROLLERS

    m = run.metrics()
    d2 = np.abs(run.tau[2:] - 2 * run.tau[1:-1] + run.tau[:-2])
    m["chatter_index"] = d2.mean(axis=0).tolist()  # mean |second difference| per step
    m.update(torque_reversals(run))  # scara.motion.reversals
    n = max(1, len(run.t) // 10)
    m["z_error_last_10pct_max_m"] = float(np.abs(run.error()[-n:, 2]).max())
    e = np.linalg.norm(run.error()[:, :3], axis=1)
    thirds = np.array_split(e, 3)
    m["max_position_error_by_third_m"] = [float(x.max()) for x in thirds]
    cls = cls or CONTROLLERS.get(run.controller)
    if cls is not None:
        m.update(_checked_metrics(cls, run))
    return m


def _checked_metrics(cls: type, run: SimResult) -> dict[str, Any]:
    """``cls.metrics(run)``, a dict of JSON data, or a one-line error naming the run, the
    class and the key (a plug-in's metrics go into summary.json)."""
    from scara.motion.sim_arguments import checked_json, plugin_label

    return checked_json(cls.metrics(run), "metrics()", plugin_label(cls, run.name))


def _scalar_gains(gains: dict[str, Any]) -> dict[str, float]:
    return {k: float(v) for k, v in gains.items() if isinstance(v, int | float)}


def groups(cfg: StudyConfig) -> dict[str, list[str]]:
    """The study's runs by controller (:meth:`StudyConfig.groups`)."""
    return cfg.groups()


def _kinematics(model, cfg: StudyConfig) -> dict[str, Any]:
    from scara.views.info import dh_table

    mid = 0.5 * (model.q_lower[2] + model.q_upper[2])
    rows = []
    for th2 in cfg.ellipsoid_th2_deg:
        q = np.array([0.0, np.radians(th2), mid, 0.0])
        v, f = kin.velocity_ellipsoid(model, q), kin.force_ellipsoid(model, q)
        rows.append(
            {
                "th2_deg": th2,
                "manipulability": kin.manipulability(model, q),
                "velocity_semi_axes": v.semi_axes.tolist(),
                "force_semi_axes": f.semi_axes.tolist(),
            }
        )
    geo = kin.geometry(model)
    try:
        dh, why = dh_table(model), None
    except NotScaraError:
        raise
    except ScaraError as exc:  # an arm the seed's table cannot describe: said, not drawn
        dh, why = None, str(exc)
    return {
        "dh_table": dh,
        **({"dh_table_unavailable": why} if why else {}),
        "a1": geo.a1,
        "a2": geo.a2,
        "d0": geo.d0,
        "ellipsoids": rows,
    }


def _dynamics(model, plant, q0: np.ndarray) -> dict[str, Any]:
    base = dynamics.base_parameters(model)
    return {
        "B_at_start": dynamics.mass_matrix(model, q0).tolist(),
        "g_at_start_model": dynamics.gravity(model, q0).tolist(),
        "g_at_start_plant": dynamics.gravity(plant, q0).tolist(),
        "armature": model.armature.tolist(),
        "viscous_friction": model.viscous_friction.tolist(),
        "n_parameters": int(len(dynamics.parameters(model))),
        "n_base_parameters": base.rank,
    }


def figure_prefix(cls: type, controller: str, used: set[str]) -> str:
    """The file prefix of a controller's figures: its view's prefix (``figure_prefix`` or the
    class's ``name``, :class:`scara.views.controllers.ControllerView`), unless
    another controller of the study has it already or the class kept the base's name
    (a plug-in): then the study file's controller string as a file name
    (``my_controllers_MyPD``). Adds it to ``used``."""
    from scara.motion.control import Controller
    from scara.views.controllers import view_of

    prefix = view_of(cls).prefix
    if prefix in used or prefix == Controller.name or not re.fullmatch(r"[\w.+=-]+", prefix):
        prefix = re.sub(r"[^\w.+=-]+", "_", controller).strip("_") or "controller"
        base, i = prefix, 2
        while prefix in used:
            prefix, i = f"{base}_{i}", i + 1
    used.add(prefix)
    return prefix


def _sweep(spec, results: dict, runs: dict[str, SimResult]) -> dict[str, SimResult]:
    """A run's sweep, ``"<gain> = <value>"`` -> result in the order of its values (the run
    itself where the value is its own gain)."""
    key, values = spec.sweep
    own = spec.sweep_runs()
    return {
        label: results[own[label].name] if label in own else runs[spec.name]
        for label in (f"{key} = {v:g}" for v in values)
    }


def _control_figures(
    cfg: StudyConfig, runs: dict[str, SimResult], sweeps: dict, model, fig_dir: Path
) -> dict[str, list[tuple[str, str]]]:
    """Each controller's figures of its runs (its view's ``figures``,
    :func:`scara.views.controllers.view_of`) and the
    sweeps' figures (``sweeps``: run name -> :func:`_sweep`); returns controller ->
    [(file name, caption)] for the report."""
    from scara.views.controllers import view_of

    specs = {s.name: s for s in cfg.runs}
    out: dict[str, list[tuple[str, str]]] = {}
    used: set[str] = set()
    for controller, names in groups(cfg).items():
        cls = specs[names[0]].controller_class()
        prefix = figure_prefix(cls, controller, used)
        figs = []
        view = view_of(cls)
        for file, caption, fig in view.figures({n: runs[n] for n in names}, model, prefix):
            plots.save(fig, fig_dir / file)
            figs.append((file, caption))
        for n in (n for n in names if n in sweeps):
            key, sweep = specs[n].sweep[0], sweeps[n]
            label = plots.legend_labels({m: runs[m] for m in names})[n]
            caption = f"{cls.title}: effect of {key} ({label}, the other gains fixed)"
            file = f"{specs[n].sweep_id}.png"
            plots.save(plots.control_error_figure(sweep, caption), fig_dir / file)
            figs.append((file, caption))
        out[controller] = figs
    return out
