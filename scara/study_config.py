"""The study scenario (TOML): which path, which gains, which runs.

A study file has the tables ``[study]``, ``[kinematics]``, ``[clik.<scheme>]`` and
``[control.*]`` of ``scenarios/seed_study.toml``; any table or key left out takes the seed
study's value. A trajectory scenario (a file with ``waypoints``) is accepted too: it is run
with the seed study's settings.

Everything is checked before any work, each failure a one-line :class:`ScenarioError` that
names the key (``control.robust.kp``):

* the schema is the seed study itself: a key the seed does not have is refused with the
  allowed keys; a value must have the type of the seed's value (a table, a number, a
  non-empty list of numbers, a string; a boolean is never a number);
* numbers must be finite and in their range (:data:`POSITIVE`, :data:`NONNEGATIVE`);
* ``study.dt`` must give at least three samples and be no finer than :data:`MIN_DT`;
  ``study.payload`` is at most :data:`MAX_PAYLOAD`;
* the path scenario (``study.path``) is read, built and checked on the controllers' model
  (workspace, joint limits, joint velocity limits: :func:`check_path_feasible`);
* the CLIK gains against their discrete stability bounds at ``study.dt`` (also
  ``clik.transpose.K``, whose bound needs the arm's link lengths) and the controllers' gains
  (:func:`check_gains`);
* the arrays the study will hold (see :func:`memory_estimate`) must fit in the memory
  limit of :func:`scara.validate.memory_limit`, else a :class:`~scara.errors.ResourceError`
  gives the estimate and the limit.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scara import data as shipped_data
from scara.errors import ScaraError, ScenarioError
from scara.trajectory.scenario import number, one_line, read_toml, show
from scara.validate import check_memory

SEED_STUDY = shipped_data.path(shipped_data.SEED_STUDY)  # in the package: scara/data/scenarios
SCHEMES = ("inverse", "transpose", "pseudoinverse", "second_order")
MIN_DT = 1e-6  # [s] a control or CLIK step finer than 1 us is a typing error, not a study
MAX_PAYLOAD = 1000.0  # [kg] beyond any SCARA: a larger study.payload is a typing error
POSITIVE = {
    "study.dt",
    "clik.inverse.K",
    "clik.transpose.K",
    "clik.pseudoinverse.K",
    "clik.second_order.KP",
    "clik.second_order.KD",
    "control.robust.kp",
    "control.robust.kd",
    "control.robust.eps",
    "control.robust.p",
    "control.robust.p_sweep",
    "control.adaptive.lam",
    "control.adaptive.kd",
    "control.adaptive.gamma",
    "control.operational_space.kp",
    "control.operational_space.kd",
}
NONNEGATIVE = {
    "study.payload",
    "clik.pseudoinverse.k0",
    "control.robust.rho",
    "control.operational_space.ki",
}
CHOICES = {"control.reference": SCHEMES}

# Floats (8 bytes) per time sample that the study holds at its peak, counted from the code:
TRAJECTORY_SAMPLES = 13  # study._run: t and x, xdot, xddot of the whole path, kept throughout
CLIK_RESULT = 23  # t; q, dq, ddq, x, x_ref (N, 4); manipulability, manipulability_reduced
CLIK_WORKING = 44  # in clik.solve: J_A (N, 4, 4), [x, xdot, xddot] (N, 12), the manipulability
# determinants' temporaries (N, 3, 3) and the time grid
SIM_RESULT = 29  # t; q, dq, ddq, tau, x, x_ref, q_ref (N, 4)
SIM_WORKING = 70  # in simulate: placements H (N, 4, 4), the controller's references on the
# grid (q_d, dq_d, ddq_d, x_d, and its packed copy R), reference_arrays' list of per-step
# tuples (about 10 floats' worth of Python objects per step), the poses' temporaries
LOGS = {"robust": 1, "adaptive": 48, "operational_space": 4}  # per-step controller logs
# (adaptive: the 48 estimated parameters of the 4-joint arm)


@dataclass(frozen=True)
class StudyConfig:
    name: str
    path_file: Path
    dt: float
    payload: float
    ellipsoid_th2_deg: list[float]
    clik: dict[str, dict[str, Any]]
    reference_scheme: str
    robust: dict[str, Any]
    adaptive: dict[str, Any]
    operational_space: dict[str, Any]
    source: Path
    duration: float = 0.0  # [s] of the path
    n_samples: int = 0  # time samples of every run: round(duration / dt) + 1

    def control_runs(self, sweep: bool = True) -> dict[str, str]:
        """Controller runs of the study, name -> controller (with ``sweep`` the P sweep's)."""
        from scara import study_runs

        tasks = study_runs.control_tasks(self, sweep=sweep)
        return {name: args[1] for name, (_, args) in tasks.items()}


def memory_estimate(cfg: StudyConfig, jobs: int = 1, sweep: bool = True) -> float:
    """Bytes the study's arrays need at their peak, for ``cfg.n_samples`` time samples.

    The study keeps the sampled path, the four CLIK results and every controller result
    until the end; each of the ``jobs`` processes working at the same time holds one run's
    working arrays and (in the control stage) its own copy of the joint reference. The
    count is of float64 arrays only (see the constants above); fixed-size overheads (the
    interpreter, Numba, figures) are not included.
    """
    runs = cfg.control_runs(sweep)
    held = TRAJECTORY_SAMPLES + len(SCHEMES) * CLIK_RESULT
    held += sum(SIM_RESULT + LOGS.get(kind, 0) for kind in runs.values())
    busy = max(1, min(int(jobs), len(runs)))
    working = busy * max(CLIK_WORKING, SIM_WORKING + CLIK_RESULT + max(LOGS.values()))
    return 8.0 * float(cfg.n_samples) * (held + working)


def load_study(
    path: str | Path | None = None, jobs: int | None = None, model: Any = None
) -> StudyConfig:
    """Read a study (or trajectory) scenario; missing settings take the seed study's.

    Every value is checked here, before any work (see the module docstring); ``jobs`` (the
    worker processes) enters the memory estimate, and the controllers are built on
    ``model`` (the controllers' Robot; default the reference SCARA, as the study uses) and
    their gains checked at ``study.dt`` (:func:`check_gains`).

    Raises:
        ScenarioError: a bad file, key, type or value; the message names the key.
        ResourceError: the study's arrays would not fit in memory.
    """
    seed = read_toml(SEED_STUDY, "scenario")
    src = Path(path) if path is not None else SEED_STUDY
    data = read_toml(src, "scenario")
    if "waypoints" in data:  # a bare trajectory scenario
        merged = copy.deepcopy(seed)
        path_file = src
    else:
        merged = _checked(data, seed, "", src)
        rel = merged["study"]["path"]
        path_file = (src.parent / rel).resolve()
    st = merged["study"]
    ctrl = merged["control"]
    if float(st["payload"]) > MAX_PAYLOAD:
        raise ScenarioError(
            f"{src}: study.payload = {st['payload']:g} kg is above the {MAX_PAYLOAD:g} kg allowed"
        )
    if float(st["dt"]) < MIN_DT:
        raise ScenarioError(f"{src}: study.dt = {st['dt']:g} s is below the {MIN_DT:g} s allowed")
    for key in ("eps", "p_sweep"):
        labels = [f"{float(v):g}" for v in ctrl["robust"][key]]
        dup = sorted({v for v in labels if labels.count(v) > 1})
        if dup:
            raise ScenarioError(f"{src}: control.robust.{key} repeats the value(s) {dup}")
    duration = _path_duration(path_file, src, "waypoints" in data)
    dt = float(st["dt"])
    steps = duration / dt
    if not steps >= 1.5:  # round(steps) + 1 samples; NaN-safe, no round() of inf
        raise ScenarioError(
            f"{src}: study.dt = {dt:g} s is too long for the path ({duration:g} s: "
            f"{int(round(steps)) + 1} samples); the runs need at least three samples "
            "(their metrics split each run in thirds)"
        )
    for i, th2 in enumerate(merged["kinematics"]["ellipsoid_th2_deg"]):
        if abs(math.sin(math.radians(float(th2)))) < 1e-6:  # the force ellipse is unbounded
            raise ScenarioError(
                f"{src}: kinematics.ellipsoid_th2_deg[{i}] = {th2:g} deg is a singular posture "
                "(th2 = 0 or 180 deg: the force ellipse is unbounded); choose one strictly between"
            )
    cfg = StudyConfig(
        name=str(st["name"]),
        path_file=path_file,
        dt=dt,
        payload=float(st["payload"]),
        ellipsoid_th2_deg=[float(v) for v in merged["kinematics"]["ellipsoid_th2_deg"]],
        clik={s: {k: float(v) for k, v in merged["clik"][s].items()} for s in SCHEMES},
        reference_scheme=ctrl["reference"],
        robust=_floats(ctrl["robust"]),
        adaptive=_floats(ctrl["adaptive"]),
        operational_space=_floats(ctrl["operational_space"]),
        source=src,
        duration=duration,
        n_samples=int(round(min(steps, 2.0**62))) + 1,
    )
    what = (
        f"{src}: the study ({duration:g} s at study.dt = {dt:g} s: {steps + 1:.3g} samples "
        f"per run, {len(SCHEMES)} CLIK and {len(cfg.control_runs())} control runs)"
    )
    check_memory(memory_estimate(cfg, jobs or 1), what)
    _check_discrete_bounds(cfg, src)
    if model is None:
        from scara.robot import load_robot

        model = load_robot()
    _check_transpose_bound(cfg, model, src)
    check_path_feasible(cfg, model, "waypoints" in data)
    check_gains(cfg, model)
    return cfg


def check_slotine_li_gains(lam: Any, kd: Any, b_min: Any, dt: float) -> None:
    """The Slotine-Li loop's sampled-data stability estimate at ``dt``, with Lambda.

    With the model matched, ``B (ddq_r - ddq) + KD sigma = 0`` (Coriolis terms left out), and
    ``sigma = e' + Lambda e``, ``ddq_r = ddq_d + Lambda e'``: per joint ``e'' + (KD / B_ii +
    Lambda) e' + (KD Lambda / B_ii) e = 0``. Its effective acceleration-level gains, at the
    smallest diagonal inertia B_ii (the largest gains), go through the robust controller's
    check (:func:`scara.control.base.check_acceleration_gains`: the torque held over ``dt``,
    the same margin). The controller's own check covers KD alone; this one adds Lambda, which
    otherwise shows only as a diverging run.

    Raises:
        GainError: names the joint's effective gains and the largest stable value.
    """
    import numpy as np

    from scara.control.base import check_acceleration_gains

    lam, kd, b = (np.asarray(v, dtype=float) for v in (lam, kd, b_min))
    with np.errstate(over="ignore", invalid="ignore"):
        kp_eff = kd * lam / b
        kd_eff = kd / b + lam
    check_acceleration_gains(
        kp_eff,
        kd_eff,
        dt,
        "adaptive controller (effective gains KD Lambda / B_ii, KD / B_ii + Lambda)",
    )


def check_path_feasible(cfg: StudyConfig, model: Any, bare: bool = False) -> None:
    """The study's path checked on ``model`` as the study's trajectory stage does
    (:meth:`~scara.trajectory.Trajectory.check_feasible`: workspace, joint limits, joint
    velocity limits), before any work.

    Raises:
        ScenarioError: names ``study.path``, the time and the segment.
    """
    from scara.trajectory import load as load_trajectory

    try:
        load_trajectory(cfg.path_file).check_feasible(model)
    except ScaraError as exc:
        msg = one_line(str(exc), 400)
        if bare:
            raise ScenarioError(f"{cfg.source}: {msg}") from None
        raise ScenarioError(f"{cfg.source}: study.path: {msg}") from None


def _check_transpose_bound(cfg: StudyConfig, model: Any, src: Path) -> None:
    """clik.transpose.K against the bound clik.solve checks (it needs the arm's lengths)."""
    import numpy as np

    from scara import kinematics as kin
    from scara.gains import check_first_order_bound

    try:
        geo = kin.geometry(model)
    except ScaraError:
        return  # not a SCARA: clik.solve names the reason
    jmax2 = (geo.a1 + geo.a2) ** 2 + geo.a2**2 + 1.0 + 3.0  # as clik.solve: ||J_A||^2 bound
    try:
        check_first_order_bound(
            cfg.clik["transpose"]["K"] * np.eye(4),
            cfg.dt * jmax2,
            "K",
            note=f"with ||J_A||^2 <= {jmax2:.3g}",
        )
    except ScaraError as exc:
        raise ScenarioError(f"{src}: clik.transpose.K: {one_line(str(exc), 400)}") from None


def check_gains(cfg: StudyConfig, model: Any) -> None:
    """Build every controller of the study on ``model`` and run its gain checks at ``cfg.dt``.

    Each controller is constructed with the study's gains and prepared on a two-sample grid
    (a resting joint reference, or the path), which runs the same checks as the study's
    runs do at their start (ranges, Routh-Hurwitz, sampled-data stability at ``dt``),
    without simulating anything.

    Raises:
        ScenarioError: names the table (``control.robust``) and the run.
    """
    import numpy as np

    from scara import study_runs
    from scara.clik import ClikResult
    from scara.control import AdaptiveController, OperationalSpaceController, RobustController
    from scara.trajectory import load as load_trajectory

    t = np.array([0.0, cfg.dt])
    rest = np.zeros((2, int(model.model.nv)))
    pose = np.zeros((2, 4))
    ref = ClikResult(
        scheme=cfg.reference_scheme,
        t=t,
        q=rest,
        dq=rest,
        ddq=rest,
        x=pose,
        x_ref=pose,
        manipulability=np.zeros(2),
        manipulability_reduced=np.zeros(2),
    )
    traj = load_trajectory(cfg.path_file)
    classes = {
        "robust": RobustController,
        "adaptive": AdaptiveController,
        "operational_space": OperationalSpaceController,
    }
    for _, args in study_runs.control_tasks(cfg, sweep=True).values():
        name, kind, kwargs = args
        try:
            ctrl = classes[kind](model, **kwargs)
            ctrl.prepare(traj if kind == "operational_space" else ref, t)
            if kind == "adaptive":
                check_slotine_li_gains(ctrl.lam, ctrl.kd, ctrl.b_min, cfg.dt)
        except ScaraError as exc:
            raise ScenarioError(
                f"{cfg.source}: control.{kind} (run {name}): {one_line(str(exc), 400)}"
            ) from None


def _path_duration(path_file: Path, src: Path, bare: bool) -> float:
    """Read and build the path scenario; its duration [s]."""
    from scara.trajectory import load as load_trajectory

    try:
        return float(load_trajectory(path_file).duration)
    except ScaraError as exc:
        msg = one_line(str(exc))
        if bare:
            raise ScenarioError(msg) from None
        raise ScenarioError(f"{src}: study.path: {msg}") from None


def _floats(table: dict[str, Any]) -> dict[str, Any]:
    return {k: [float(x) for x in v] if isinstance(v, list) else v for k, v in table.items()}


def _check_discrete_bounds(cfg: StudyConfig, src: Path) -> None:
    """The CLIK schemes' stability bounds that need only the gains and dt (as clik.solve's)."""
    import numpy as np

    from scara.gains import check_first_order_bound, check_second_order_bound

    eye = np.eye(4)
    so = cfg.clik["second_order"]
    checks: list[tuple[str, Callable[..., None], tuple]] = [
        (f"clik.{s}.K", check_first_order_bound, (cfg.clik[s]["K"] * eye, cfg.dt, "K"))
        for s in ("inverse", "pseudoinverse")
    ]
    checks.append(
        (
            "clik.second_order.KP/KD",
            check_second_order_bound,
            (so["KP"] * eye, so["KD"] * eye, cfg.dt),
        )
    )
    for key, check, args in checks:
        try:
            check(*args)
        except ScaraError as exc:
            raise ScenarioError(f"{src}: {key}: {one_line(str(exc), 400)}") from None


def _checked(value: Any, default: Any, key: str, src: Path) -> Any:
    """``value`` checked against the seed's ``default`` (types, ranges), defaults filled in."""
    where = key or "the study file"
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise ScenarioError(f"{src}: {where} must be a table, got {_kind(value)}")
        unknown = sorted(set(value) - set(default))
        if unknown:
            name = f"{key}.{unknown[0]}" if key else unknown[0]
            allowed = ", ".join(sorted(default))
            raise ScenarioError(f"{src}: unknown key {name!r}; allowed here: {allowed}")
        out = copy.deepcopy(default)
        for k, v in value.items():
            out[k] = _checked(v, default[k], f"{key}.{k}" if key else k, src)
        return out
    if isinstance(default, list):
        if not isinstance(value, list):
            raise ScenarioError(f"{src}: {key} must be a list of numbers, got {_kind(value)}")
        if not value:
            raise ScenarioError(f"{src}: {key} must be a non-empty list of numbers")
        if len(value) > 100:
            raise ScenarioError(f"{src}: {key} has {len(value)} entries, at most 100 allowed")
        return [_number(v, f"{key}[{i}]", key, src) for i, v in enumerate(value)]
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ScenarioError(f"{src}: {key} must be a string, got {_kind(value)}")
        if not value.strip():
            raise ScenarioError(f"{src}: {key} must not be empty")
        if key in CHOICES and value not in CHOICES[key]:
            raise ScenarioError(
                f"{src}: {key} must be one of {', '.join(CHOICES[key])}, got {value!r}"
            )
        return value
    return _number(value, key, key, src)


def _number(value: Any, where: str, key: str, src: Path) -> float:
    return number(
        value, f"{src}: {where}", positive=key in POSITIVE, nonnegative=key in NONNEGATIVE
    )


def _kind(value: Any) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"a list {show(value)}"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, str):
        return f"a string {show(value)}"
    if isinstance(value, int | float):
        return f"a number ({show(value)})"
    return f"{type(value).__name__} {show(value)}"
