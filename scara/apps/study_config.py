"""The study scenario (TOML): which arm, which path, which gains, which runs.

A study file has an optional ``urdf`` (the arm, relative to the file; default the reference
SCARA), the tables ``[study]``, ``[kinematics]``, ``[clik.<scheme>]`` and ``[control]`` of
``scenarios/seed_study.toml``, and its runs as a list of tables::

    [[runs]]
    name = "robust_eps_0.005"                 # the run file control/<name>.npz
    controller = "robust"                     # scara.control.CONTROLLERS, or "module:Class"
    gains = { kp = 50, kd = 150, rho = 10, eps = 0.005 }   # the class's keyword arguments
    reference = "second_order"                # optional: the CLIK scheme of q_d (joint space)
    payload = 3.0                             # optional [kg]: the plant's; default study.payload
    disturbance = [0, 0, -5, 0]               # optional: constant joint torque on the plant
    plant = { hard_stops = true }             # optional: scara.plant.PlantOptions' fields
    sensors = { counts = 4096, delay = 1 }    # optional: scara.sensors.SensorOptions' fields
    control_rate = 250.0                      # optional [Hz]: 1 / study.dt by default
    sweep = { p = [1, 5, 20] }                # optional: the same run for each value of a gain

``[study] rotor_coupling_row = true`` runs every run again on its plant with the rotors'
coupling (``plant.rotor_coupling``; :meth:`~scara.apps.study_spec.StudyConfig.coupling_runs`),
for the comparison's table of what the model's neglect of it costs. ``[study] seed_gains_row
= true`` runs every run that the seed study has (the same name and controller) again with the
seed study's gains for it, on its own plant, sensors and path
(:meth:`~scara.apps.study_spec.StudyConfig.seed_gain_runs`), for the comparison's table of
what a tuning moves; a seed gain the controller's checks refuse here is not run, and the
report gives the reason.

Top-level ``[plant]`` and ``[sensors]`` tables give every run's defaults (a run's own
``plant``/``sensors`` keys override them). Any table or key left out takes the seed study's
value; ``runs``, when given, replaces the seed's runs, unless ``[study] base = "seed"``:
then the file's runs are added after the seed's (a plug-in compared with the seed's
controllers; ``[plant]`` and ``[sensors]`` of the file apply to all). A trajectory scenario (a file with
``waypoints``) is accepted too: it is run with the seed study's settings.

Everything is checked before any work, each failure a one-line
:class:`~scara.core.errors.ScenarioError` that names the key (``runs[2].gains.kp``):

* the schema is the seed study itself: a key the seed does not have is refused with the
  allowed keys; a value must have the type of the seed's value (a table, a number, a
  non-empty list of numbers, a string; a boolean is never a number);
* numbers must be finite and in their range (:data:`~scara.apps.study_file.POSITIVE`,
  :data:`~scara.apps.study_file.NONNEGATIVE`);
* a run's name must be unique and usable as a file name, its controller known
  (:func:`scara.control.controller_class`), its gains keyword arguments of that class;
* ``study.dt`` must give at least three samples and be no finer than
  :data:`~scara.apps.study_file.MIN_DT`; payloads are at most
  :data:`~scara.apps.study_file.MAX_PAYLOAD`;
* the path scenario (``study.path``) is read, built and checked on the controllers' model
  (workspace, joint limits, joint velocity limits:
  :func:`~scara.apps.study_checks.check_path_feasible`);
* the CLIK gains against their discrete stability bounds at ``study.dt`` (also
  ``clik.transpose.K``, whose bound needs the arm's link lengths) and every run's controller
  built with its gains and prepared (:func:`~scara.apps.study_checks.check_gains`);
* the arrays the study will hold (see :func:`~scara.apps.study_checks.memory_estimate`) must
  fit in the memory limit of :func:`scara.validate.memory_limit`, else a
  :class:`~scara.errors.ResourceError` gives the estimate and the limit.

The parts, one module each: the data types (:mod:`scara.apps.study_spec`:
:class:`~scara.apps.study_spec.RunSpec`, :class:`~scara.apps.study_spec.StudyConfig`), the
file read and merged with the seed (:mod:`scara.apps.study_file`), its ``[[runs]]`` entries
(:mod:`scara.apps.study_entries`) and the checks before any work
(:mod:`scara.apps.study_checks`); :func:`load_study` runs them in that order, and this module
keeps the names it always had.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

# the names of this module before it was split, re-exported (scara.study_config.<name>)
from scara.apps.study_checks import (  # noqa: F401
    CLIK_RESULT,
    CLIK_WORKING,
    SIM_RESULT,
    SIM_WORKING,
    TRAJECTORY_SAMPLES,
    check_control_periods,
    check_gains,
    check_path_feasible,
    check_reachable_postures,
    check_regular_postures,
    check_rotor_coupling,
    check_samples,
    check_study,
    memory_estimate,
    path_duration,
    read_path,
    seed_gain_refusals,
)
from scara.apps.study_entries import (  # noqa: F401
    MAX_RUNS,
    RUN_KEYS,
    RUN_NAME,
    add_runs,
    read_runs,
    run_defaults,
)
from scara.apps.study_file import (  # noqa: F401
    CHOICES,
    CLIK_RUNS,
    CLIK_VARIANTS,
    MAX_PAYLOAD,
    MIN_DT,
    NONNEGATIVE,
    POSITIVE,
    SCHEMES,
    SEED_STUDY,
    read_study_file,
    study_urdf,
)
from scara.apps.study_spec import RunSpec, StudyConfig  # noqa: F401
from scara.views.labels import GAIN_SYMBOLS, run_labels  # noqa: F401 (as before)


def load_study(
    path: str | Path | None = None,
    jobs: int | None = None,
    model: Any = None,
    urdf: str | Path | None = None,
) -> StudyConfig:
    """Read a study (or trajectory) scenario; missing settings take the seed study's.

    Every value is checked here, before any work (see the module docstring); ``jobs`` (the
    worker processes) enters the memory estimate. ``urdf`` (relative to the current folder)
    overrides the file's ``urdf``; the controllers are built on ``model`` (default: the
    study's arm, as the study uses it) and their gains checked at ``study.dt``
    (:func:`~scara.apps.study_checks.check_gains`).

    Raises:
        ScenarioError: a bad file, key, type or value; the message names the key.
        UrdfError, MotorDataError: the URDF cannot be loaded.
        ResourceError: the study's arrays would not fit in memory.
    """
    return load_study_and_model(path, jobs, model, urdf)[0]


def load_study_and_model(
    path: str | Path | None = None,
    jobs: int | None = None,
    model: Any = None,
    urdf: str | Path | None = None,
) -> tuple[StudyConfig, Any]:
    """:func:`load_study`, and the controllers' model it checked the study on (the study's
    arm, loaded once here, when ``model`` is None): the study uses that model, not a second
    load of its URDF."""
    read = read_study_file(path)
    src, merged = read.source, read.merged
    st = merged["study"]
    urdf_path = study_urdf(urdf, read.urdf, src)
    defaults = run_defaults(read.defaults, src)
    dt = float(st["dt"])
    runs = read_runs(read.raw_runs, read.runs_source, float(st["payload"]),
                     merged["control"]["reference"], defaults, dt)  # fmt: skip
    if read.base_runs is not None:  # [study] base = "seed": the file's runs after the seed's
        seed = read_runs(read.base_runs, SEED_STUDY, float(st["payload"]),
                         merged["control"]["reference"], defaults, dt)  # fmt: skip
        runs = add_runs(seed, runs, src)
    scenario = read_path(read.path_file, src, read.bare, read.path_read)  # read once
    duration = float(scenario.trajectory.duration)
    steps = check_samples(duration, dt, src)
    postures = merged["kinematics"]["ellipsoid_th2_deg"]
    check_regular_postures(postures, src)
    if model is None:
        from scara.model.robot import load_robot

        model = load_robot(urdf_path)
    check_reachable_postures(postures, model, src)
    check_control_periods(runs, dt, duration, src)
    coupling_row = bool(st["rotor_coupling_row"])
    if coupling_row or any(r.plant.get("rotor_coupling") for r in runs):
        check_rotor_coupling(model, src)
    cfg = StudyConfig(
        name=str(st["name"]),
        path_file=read.path_file,
        dt=dt,
        payload=float(st["payload"]),
        ellipsoid_th2_deg=[float(v) for v in postures],
        clik={s: {k: float(v) for k, v in merged["clik"][s].items()} for s in CLIK_RUNS},
        reference_scheme=merged["control"]["reference"],
        runs=runs,
        source=src,
        urdf=urdf_path,
        duration=duration,
        n_samples=int(round(min(steps, 2.0**62))) + 1,
        nv=int(model.model.nv),
        rotor_coupling_row=coupling_row,
        seed_gains_row=bool(st["seed_gains_row"]),
        seed_gains=_seed_gains(runs, st, merged, defaults, dt) if st["seed_gains_row"] else {},
        path_scenario=scenario,
        sha256={"study_file": read.sha256, "trajectory_file": scenario.sha256},
    )
    check_study(cfg, model, jobs, read.bare)
    if cfg.seed_gains:
        cfg = replace(cfg, seed_gains_refused=seed_gain_refusals(cfg, model))
    return cfg, model


def _seed_gains(runs, st: dict, merged: dict, defaults: dict, dt: float) -> dict[str, dict]:
    """Run name -> the seed study's gains for its run of that name and controller."""
    seed = read_runs(read_study_file(SEED_STUDY).raw_runs, SEED_STUDY, float(st["payload"]),
                     merged["control"]["reference"], defaults, dt)  # fmt: skip
    by_name = {r.name: r for r in seed}
    return {
        r.name: dict(by_name[r.name].gains)
        for r in runs
        if r.name in by_name and by_name[r.name].controller == r.controller
    }
