"""What an identification gives: :class:`Identification`, the results of
:func:`~scara.identification.pipeline.identify`, and :func:`summarise`, its summary (what
``identification.json`` holds: every number the report writes).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scara.apps.identification.options import IdentifyOptions
from scara.model import dynamics as dyn
from scara.model.robot import Robot
from scara.motion.identification import consistency, estimation, excitation, measurement, validation

#: What the summary keeps of each torque validation (its time series stay in the result)
VALIDATION_FIELDS = ("rms_torque_error", "rms_torque", "relative", "relative_true_model",
                     "moves", "cutoff_hz")  # fmt: skip


@dataclass
class Identification:
    """The results of :func:`~scara.identification.pipeline.identify`: ``summary`` (what
    identification.json holds) and the objects behind it, for figures, reports and notebooks."""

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


def summarise(
    o: IdentifyOptions,
    *,
    model: Robot,
    basis: dyn.BaseParameters,
    coulomb: bool,
    condition_seed: float | None,
    design: excitation.ExcitationDesign,
    est: estimation.Estimate,
    est_p: estimation.Estimate | None,
    checks: list[consistency.Check],
    rec: consistency.Reconstruction,
    sensors: measurement.MeasurementOptions,
    logs: dict[str, measurement.MeasurementLog],
    validations: dict[str, dict],
    payload: dict[str, Any] | None,
    tracking: dict[str, Any] | None,
    timing: dict[str, float],
) -> dict[str, Any]:
    """The summary of an identification with options ``o`` (checked) of ``model`` (its base
    parameters ``basis``, Coulomb friction identified or not): the condition numbers (of the
    seed path, ``condition_seed``, and of the excitation ``design``), the base parameters'
    estimates ``est`` against the plant's true values, the torque ``validations``, the
    ``payload`` and the ``tracking`` comparison (None if not run), the consistency ``checks``
    and the reconstruction ``rec``, the excitation, the estimation, the measurement
    (``sensors``, the saturated steps of the experiments' ``logs``), the options and the
    ``timing`` [s]; the base parameters from the payload experiment (``est_p``) if it ran."""
    summary: dict[str, Any] = {
        "condition_number": {
            "seed_path": condition_seed,
            "initial": design.condition_initial,
            "optimised": design.condition_optimised,
        },  # fmt: skip
        "base_parameters": _base_parameter_rows(model, basis, est, coulomb),
        "validation": {key: {k: v[k] for k in VALIDATION_FIELDS} for key, v in validations.items()},
        "payload_kg": payload,
        "tracking": tracking,
        "consistency": _consistency(checks, rec),
        "excitation": {**design.summary(), "margins": dict(excitation.DEFAULT_MARGINS)},
        "estimation": _estimation(est, coulomb),
        "measurement": _measurement(sensors, logs),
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
    return summary


def _base_parameter_rows(model: Robot, basis: dyn.BaseParameters, est: estimation.Estimate,
                         coulomb: bool) -> list[dict[str, Any]]:  # fmt: skip
    """Each base parameter: its name, the plant's true value, the estimate, its standard
    deviation (also relative to the estimate) and whether the excitation determines it well."""
    rows = []
    truth_all = validation.true_base(model, basis, coulomb=coulomb)
    for i, name in enumerate(est.names):
        tv = float(truth_all[i])
        rows.append({"name": name, "true": tv, "estimate": float(est.theta[i]),
                     "std": float(est.std[i]), "rel_std": float(est.rel_std[i]),
                     "well_excited": bool(est.rel_std[i] < estimation.WELL_EXCITED)})  # fmt: skip
    return rows


def _consistency(checks: list[consistency.Check], rec: consistency.Reconstruction) -> dict:
    """The sign checks and the closest consistent full parameter set, in the summary."""
    return {
        "checks": [c.to_dict() for c in checks],
        "all_checks_hold": all(c.holds for c in checks),
        "reconstruction": {
            "consistent": rec.consistent,
            "base_residual": rec.base_residual,
            "min_pseudo_inertia_eigenvalue": rec.min_eigenvalue,
            "message": rec.message,
        },  # fmt: skip
    }


def _estimation(est: estimation.Estimate, coulomb: bool) -> dict[str, Any]:
    """The filters and the least squares of the estimate, in the summary."""
    f = est.filtered
    assert f is not None  # estimate() always keeps it
    return {
        "cutoff_hz": f.cutoff,
        "decimation": f.decimation,
        "rows": est.rows,
        "outliers": est.outliers,
        "slow_equations": est.slow,
        "sigma": est.sigma.tolist(),
        "residual_rms": est.residual_rms.tolist(),
        "condition_number": est.condition_number,
        "coulomb": coulomb,
    }  # fmt: skip


def _measurement(sensors: measurement.MeasurementOptions,
                 logs: dict[str, measurement.MeasurementLog]) -> dict[str, Any]:  # fmt: skip
    """The sensors, the experiments' controller and their saturated steps, in the summary."""
    return {
        **sensors.describe(),
        "controller": "computed_torque",
        "gains": dict(measurement.EXPERIMENT_GAINS),
        "saturated_steps": {
            k: logs[k].info["saturated_steps"]
            for k in ("excitation", "excitation_payload")
            if k in logs
        },
    }  # fmt: skip
