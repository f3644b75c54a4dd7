"""The steps of ``scara identify`` on the simulated plant, in order (:func:`run_steps`):

1. the base parameters of the model, the validation paths' joint references
   (:func:`_references`) and the seed path's condition number (:func:`_seed_condition`), then
   the optimised Fourier excitation (:mod:`scara.motion.identification.excitation`);
2. the excitation on the plant in closed loop with sensors, logged, once without and once with
   the payload (:func:`_experiments`, :mod:`scara.motion.identification.measurement`);
3. the estimates (:mod:`scara.motion.identification.estimation`);
4. their physical consistency, and the closest consistent full parameter set as
   ``identified.urdf`` (:func:`_identified_urdf`,
   :mod:`scara.motion.identification.consistency`);
5. the payload from the two experiments, the torque predicted along the seed study's and the
   demanding cycle's paths (:func:`_torque_validations`) and computed torque on the nominal,
   identified and true models on the plant with the payload, along the seed path
   (:func:`_tracking`, :mod:`scara.motion.identification.validation`).

The arm of the URDF is the truth of the simulation (the plant) and also the nominal model.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from scara.apps.identification.options import VALIDATION_STUDIES, IdentifyOptions
from scara.apps.identification.result import Identification, summarise
from scara.core.errors import InputError, NotScaraError
from scara.model import dynamics as dyn
from scara.model.robot import Robot, load_robot
from scara.motion.identification import consistency, estimation, excitation, measurement, validation


class _Stages:
    """A progress bar over the stages (tqdm on a terminal, a line per stage elsewhere:
    :func:`scara.core.progress.bar`), or nothing."""

    def __init__(self, total: int, enabled: bool) -> None:
        from scara.core.progress import bar

        self.bar = bar(total, "identify", "stage", enabled, lines=0, leave=False)

    def __call__(self, label: str) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(label)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class _Experiments(NamedTuple):
    """The experiments on the plant: their runs and logs by name (the validation and tracking
    runs join them), and the plant carrying the payload (None: no payload experiment)."""

    runs: dict[str, Any]
    logs: dict[str, measurement.MeasurementLog]
    plant_payload: Robot | None


def run_steps(o: IdentifyOptions, folder: Path, progress: bool) -> Identification:
    """:func:`~scara.identification.pipeline.identify` with ``o`` already checked
    (:meth:`IdentifyOptions.checked`): the steps of the module docstring, ``identified.urdf``
    written into ``folder``, a progress bar over the stages if ``progress``."""
    timing: dict[str, float] = {}
    clock = time.perf_counter()
    stages = _Stages(6 + (o.payload > 0) + len(o.validation) + o.tracking, progress)
    model = load_robot(o.urdf, ee_frame=o.ee_frame, strict=not o.lenient)
    coulomb = bool(np.any(model.coulomb_friction > 0)) if o.coulomb is None else bool(o.coulomb)
    basis = dyn.base_parameters(model)
    truth = validation.true_base(model, basis)
    stages("base parameters")

    # 1. excitation
    refs = _references(model, o)
    cond_seed = _seed_condition(model, refs, o.dt, basis)
    stages("seed path")
    design = excitation.design(model, o.harmonics, o.base_frequency, o.periods, o.seed,
                               max_iterations=o.max_iterations, progress=progress,
                               basis=basis)  # fmt: skip
    ex = design.excitation
    timing["excitation_design_s"] = design.seconds
    stages("excitation")

    # 2. measurement
    mopts = _sensor_options(o)
    reference = ex.reference(model, o.dt)
    t0 = time.perf_counter()
    runs, logs, plant_p = _experiments(model, reference, mopts, o, stages)
    timing["experiments_s"] = time.perf_counter() - t0

    # 3. estimation
    t0 = time.perf_counter()
    est = estimation.estimate(model, logs["excitation"], ex.bandwidth, basis, coulomb=coulomb)
    est_p = None
    if plant_p is not None:
        est_p = estimation.estimate(model, logs["excitation_payload"], ex.bandwidth, basis,
                                    coulomb=coulomb)  # fmt: skip
    timing["estimation_s"] = time.perf_counter() - t0
    stages("estimation")

    # 4. consistency and the identified URDF
    checks = consistency.checks(model, basis, est.base, est.names, est.coulomb_friction)
    rec = consistency.reconstruct(model, basis, est.base)
    urdf_out = _identified_urdf(model, rec, est, folder)
    if urdf_out is not None:
        load_robot(urdf_out, ee_frame=o.ee_frame, strict=not o.lenient)  # it reads back, strictly
    stages("consistency")

    # 5. validation
    payload: dict[str, Any] | None = None
    if est_p is not None:
        payload = {"true": o.payload, **validation.identify_payload(model, est, est_p)}
    t0 = time.perf_counter()
    vals = _torque_validations(model, est, refs, mopts, runs, logs, stages)
    tracking: dict[str, Any] | None = None
    if o.tracking and "seed_path" in refs and plant_p is not None:
        tracking = _tracking(o, model, plant_p, refs, urdf_out, payload, mopts, runs)
        stages("tracking")
    timing["validation_s"] = time.perf_counter() - t0
    timing["total_s"] = time.perf_counter() - clock

    summary = summarise(o, model=model, basis=basis, coulomb=coulomb, condition_seed=cond_seed,
                        design=design, est=est, est_p=est_p, checks=checks, rec=rec,
                        sensors=mopts, logs=logs, validations=vals, payload=payload,
                        tracking=tracking, timing=timing)  # fmt: skip
    stages.close()
    return Identification(summary, model, design, est, est_p, rec, runs, logs, vals, truth,
                          urdf_out)  # fmt: skip


def _reference(model: Robot, study_file: str, dt: float):
    """The joint reference of a study's path (its CLIK scheme and gains) and the study."""
    from scara import data as shipped
    from scara.apps.study_config import load_study
    from scara.motion import clik

    cfg = load_study(shipped.path(study_file))
    scheme = cfg.reference_scheme
    ref = clik.solve(model, cfg.path_trajectory(), scheme, dt=dt, **cfg.clik[scheme])
    return ref, cfg


def _references(model: Robot, o: IdentifyOptions) -> dict[str, tuple]:
    """key -> (joint reference, study) of each validation path of ``o`` the arm can follow
    (one it cannot, a NotScaraError, is left out); an InputError if a path is too short for
    the validation's filter at ``o``'s bandwidth."""
    refs: dict[str, tuple] = {}
    for key in o.validation:
        try:
            refs[key] = _reference(model, VALIDATION_STUDIES[key], o.dt)
        except NotScaraError:
            continue
    fc_val = validation.VALIDATION_CUTOFF_FACTOR * o.harmonics * o.base_frequency
    for key, (ref, _cfg) in refs.items():
        need = estimation.log_needed(fc_val, o.dt)
        if ref.t[-1] < need:
            raise InputError(
                f"{o.harmonics} harmonics of {o.base_frequency:g} Hz set the validation filter "
                f"at {fc_val:.3g} Hz, which needs a log of {need:.3g} s; the path of "
                f"{VALIDATION_STUDIES[key]} lasts {ref.t[-1]:.3g} s: use a base frequency of "
                f"at least {o.base_frequency * need / ref.t[-1]:.3g} Hz"
            )
    return refs


def _seed_condition(model: Robot, refs: dict[str, tuple], dt: float,
                    basis: dyn.BaseParameters) -> float | None:  # fmt: skip
    """The condition number of the base regressor along the seed path (None: not validated
    on), sampled at 100 Hz, as fine as the excitation design's grid."""
    if "seed_path" not in refs:
        return None
    r = refs["seed_path"][0]
    every = max(1, int(round(0.01 / dt)))  # 100 Hz, as fine as the design grid
    return excitation.condition_number(model, r.q[::every], r.dq[::every], r.ddq[::every],
                                       basis)  # fmt: skip


def _sensor_options(o: IdentifyOptions) -> measurement.MeasurementOptions:
    """The sensor model of every experiment: ``o``'s counts, seed and noise scale; with no
    noise and no quantisation, the true state (no velocity filter, no delay)."""
    mopts = dataclasses.replace(measurement.MeasurementOptions(counts=o.counts, seed=o.seed))
    mopts = mopts.scaled(o.noise_scale)
    if o.noise_scale == 0 and o.counts is None:  # the true state: no sensor model at all
        mopts = dataclasses.replace(mopts, velocity_cutoff=None, delay=0)
    return mopts


def _experiments(model: Robot, reference: Any, mopts: measurement.MeasurementOptions,
                 o: IdentifyOptions, stages: _Stages) -> _Experiments:  # fmt: skip
    """The excitation ``reference`` on the plant (the arm of ``model``), logged through the
    sensors; then, with a payload in ``o``, on the plant carrying it."""
    runs: dict[str, Any] = {}
    logs: dict[str, measurement.MeasurementLog] = {}
    logs["excitation"], runs["excitation"] = measurement.measure(model, model, reference, mopts)
    stages("experiment")
    plant_p = None
    if o.payload > 0:
        plant_p = load_robot(o.urdf, payload=o.payload, ee_frame=o.ee_frame, strict=not o.lenient)
        logs["excitation_payload"], runs["excitation_payload"] = measurement.measure(
            plant_p, model, reference, mopts, name="excitation_payload", seed_offset=1
        )
        stages("payload experiment")
    return _Experiments(runs, logs, plant_p)


def _identified_urdf(model: Robot, rec: consistency.Reconstruction, est: estimation.Estimate,
                     folder: Path) -> Path | None:  # fmt: skip
    """``folder/identified.urdf``, the closest consistent full parameter set ``rec`` with the
    estimate's Coulomb friction; None, with a warning, if no consistent set was found."""
    if not rec.consistent:
        import warnings

        warnings.warn(
            "no physically consistent parameter set reproduces the estimate (a poor "
            "excitation or too much noise): no identified.urdf, and no tracking run with an "
            "identified model",
            stacklevel=3,  # at identify()'s call of the steps, as before they were functions
        )
        return None  # no full parameter set is physical: no URDF to write
    return consistency.write_urdf(
        model,
        rec.pi,
        folder / "identified.urdf",
        coulomb=est.coulomb_friction,
        header=" Identified by scara identify: the parameters closest to "
        f"{Path(model.urdf_path).name} that reproduce the identified base parameters ",
    )


def _torque_validations(model: Robot, est: estimation.Estimate, refs: dict[str, tuple],
                        mopts: measurement.MeasurementOptions, runs: dict[str, Any],
                        logs: dict[str, measurement.MeasurementLog],
                        stages: _Stages) -> dict[str, dict]:  # fmt: skip
    """key -> the torque validation along each path of ``refs``: logged like the excitation
    (its run and log added to ``runs`` and ``logs`` as ``validation_<key>``), then the torque
    the estimate predicts against the measured one."""
    vals = {}
    for i, (key, (ref, _cfg)) in enumerate(refs.items()):
        name = f"validation_{key}"
        logs[name], runs[name] = measurement.measure(model, model, ref, mopts, name=name,
                                                     seed_offset=2 + i)  # fmt: skip
        vals[key] = validation.torque_validation(model, est, logs[name], plant=model)
        stages(f"validation {key}")
    return vals


def _ct_gains(cfg) -> dict[str, float]:
    for run in cfg.runs:
        if run.controller == "computed_torque":
            return dict(run.gains)
    from scara.motion.control.computed_torque import DEFAULT_GAINS

    return dict(DEFAULT_GAINS)


def _tracking(o: IdentifyOptions, model: Robot, plant_p: Robot, refs: dict[str, tuple],
              urdf_out: Path | None, payload: dict[str, Any] | None,
              mopts: measurement.MeasurementOptions, runs: dict[str, Any]) -> dict[str, Any]:  # fmt: skip
    """Computed torque along the seed path on the plant with the payload (``plant_p``), with
    the seed study's gains, on the nominal ``model``, the identified one (``urdf_out`` with the
    identified payload, if both exist) and the plant's own: label -> its position and
    orientation errors, and the gains; each run added to ``runs`` as ``tracking_<label>``."""
    from scara.motion.control.computed_torque import ComputedTorqueController
    from scara.motion.simulation import simulate

    ref, cfg = refs["seed_path"]
    gains = _ct_gains(cfg)
    tracking: dict[str, Any] = {}
    models = [("nominal", model), ("true", plant_p)]
    if urdf_out is not None and payload is not None:
        loaded = load_robot(urdf_out, payload=max(float(payload["estimate"]), 0.0),
                            ee_frame=o.ee_frame, strict=not o.lenient)  # fmt: skip
        models.insert(1, ("identified", loaded))
    for label, ctrl_model in models:
        name = f"tracking_{label}"
        run = simulate(plant_p, ComputedTorqueController(ctrl_model, **gains), ref, dt=o.dt,
                       progress=False, name=name, sensors=mopts.sensors(10))  # fmt: skip
        runs[name] = run
        m = run.metrics()
        tracking[label] = {k: m[k] for k in ("rms_position_error_m", "max_position_error_m",
                                             "max_orientation_error_rad")}  # fmt: skip
    tracking["gains"] = gains
    return tracking
