"""``scara identify``: the whole identification of an arm, from excitation to validation.

:func:`identify` runs it in memory and returns an :class:`Identification`;
:func:`run_identify` writes it to an output folder (atomically, like the study):
``identification.json``, ``identified.urdf``, the run files of every experiment (replayable
with ``scara replay``) and their logs, figures and ``report.md``/``report.html``.

The arm of ``urdf`` is the truth of the simulation (the plant) and also the nominal model:
the estimator uses only the model's structure, and the "true" column of the results is the
plant's, which a real arm would not give.

Steps: (1) the seed path's condition number, then the optimised Fourier excitation
(:mod:`.excitation`); (2) the excitation on the plant in closed loop with sensors, logged
(:mod:`.measurement`), once without and once with the payload; (3) the estimates
(:mod:`.estimation`); (4) their physical consistency, and the closest consistent full
parameter set as ``identified.urdf`` (:mod:`.consistency`); (5) the payload from the two
experiments, the torque predicted along the seed study's and the demanding cycle's paths,
and computed torque on the nominal, identified and true models on the plant with the
payload, along the seed path (:mod:`.validation`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scara.apps.study_config import MIN_DT
from scara.core.errors import InputError, NotScaraError, OutputError
from scara.core.validate import as_scalar, check_memory, describe
from scara.model import dynamics as dyn
from scara.model.robot import Robot, load_robot
from scara.motion.identification import consistency, estimation, excitation, measurement, validation

#: The other trajectories: the seed study's path and the demanding cycle's (their joint
#: references by the studies' CLIK scheme and gains; the computed-torque gains of the seed
#: study for the tracking comparison).
VALIDATION_STUDIES = {"seed_path": "scenarios/seed_study.toml",
                      "fast_cycle": "scenarios/fast_cycle.toml"}  # fmt: skip
MAX_HARMONICS = 20
MAX_EXPERIMENT_S = 600.0  # [s] per experiment (two are kept in memory with their runs)
MAX_PAYLOAD = 1e3  # [kg]
MAX_NOISE_SCALE = 1e3  # times the default sensor noise
MAX_COUNTS = 2**40  # encoder counts per motor revolution (as the sensor model allows)
MAX_SEED = 2**63 - 1  # of NumPy's generator (kept in int64 in the run files)
MAX_ITERATIONS = 10_000  # of the optimiser (150 converge; the design's cost grows with them)
MAX_DT = 0.01  # [s] control period
#: float64 values held per control step and experiment (for 4 joints): the joint reference
#: (23), the run (the simulator's 77), its sensor arrays (12) and the log (9) with copies
EXPERIMENT_COLUMNS = 128


@dataclass(frozen=True)
class IdentifyOptions:
    """Settings of :func:`identify` (the CLI's options).

    Attributes:
        urdf: the arm (None: the reference SCARA).
        payload: [kg] of the second experiment's unknown payload (0: no second experiment).
        noise_scale: times the default sensor noise (0: none; quantisation is ``counts``).
        counts: encoder counts per motor revolution (None: no quantisation).
        seed: of the noise and of the unoptimised excitation.
        harmonics, base_frequency, periods: the excitation (``periods / base_frequency`` s).
        dt: control period [s].
        coulomb: identify Coulomb friction (None: when the URDF gives the arm some).
        validation: which of :data:`VALIDATION_STUDIES` to validate on.
        tracking: run the computed-torque comparison.
        max_iterations: of the excitation's optimiser.
    """

    urdf: str | None = None
    payload: float = 3.0
    noise_scale: float = 1.0
    counts: int | None = 4096
    seed: int = 0
    harmonics: int = 5
    base_frequency: float = 0.1
    periods: int = 2
    dt: float = 1e-3
    coulomb: bool | None = None
    validation: tuple[str, ...] = ("seed_path", "fast_cycle")
    tracking: bool = True
    max_iterations: int = 150
    lenient: bool = False
    ee_frame: str = "flange"

    def checked(self) -> IdentifyOptions:
        """The options, each checked by type and range before any work (an
        :class:`~scara.errors.InputError`, or a :class:`~scara.errors.ResourceError` for
        experiments that would not fit in memory, naming the option and its value): also
        what the filters need (the estimation's cut-off below the Nyquist frequency) and
        what the experiments cost (at most :data:`MAX_HARMONICS` harmonics, experiments of
        at most :data:`MAX_EXPERIMENT_S` and within the memory at ``dt``).

        Returns the options with each value in its canonical type (Python floats, ints and
        bools, ``validation`` a tuple), so that NumPy scalars and whole floats such as 5.0
        are accepted where a number is expected.
        """
        urdf = _path_or_none(self.urdf, "urdf")
        p = _number(self.payload, "payload", 0.0, MAX_PAYLOAD, "kg")
        s = _number(self.noise_scale, "noise_scale", 0.0, MAX_NOISE_SCALE)
        counts = None
        if self.counts is not None:
            counts = _whole(self.counts, "counts", 1, MAX_COUNTS, "2^40 per motor revolution")
        seed = _whole(self.seed, "seed", 0, MAX_SEED, "2^63 - 1")
        h = _whole(self.harmonics, "harmonics", 2)
        if h > MAX_HARMONICS:
            raise InputError(
                f"harmonics = {_int_text(h)}: at most {MAX_HARMONICS} (the design's cost grows with the cube "
                f"of the harmonics: {MAX_HARMONICS} take about a minute)"
            )
        f = as_scalar(self.base_frequency, "base_frequency", positive=True)
        periods = _whole(self.periods, "periods", 1)
        dt = as_scalar(self.dt, "dt", positive=True)
        if dt > MAX_DT:
            raise InputError(f"dt must be at most {MAX_DT:g} s, got {dt:g}")
        if dt < MIN_DT:
            raise InputError(
                f"dt = {dt:g} s is below the {MIN_DT:g} s allowed (a control period finer than "
                "1 us is a typing error, not an experiment)"
            )
        coulomb = None if self.coulomb is None else _flag(self.coulomb, "coulomb", none=True)
        names = _validation_names(self.validation)
        tracking = _flag(self.tracking, "tracking")
        iterations = _whole(self.max_iterations, "max_iterations", 1, MAX_ITERATIONS)
        lenient = _flag(self.lenient, "lenient")
        if not isinstance(self.ee_frame, str) or not self.ee_frame.strip():
            raise InputError(
                f"ee_frame must be a frame name (a non-empty str), got {describe(self.ee_frame)}"
            )
        duration = periods / f
        if duration > MAX_EXPERIMENT_S:
            raise InputError(
                f"periods = {periods} of {1 / f:.4g} s (base_frequency = {f:g} Hz) make an "
                f"experiment of {duration:.4g} s; at most {MAX_EXPERIMENT_S:g} s (fewer periods "
                "or a higher base frequency)"
            )
        fc = estimation.CUTOFF_FACTOR * h * f
        if fc >= 0.5 / dt:
            raise InputError(
                f"harmonics = {h} of base_frequency = {f:g} Hz reach {h * f:g} Hz: the "
                f"estimation's filter at {estimation.CUTOFF_FACTOR:g} times that ({fc:g} Hz) "
                f"must stay below the Nyquist frequency {0.5 / dt:g} Hz of dt = {dt:g} s; use a "
                f"base frequency below {0.5 / dt / (estimation.CUTOFF_FACTOR * h):.3g} Hz"
            )
        steps = duration / dt + 1.0
        experiments = 2 if p > 0 else 1
        check_memory(
            8.0 * EXPERIMENT_COLUMNS * steps * experiments,
            f"the {'two experiments' if experiments == 2 else 'experiment'} "
            f"({duration:g} s at dt = {dt:g} s, {steps:.3g} steps each)",
        )
        return dataclasses.replace(
            self, urdf=urdf, payload=p, noise_scale=s, counts=counts, seed=seed, harmonics=h,
            base_frequency=f, periods=periods, dt=dt, coulomb=coulomb, validation=names,
            tracking=tracking, max_iterations=iterations, lenient=lenient,
        )  # fmt: skip


def _number(x: object, name: str, low: float, high: float, unit: str = "") -> float:
    """``x`` as a finite float in [low, high]; an InputError naming ``name`` otherwise."""
    v = as_scalar(x, name)
    if not low <= v <= high:
        u = f" {unit}" if unit else ""
        raise InputError(f"{name} must be in [{low:g}, {high:g}]{u}, got {v:g}")
    return v


def _whole(x: object, name: str, low: int, high: int | None = None, high_text: str = "") -> int:
    """``x`` as a Python int in [low, high]: an int or NumPy integer, or a float without a
    fraction (5.0); never a bool, a str or a float with a fraction."""
    if isinstance(x, bool | np.bool_) or not isinstance(x, numbers.Real):
        raise InputError(f"{name} must be a whole number, got {describe(x)}")
    if isinstance(x, numbers.Integral):
        v = int(x)
    else:
        fx = float(x)
        if not (math.isfinite(fx) and fx.is_integer()):
            raise InputError(f"{name} must be a whole number, got {describe(x)}")
        v = int(fx)
    if v < low:
        raise InputError(f"{name} must be a whole number >= {low}, got {_int_text(v)}")
    if high is not None and v > high:
        raise InputError(f"{name} must be at most {high_text or high}, got {_int_text(v)}")
    return v


def _int_text(v: int) -> str:
    """``v`` in a message: its digits, or about 7 of them for a huge number (10^300)."""
    text = str(v)
    return text if len(text) <= 24 else f"{float(v):.6g}"


def _flag(x: object, name: str, none: bool = False) -> bool:
    """``x`` as a bool: True or False (or a NumPy bool), nothing else (not 1, not "yes")."""
    if not isinstance(x, bool | np.bool_):
        allowed = "True, False or None" if none else "True or False"
        raise InputError(f"{name} must be {allowed}, got {describe(x)}")
    return bool(x)


def _path_or_none(x: object, name: str) -> str | None:
    """``x`` as a non-empty path text (a str or an os.PathLike giving one), or None."""
    if x is None:
        return None
    text = os.fspath(x) if isinstance(x, os.PathLike) else x
    if not isinstance(text, str):
        raise InputError(f"{name} must be a path (str or pathlib.Path) or None, got {describe(x)}")
    if not text.strip() or "\x00" in text:
        raise InputError(f"{name} must be a non-empty path without NUL characters, got {text!r}")
    return text


def _validation_names(x: object) -> tuple[str, ...]:
    """``validation`` as a tuple of distinct names of :data:`VALIDATION_STUDIES`."""
    known = ", ".join(VALIDATION_STUDIES)
    if isinstance(x, str) or not isinstance(x, tuple | list):
        raise InputError(
            f"validation must be a tuple of names (of {known}; () for none), got {describe(x)}"
        )
    names: list[str] = []
    for key in x:
        if not isinstance(key, str):
            raise InputError(
                f"validation must hold trajectory names (of {known}), got {describe(key)}"
            )
        if key not in VALIDATION_STUDIES:
            raise InputError(f"validation: unknown trajectory {key!r}; known: {known}")
        if key in names:
            raise InputError(f"validation names {key!r} twice")
        names.append(key)
    return tuple(names)


def _options(options: object) -> IdentifyOptions:
    """``options`` (None: the defaults), checked; an InputError for anything else."""
    if options is None:
        options = IdentifyOptions()
    if not isinstance(options, IdentifyOptions):
        hint = " (IdentifyOptions(**mapping) builds them from a dict)" if isinstance(
            options, Mapping) else ""  # fmt: skip
        raise InputError(
            "options must be a scara.identification.pipeline.IdentifyOptions or None, got "
            f"{describe(options)}{hint}"
        )
    return options.checked()


def _out_path(out: object, name: str = "out") -> Path:
    if isinstance(out, os.PathLike):
        out = os.fspath(out)
    if not isinstance(out, str):
        raise InputError(f"{name} must be a folder path (str or pathlib.Path), got {describe(out)}")
    return Path(out)


@dataclass
class Identification:
    """The results of :func:`identify`: ``summary`` (what identification.json holds) and the
    objects behind it, for figures, reports and notebooks."""

    summary: dict[str, Any]
    model: Robot
    design: excitation.ExcitationDesign
    estimate: estimation.Estimate
    estimate_loaded: estimation.Estimate | None
    reconstruction: consistency.Reconstruction
    runs: dict[str, Any] = field(default_factory=dict)  # name -> SimResult
    logs: dict[str, measurement.MeasurementLog] = field(default_factory=dict)
    validations: dict[str, dict] = field(default_factory=dict)
    true_base: np.ndarray | None = None
    identified_urdf: Path | None = None


class _Stages:
    """A progress bar over the stages (tqdm on stderr), or nothing."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc="identify", unit="stage", leave=False)

    def __call__(self, label: str) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(label)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _reference(model: Robot, study_file: str, dt: float):
    """The joint reference of a study's path (its CLIK scheme and gains) and the study."""
    from scara import data as shipped
    from scara.apps.study_config import load_study
    from scara.motion import clik
    from scara.motion.trajectory import load as load_trajectory

    cfg = load_study(shipped.path(study_file))
    scheme = cfg.reference_scheme
    ref = clik.solve(model, load_trajectory(cfg.path_file), scheme, dt=dt, **cfg.clik[scheme])
    return ref, cfg


def _ct_gains(cfg) -> dict[str, float]:
    for run in cfg.runs:
        if run.controller == "computed_torque":
            return dict(run.gains)
    from scara.motion.control.computed_torque import DEFAULT_GAINS

    return dict(DEFAULT_GAINS)


def identify(options: IdentifyOptions | None = None, out: Path | None = None,
             progress: bool = False) -> Identification:  # fmt: skip
    """Identify the arm (see the module docstring); ``out``: where ``identified.urdf`` is
    written (if None, a temporary folder removed before returning: the result's
    ``identified_urdf`` is then None).

    Raises:
        InputError: ``options`` is not an :class:`IdentifyOptions` (or None), or one of them
            is refused by :meth:`IdentifyOptions.checked`, before any work.
        OutputError: ``out`` is not an existing folder.
    """
    import tempfile

    o = _options(options)  # before any work, and before the temporary folder
    progress = _flag(progress, "progress")
    if out is not None:
        folder = _out_path(out)
        if not folder.is_dir():
            raise OutputError(f"out must be an existing folder (identified.urdf is written "
                              f"there), got {str(folder)!r}")  # fmt: skip
        return _identify(o, folder, progress)
    with tempfile.TemporaryDirectory(prefix="scara-identify-") as tmp:
        result = _identify(o, Path(tmp), progress)
    result.identified_urdf = None
    return result


def _identify(o: IdentifyOptions, folder: Path, progress: bool) -> Identification:
    """:func:`identify` with ``o`` already checked (:meth:`IdentifyOptions.checked`)."""
    from scara.motion.control.computed_torque import ComputedTorqueController
    from scara.motion.simulation import simulate

    timing: dict[str, float] = {}
    clock = time.perf_counter()
    stages = _Stages(6 + (o.payload > 0) + len(o.validation) + o.tracking, progress)
    model = load_robot(o.urdf, ee_frame=o.ee_frame, strict=not o.lenient)
    coulomb = bool(np.any(model.coulomb_friction > 0)) if o.coulomb is None else bool(o.coulomb)
    basis = dyn.base_parameters(model)
    truth = validation.true_base(model, basis)
    stages("base parameters")

    # 1. excitation
    cond_seed = None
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
    if "seed_path" in refs:
        r = refs["seed_path"][0]
        every = max(1, int(round(0.01 / o.dt)))  # 100 Hz, as fine as the design grid
        cond_seed = excitation.condition_number(model, r.q[::every], r.dq[::every],
                                                r.ddq[::every], basis)  # fmt: skip
    stages("seed path")
    design = excitation.design(model, o.harmonics, o.base_frequency, o.periods, o.seed,
                               max_iterations=o.max_iterations, progress=progress,
                               basis=basis)  # fmt: skip
    ex = design.excitation
    timing["excitation_design_s"] = design.seconds
    stages("excitation")

    # 2. measurement
    mopts = dataclasses.replace(measurement.MeasurementOptions(counts=o.counts, seed=o.seed))
    mopts = mopts.scaled(o.noise_scale)
    if o.noise_scale == 0 and o.counts is None:  # the true state: no sensor model at all
        mopts = dataclasses.replace(mopts, velocity_cutoff=None, delay=0)
    reference = ex.reference(model, o.dt)
    runs, logs = {}, {}
    t0 = time.perf_counter()
    logs["excitation"], runs["excitation"] = measurement.measure(model, model, reference, mopts)
    stages("experiment")
    plant_p = None
    if o.payload > 0:
        plant_p = load_robot(o.urdf, payload=o.payload, ee_frame=o.ee_frame, strict=not o.lenient)
        logs["excitation_payload"], runs["excitation_payload"] = measurement.measure(
            plant_p, model, reference, mopts, name="excitation_payload", seed_offset=1
        )
        stages("payload experiment")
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
    urdf_out = identified = None
    if not rec.consistent:
        import warnings

        warnings.warn(
            "no physically consistent parameter set reproduces the estimate (a poor "
            "excitation or too much noise): no identified.urdf, and no tracking run with an "
            "identified model",
            stacklevel=2,
        )
    if rec.consistent:  # else no full parameter set is physical: no URDF to write
        urdf_out = consistency.write_urdf(
            model,
            rec.pi,
            folder / "identified.urdf",
            coulomb=est.coulomb_friction,
            header=" Identified by scara identify: the parameters closest to "
            f"{Path(model.urdf_path).name} that reproduce the identified base parameters ",
        )
        identified = load_robot(urdf_out, ee_frame=o.ee_frame, strict=not o.lenient)
    stages("consistency")

    # 5. validation
    payload: dict[str, Any] | None = None
    if est_p is not None:
        payload = {"true": o.payload, **validation.identify_payload(model, est, est_p)}
    vals, val_summary = {}, {}
    t0 = time.perf_counter()
    for i, (key, (ref, _cfg)) in enumerate(refs.items()):
        name = f"validation_{key}"
        logs[name], runs[name] = measurement.measure(model, model, ref, mopts, name=name,
                                                     seed_offset=2 + i)  # fmt: skip
        vals[key] = validation.torque_validation(model, est, logs[name], plant=model)
        val_summary[key] = {k: vals[key][k] for k in ("rms_torque_error", "rms_torque", "relative",
                            "relative_true_model", "moves", "cutoff_hz")}  # fmt: skip
        stages(f"validation {key}")
    tracking: dict[str, Any] | None = None
    if o.tracking and "seed_path" in refs and plant_p is not None:
        ref, cfg = refs["seed_path"]
        gains = _ct_gains(cfg)
        tracking = {}
        models = [("nominal", model), ("true", plant_p)]
        if identified is not None and payload is not None:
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
        stages("tracking")
    timing["validation_s"] = time.perf_counter() - t0
    timing["total_s"] = time.perf_counter() - clock

    rows = []
    truth_all = validation.true_base(model, basis, coulomb=coulomb)
    for i, name in enumerate(est.names):
        tv = float(truth_all[i])
        rows.append({"name": name, "true": tv, "estimate": float(est.theta[i]),
                     "std": float(est.std[i]), "rel_std": float(est.rel_std[i]),
                     "well_excited": bool(est.rel_std[i] < estimation.WELL_EXCITED)})  # fmt: skip
    f = est.filtered
    assert f is not None  # estimate() always keeps it
    summary: dict[str, Any] = {
        "condition_number": {
            "seed_path": cond_seed,
            "initial": design.condition_initial,
            "optimised": design.condition_optimised,
        },  # fmt: skip
        "base_parameters": rows,
        "validation": val_summary,
        "payload_kg": payload,
        "tracking": tracking,
        "consistency": {
            "checks": [c.to_dict() for c in checks],
            "all_checks_hold": all(c.holds for c in checks),
            "reconstruction": {
                "consistent": rec.consistent,
                "base_residual": rec.base_residual,
                "min_pseudo_inertia_eigenvalue": rec.min_eigenvalue,
                "message": rec.message,
            },  # fmt: skip
        },
        "excitation": {**design.summary(), "margins": dict(excitation.DEFAULT_MARGINS)},
        "estimation": {
            "cutoff_hz": f.cutoff,
            "decimation": f.decimation,
            "rows": est.rows,
            "outliers": est.outliers,
            "slow_equations": est.slow,
            "sigma": est.sigma.tolist(),
            "residual_rms": est.residual_rms.tolist(),
            "condition_number": est.condition_number,
            "coulomb": coulomb,
        },  # fmt: skip
        "measurement": {
            **mopts.describe(),
            "controller": "computed_torque",
            "gains": dict(measurement.EXPERIMENT_GAINS),
            "saturated_steps": {
                k: logs[k].info["saturated_steps"]
                for k in ("excitation", "excitation_payload")
                if k in logs
            },
        },  # fmt: skip
        "options": {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(o).items()
        },  # fmt: skip
        "timing": timing,
    }
    if est_p is not None:
        summary["base_parameters_payload"] = [
            {"name": n, "estimate": float(v), "std": float(s)}
            for n, v, s in zip(est_p.names, est_p.theta, est_p.std)
        ]
    stages.close()
    return Identification(summary, model, design, est, est_p, rec, runs, logs, vals, truth,
                          urdf_out)  # fmt: skip


def run_identify(options: IdentifyOptions | None = None, out: str | Path = "results/identify",
                 overwrite: bool = False, progress: bool = False,
                 figures: bool = True) -> Identification:  # fmt: skip
    """:func:`identify`, written to ``out`` (replaced atomically with ``overwrite``); the
    options (and the types of the other arguments) are checked before the folder is touched."""
    from scara import data as shipped
    from scara.apps import outdir, provenance

    o = _options(options)  # before any work, and before the output folder is touched
    out = _out_path(out)
    overwrite = _flag(overwrite, "overwrite")
    progress = _flag(progress, "progress")
    figures = _flag(figures, "figures")
    with outdir.replacing(out, overwrite=overwrite, kind="identify") as work:
        result = identify(o, out=work, progress=progress)
        model = result.model
        result.summary["provenance"] = provenance.collect(
            model.urdf_path, shipped.path(VALIDATION_STUDIES["seed_path"]),
            shipped.path(shipped.SEED_PATH))  # fmt: skip
        runs_dir = work / "runs"
        runs_dir.mkdir()
        for name, run in result.runs.items():
            run.save(runs_dir / f"{name}.npz")
        for name, log in result.logs.items():
            log.save(runs_dir / f"{name}_log.npz")
        result.summary["files"] = {
            "identified_urdf": "identified.urdf" if result.identified_urdf else None,
            "runs": sorted(f"runs/{p.name}" for p in runs_dir.iterdir()),
        }
        if figures:
            from scara.views import identification_report as report

            result.summary["figures"] = report.write_figures(result, work)
            report.write_report(result, work)
        text = json.dumps(result.summary, indent=2, allow_nan=False, default=_jsonable)
        (work / "identification.json").write_text(text + "\n")
    return result


def _jsonable(x: object) -> object:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON: {type(x).__name__}")
