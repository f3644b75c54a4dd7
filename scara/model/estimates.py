"""Parameter estimates against the plant's true values: the base-parameter view.

An adaptive controller's estimate pi^(t) (the 12 parameters per joint of
:func:`scara.dynamics.parameters`) is judged against the parameters of the plant that ran
(rebuilt from the run's record of it, :attr:`scara.simulation.SimResult.plant`): projected on
the base parameters (:func:`scara.dynamics.base_parameters`), the only combinations the
torque determines, each one's initial and final error says whether it converged; the
remaining, non-identifiable coordinates may drift without changing any torque, and their
drift is reported as such. :class:`EstimateStudy` holds the analysis of one run,
:func:`estimate_study` builds it, :func:`estimate_paragraph` writes the report's words from
its metrics (the adaptive controller's study hooks call them).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from scara.core.errors import InputError
from scara.model.dynamics import BaseParameters, parameters
from scara.model.estimate_path import NULL_SHARE as NULL_SHARE  # the path's rules, re-exported
from scara.model.estimate_path import PATH_RANK_TOL as PATH_RANK_TOL
from scara.model.estimate_path import PATH_SAMPLES as PATH_SAMPLES
from scara.model.estimate_path import (
    path_identifiability,
    path_regressor,
    predicted_time_constants,
)
from scara.model.robot import Robot

#: A base parameter whose estimate started wrong has *converged* when its final error is at
#: most this fraction of its initial error (in absolute value).
CONVERGED_FRACTION = 0.1
#: An estimate *started right* when its initial error is at most this times max(1, |true|).
STARTED_RIGHT_TOL = 1e-9
#: The figure and the report show a parameter (or base parameter) whose estimate is, at some
#: time, off its true value or off its start by more than this fraction of its group's scale
#: (the largest true value of its group, see :func:`parameter_groups`): less is not visible.
SHOWN_FRACTION = 0.01

#: The groups of :func:`parameter_groups`, in order, and their labels in figures and tables.
GROUP_LABELS = {
    "mass": "masses m",
    "first moment": "first moments m c",
    "inertia": "inertias about the joint frame",
    "armature": "armature k_r^2 I_m",
    "friction": "viscous friction F_v",
}


def parameter_groups(robot: Robot) -> list[tuple[str, str]]:
    """(group, unit) of each entry of :func:`scara.dynamics.parameters`: ``mass`` [kg],
    ``first moment`` [kg m], ``inertia`` [kg m^2] per body, then ``armature`` and
    ``friction`` per joint, whose units depend on the joint (revolute: kg m^2 and N m s/rad,
    prismatic: kg and N s/m)."""
    nb = robot.model.njoints - 1
    out = []
    for _ in range(nb):
        out += [("mass", "kg")] + [("first moment", "kg m")] * 3 + [("inertia", "kg m^2")] * 6
    kinds = [robot.joint_kind(i) for i in range(robot.model.nv)]
    out += [("armature", "kg" if k == "P" else "kg m^2") for k in kinds]
    out += [("friction", "N s/m" if k == "P" else "N m s/rad") for k in kinds]
    return out


def group_label(group: str, unit: str) -> str:
    """``masses m [kg]``: a panel's or a table's label for a (group, unit)."""
    return f"{GROUP_LABELS.get(group, group)} [{unit}]"


def base_combinations(base: BaseParameters, names: list[str]) -> list[str]:
    """Each base parameter as the combination of pi it stands for,
    ``joint3.m + joint4.m``, ``joint1.armature + 0.25 joint2.m + joint1.Izz``."""
    out = []
    for i, lead in enumerate(base.independent):
        text = names[lead]
        for k, b in enumerate(base.beta[i]):
            if b != 0.0:
                sign = "-" if b < 0 else "+"
                coef = "" if np.isclose(abs(b), 1.0, rtol=1e-9, atol=0.0) else f"{abs(b):.4g} "
                text += f" {sign} {coef}{names[base.dependent[k]]}"
        out.append(text)
    return out


def reduce_rows(base: BaseParameters, P: np.ndarray) -> np.ndarray:
    """:meth:`~scara.dynamics.BaseParameters.reduce` of every row of P (N, n_par): (N, rank)."""
    return np.atleast_2d(P) @ base_map(base)


def deviation_within(hi: np.ndarray, lo: np.ndarray, ref) -> np.ndarray:
    """(n,) the largest |P[t] - ref| over the rows of P (N, n) from each column's largest and
    smallest entry hi, lo: the same number (rounding a difference to ref is monotone and
    odd), with no (N, n) difference; + 0.0 makes a zero's sign that of abs."""
    return np.maximum(hi - ref, ref - lo) + 0.0


def base_map(base: BaseParameters) -> np.ndarray:
    """(n_par, rank) T with ``pi_b = pi @ T`` (:meth:`~scara.dynamics.BaseParameters.reduce`)."""
    n = len(base.independent) + len(base.dependent)
    T = np.zeros((n, base.rank))
    T[base.independent, np.arange(base.rank)] = 1.0
    T[base.dependent, :] = base.beta.T
    return T


def null_space_basis(base: BaseParameters) -> np.ndarray:
    """(n_par, n_dep): column k changes pi[dependent[k]] by 1 and pi[independent] by
    -beta[:, k], so that the base parameters, and with them Y pi, do not change."""
    n = len(base.independent) + len(base.dependent)
    N = np.zeros((n, len(base.dependent)))
    N[base.dependent, np.arange(len(base.dependent))] = 1.0
    N[base.independent, :] = -base.beta
    return N


def plant_of(run, payload: bool = True) -> Robot | None:
    """The run's plant rebuilt from ``run.plant`` (``{"urdf", "payload"}``, and a campaign's
    ``"sample"``: :func:`scara.campaign.uncertainty.perturbed_plant` applies it), without
    its payloads if not ``payload``; None when the run does not record it or its URDF no
    longer loads."""
    from scara.core.errors import ScaraError
    from scara.model.robot import load_robot

    plant = getattr(run, "plant", None) or {}
    if "urdf" not in plant:
        return None
    mass = float(plant.get("payload", 0.0)) if payload else 0.0
    sample = dict(plant.get("sample") or {})
    if not payload:
        sample.pop("payload_kg", None)
    for strict in (True, False):
        try:
            robot = load_robot(plant["urdf"], payload=mass, strict=strict)
        except ScaraError:
            continue
        if sample:
            from scara.model.uncertainty import perturbed_plant

            robot = perturbed_plant(robot, sample)
        return robot
    return None


def true_parameters(run) -> np.ndarray:
    """pi of the run's plant (:func:`scara.dynamics.parameters` of :func:`plant_of`), the
    payload included (a point mass at the end-effector frame, added to the last body).

    Raises:
        InputError: the run does not record a plant that loads.
    """
    plant = plant_of(run)
    if plant is None:
        raise InputError("the run does not record a plant that loads (run.plant is empty)")
    return parameters(plant)


@dataclass
class EstimateStudy:
    """The estimates of an adaptive run against the plant's true parameters.

    Attributes:
        t: (N,) [s].  pi_hat: (N, n_par) the estimates.  pi_true: (n_par,) the plant's.
        pi_unloaded: (n_par,) the plant without its payload.
        names, groups: of the entries of pi (:func:`parameter_groups`).
        base: the base parameters; base_names: their combinations
            (:func:`base_combinations`); base_units: the unit of each (its leading entry's).
        base_true: (rank,); base_error: (N, rank) = base of pi^(t) - pi_true.
        payload: (rank,) bool, the base parameters the payload changes.
        tau_predicted: (rank,) [s] each base parameter's own time constant along the run
            (the others held right): 1 / (gamma (1 + |beta_i|^2) <Y_b,i^T (KD + F_v)^-1
            Y_b,i>), the average over :data:`PATH_SAMPLES` states of the run, with Y the
            regressor of the plant's motion Y(q, dq, dq, ddq) (dq_r ~ dq while it tracks);
            inf when not excited or the gains are not recorded.
        tau_measured: (rank,) [s] from when on the error stays within 1/e of its initial
            value (linear interpolation between the samples; NaN if it started right or the
            final error is beyond 1/e): the time constant of a first-order decay.
        path_rank, path_condition: of the run's regressor in base coordinates, columns
            scaled to unit norm (:data:`PATH_RANK_TOL`); path_identifiable: (rank,) bool.
        scale: (n_par,) each entry's group scale; base_scale: (rank,).
        gamma: the run's K_pi^-1 = gamma I (None if not recorded).  payload_kg: the plant's.
    """

    t: np.ndarray
    pi_hat: np.ndarray
    pi_true: np.ndarray
    pi_unloaded: np.ndarray
    names: list[str]
    groups: list[tuple[str, str]]
    base: BaseParameters
    base_names: list[str]
    base_units: list[str]
    base_true: np.ndarray
    base_error: np.ndarray
    payload: np.ndarray
    tau_predicted: np.ndarray
    tau_measured: np.ndarray
    path_rank: int
    path_condition: float
    path_identifiable: np.ndarray
    path_samples: int
    scale: np.ndarray
    base_scale: np.ndarray
    gamma: float | None = None
    payload_kg: float = 0.0

    @cached_property
    def _pi_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Each column's largest and smallest estimate (the rules ask for them often)."""
        return self.pi_hat.max(axis=0), self.pi_hat.min(axis=0)

    @cached_property
    def _base_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Each base parameter's largest and smallest error over the run."""
        return self.base_error.max(axis=0), self.base_error.min(axis=0)

    @property
    def error(self) -> np.ndarray:
        """(N, n_par) pi^(t) - pi_true."""
        return self.pi_hat - self.pi_true

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def started_right(self) -> np.ndarray:
        """(rank,) bool: the base parameter's initial error is within :data:`STARTED_RIGHT_TOL`."""
        e0 = np.abs(self.base_error[0])
        return e0 <= STARTED_RIGHT_TOL * np.maximum(1.0, np.abs(self.base_true))

    def converged(self) -> np.ndarray:
        """(rank,) bool: started wrong and the final error is at most
        :data:`CONVERGED_FRACTION` of the initial one."""
        e0, e1 = np.abs(self.base_error[0]), np.abs(self.base_error[-1])
        return ~self.started_right() & (e1 <= CONVERGED_FRACTION * e0)

    def shown(self) -> np.ndarray:
        """Indices into pi of the entries whose estimate is, at some time, off the true value
        or off its start by more than :data:`SHOWN_FRACTION` of its group's scale."""
        off = deviation_within(*self._pi_range, self.pi_true)
        moved = deviation_within(*self._pi_range, self.pi_hat[0])
        return np.flatnonzero(np.maximum(off, moved) > SHOWN_FRACTION * self.scale)

    def base_shown(self) -> np.ndarray:
        """Indices of the base parameters shown by the same rule (:meth:`shown`)."""
        off = deviation_within(*self._base_range, 0.0)
        return np.flatnonzero(off > SHOWN_FRACTION * self.base_scale)

    def free_change(self) -> np.ndarray:
        """(n_dep,) the change of the error of each non-identifiable coordinate
        pi[dependent] over the run (final minus initial)."""
        d = self.base.dependent
        e0, e1 = self.pi_hat[0, d] - self.pi_true[d], self.pi_hat[-1, d] - self.pi_true[d]
        return e1 - e0

    def free_change_predicted(self) -> np.ndarray | None:
        """(n_dep,) the change of pi[dependent] that the gains fix, from the change of the
        base parameters alone: the law moves pi^ along K_pi^-1 Y^T sigma = gamma [I; beta^T]
        Y_b^T sigma, so with s = the integral of Y_b^T sigma, the base change is
        gamma (I + beta beta^T) s and the dependent change gamma beta^T s: the change of pi^
        of least norm that realises the base change (K_pi^-1 = gamma I)."""
        b = self.base.beta
        db = self.base_error[-1] - self.base_error[0]
        return b.T @ np.linalg.solve(np.eye(len(db)) + b @ b.T, db)

    def metrics(self) -> dict[str, float]:
        """Flat, finite numbers (the keys carry the names):

        * ``pi_payload_kg`` (the plant's), ``pi_parameters``, ``pi_base_parameters``,
          ``pi_free_parameters`` (dependent entries), ``pi_duration_s``,
          ``pi_path_samples``, ``pi_path_rank``, ``pi_path_condition`` (if finite); the rules
          ``pi_converged_fraction``, ``pi_shown_fraction``;
        * counts: ``pi_base_started_wrong``, ``pi_base_converged``,
          ``pi_base_not_converged``, ``pi_base_started_right``, ``pi_base_payload``,
          ``pi_base_path_identifiable``, ``pi_base_fast`` (own time constant times ln 10
          within the run: would reach the convergence rule within it if alone wrong),
          ``pi_shown`` and ``pi_base_shown`` (:meth:`shown`, :meth:`base_shown`);
        * per base parameter ``pi_base:<combination>:<unit>:<field>``, fields ``true``,
          ``initial_error``, ``final_error``, ``max_abs_error``, ``initial_relative_error``
          and ``final_relative_error`` (to the true value, if not zero), ``tau_predicted_s``
          and ``tau_measured_s`` (if finite), ``converged`` (1 or 0, if it started wrong),
          ``payload``, ``path_identifiable``, ``shown`` (1 or 0);
        * per shown entry of pi (:meth:`shown`) ``pi:<name>:<unit>:<field>``, fields ``true``,
          ``initial``, ``final``;
        * per non-identifiable coordinate that moved (by the :meth:`shown` rule)
          ``pi_free:<name>:<unit>:<field>``, fields ``initial_error``, ``final_error``,
          ``predicted_final_error`` (:meth:`free_change_predicted`); ``pi_free_moved``
          their count, and the largest change among the others,
          ``pi_free_rest:<name>:<unit>:change``;
        * physical consistency per body and motor, ``pi_body:...``, ``pi_motor:...`` and
          ``pi_inconsistent_bodies`` (:func:`scara.model.physical.consistency_metrics`).
        """
        out = self._count_metrics()
        out.update(self._base_metrics())
        out.update(self._entry_metrics())
        out.update(self._free_metrics())
        from scara.model.physical import consistency_metrics

        joints = [n.split(".")[0] for n in self.names if n.endswith(".Fv")]
        out.update(consistency_metrics(self.pi_hat, joints))
        return out

    def _count_metrics(self) -> dict[str, float]:
        """The sizes, the rules and the counts of :meth:`metrics`, in its order."""
        right, conv = self.started_right(), self.converged()
        fast = self.tau_predicted * np.log(10.0) <= self.duration
        out: dict[str, float] = {
            "pi_payload_kg": self.payload_kg,
            "pi_parameters": len(self.pi_true),
            "pi_base_parameters": self.base.rank,
            "pi_free_parameters": len(self.base.dependent),
            "pi_duration_s": self.duration,
            "pi_path_samples": self.path_samples,
            "pi_path_rank": self.path_rank,
            "pi_converged_fraction": CONVERGED_FRACTION,
            "pi_shown_fraction": SHOWN_FRACTION,
            "pi_base_started_wrong": int(np.sum(~right)),
            "pi_base_converged": int(np.sum(conv)),
            "pi_base_not_converged": int(np.sum(~right & ~conv)),
            "pi_base_started_right": int(np.sum(right)),
            "pi_base_payload": int(np.sum(self.payload)),
            "pi_base_path_identifiable": int(np.sum(self.path_identifiable)),
            "pi_base_fast": int(np.sum(fast)),
        }
        if np.isfinite(self.path_condition):
            out["pi_path_condition"] = float(self.path_condition)
        out["pi_shown"] = len(self.shown())
        out["pi_base_shown"] = len(self.base_shown())
        return out

    def _base_metrics(self) -> dict[str, float]:
        """``pi_base:<combination>:<unit>:<field>`` of :meth:`metrics`, per base parameter."""
        e0, e1 = self.base_error[0], self.base_error[-1]
        right, conv = self.started_right(), self.converged()
        shown_base = set(self.base_shown().tolist())
        largest = deviation_within(*self._base_range, 0.0)
        out: dict[str, float] = {}
        for i in range(self.base.rank):
            key = f"pi_base:{self.base_names[i]}:{self.base_units[i]}:"
            out[key + "true"] = float(self.base_true[i])
            out[key + "initial_error"] = float(e0[i])
            out[key + "final_error"] = float(e1[i])
            out[key + "max_abs_error"] = float(largest[i])
            if self.base_true[i] != 0.0:
                out[key + "initial_relative_error"] = float(e0[i] / self.base_true[i])
                out[key + "final_relative_error"] = float(e1[i] / self.base_true[i])
            if np.isfinite(self.tau_predicted[i]):
                out[key + "tau_predicted_s"] = float(self.tau_predicted[i])
            if np.isfinite(self.tau_measured[i]):
                out[key + "tau_measured_s"] = float(self.tau_measured[i])
            if not right[i]:
                out[key + "converged"] = int(conv[i])
            out[key + "payload"] = int(self.payload[i])
            out[key + "path_identifiable"] = int(self.path_identifiable[i])
            out[key + "shown"] = int(i in shown_base)
        return out

    def _entry_metrics(self) -> dict[str, float]:
        """``pi:<name>:<unit>:<field>`` of :meth:`metrics`, per shown entry of pi."""
        out: dict[str, float] = {}
        for j in self.shown():
            key = f"pi:{self.names[j]}:{self.groups[j][1]}:"
            out[key + "true"] = float(self.pi_true[j])
            out[key + "initial"] = float(self.pi_hat[0, j])
            out[key + "final"] = float(self.pi_hat[-1, j])
        return out

    def _free_metrics(self) -> dict[str, float]:
        """``pi_free_moved``, ``pi_free:<name>:<unit>:<field>`` per non-identifiable
        coordinate that moved, and ``pi_free_rest:<name>:<unit>:change`` of :meth:`metrics`."""
        d = self.base.dependent
        change = deviation_within(*self._pi_range, self.pi_hat[0])[d]
        moved = change > SHOWN_FRACTION * self.scale[d]
        predicted = self.free_change_predicted()
        out: dict[str, float] = {"pi_free_moved": int(np.sum(moved))}
        for k in np.flatnonzero(moved):
            j = d[k]
            key = f"pi_free:{self.names[j]}:{self.groups[j][1]}:"
            e0 = self.pi_hat[0, j] - self.pi_true[j]
            out[key + "initial_error"] = float(e0)
            out[key + "final_error"] = float(self.pi_hat[-1, j] - self.pi_true[j])
            out[key + "predicted_final_error"] = float(e0 + predicted[k])
        rest = np.flatnonzero(~moved)
        if rest.size:
            k = rest[np.argmax(change[rest])]
            key = f"pi_free_rest:{self.names[d[k]]}:{self.groups[d[k]][1]}:"
            out[key + "change"] = float(change[k])
        return out


def estimate_study(run, model: Robot | None = None) -> EstimateStudy | None:
    """:class:`EstimateStudy` of an adaptive run (a :class:`~scara.simulation.SimResult`
    with ``logs["pi_hat"]``); None when the run has no estimates or does not record a plant
    that loads. ``model``: whose :func:`scara.dynamics.base_parameters` to use (default the
    plant without its payload: the study's model; the base depends on the kinematics only)."""
    from scara.model.dynamics import base_parameters, parameter_names

    found = _estimates_and_plant(run)
    if found is None:
        return None
    P, plant, pi_true = found
    unloaded = plant_of(run, payload=False) if plant.payload else plant
    base = base_parameters(model if model is not None else unloaded)
    names, groups = parameter_names(plant), parameter_groups(plant)
    pi_unloaded = parameters(unloaded)
    base_true = base.reduce(pi_true)
    base_error = reduce_rows(base, P - pi_true)
    scale = _group_scales(pi_true, groups)
    lead = base.independent
    Yb = path_regressor(run, plant, lead)
    rank, condition, identifiable = path_identifiability(Yb)
    gamma = (getattr(run, "gains", None) or {}).get("K_pi_inv")
    t = np.asarray(run.t, dtype=float)
    return EstimateStudy(
        t=t,
        pi_hat=P,
        pi_true=pi_true,
        pi_unloaded=pi_unloaded,
        names=names,
        groups=groups,
        base=base,
        base_names=base_combinations(base, names),
        base_units=[groups[j][1] for j in lead],
        base_true=base_true,
        base_error=base_error,
        payload=_differs(base_true, base.reduce(pi_unloaded)),
        tau_predicted=predicted_time_constants(run, plant, base, Yb),
        tau_measured=_measured_time_constants(t, base_error, base_true),
        path_rank=rank,
        path_condition=condition,
        path_identifiable=identifiable,
        path_samples=len(Yb),
        scale=scale,
        # each base parameter's: its leading entry's group scale, or its own true value if larger
        base_scale=np.maximum(np.abs(base_true), scale[lead]),
        gamma=None if gamma is None else float(gamma),
        payload_kg=float(plant.payload),
    )


def _estimates_and_plant(run) -> tuple[np.ndarray, Robot, np.ndarray] | None:
    """(pi^ (N, n_par), the plant, its pi) of an adaptive run; None when the run has no
    estimates, fewer than two samples, or does not record a plant that loads, or when the
    estimates do not have one column per parameter of the plant."""
    P = (getattr(run, "logs", None) or {}).get("pi_hat")
    plant = plant_of(run)
    if P is None or plant is None or len(run.t) < 2:
        return None
    P = np.asarray(P, dtype=float)
    pi_true = parameters(plant)
    if P.ndim != 2 or P.shape[1] != len(pi_true):
        return None
    return P, plant, pi_true


def _differs(base_true: np.ndarray, base_other: np.ndarray) -> np.ndarray:
    """(rank,) bool: the base parameters of another pi (the plant without its payload) that
    differ from the true ones by more than :data:`STARTED_RIGHT_TOL` times max(1, |true|)."""
    return np.abs(base_true - base_other) > STARTED_RIGHT_TOL * np.maximum(1.0, np.abs(base_true))


def _group_scales(pi_true: np.ndarray, groups: list[tuple[str, str]]) -> np.ndarray:
    """(n_par,) each entry's group scale: the largest |true value| of its (group, unit) of
    :func:`parameter_groups` (1 where that is zero)."""
    scale = np.ones(len(pi_true))
    for g in set(groups):
        idx = [j for j, gj in enumerate(groups) if gj == g]
        top = float(np.abs(pi_true[idx]).max())
        scale[idx] = top if top > 0.0 else 1.0
    return scale


def _measured_time_constants(
    t: np.ndarray, base_error: np.ndarray, base_true: np.ndarray
) -> np.ndarray:
    """(rank,) [s] from when on each base parameter's error stays within 1/e of its initial
    value (:attr:`EstimateStudy.tau_measured`; NaN if it started right or it ends beyond)."""
    tau_meas = np.full(base_error.shape[1], np.nan)
    for i in range(base_error.shape[1]):
        e = np.abs(base_error[:, i])
        if e[0] <= STARTED_RIGHT_TOL * max(1.0, abs(base_true[i])):
            continue
        level = e[0] / np.e
        k = int(np.flatnonzero(e > level)[-1])  # the last sample above 1/e (e[0] is)
        if k < len(e) - 1:  # it stays within 1/e of its start from between k and k + 1 on
            f = (e[k] - level) / (e[k] - e[k + 1])
            tau_meas[i] = t[k] + f * (t[k + 1] - t[k]) - t[0]
    return tau_meas
