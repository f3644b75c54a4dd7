"""The study's checks before any work, each failure a one-line
:class:`~scara.core.errors.ScenarioError` (or :class:`~scara.core.errors.ResourceError`).

* ``study.dt`` gives at least three samples of the path (:func:`check_samples`), and every
  run's control period at most half the path (:func:`check_control_periods`);
* each ``kinematics.ellipsoid_th2_deg`` is a regular posture of the arm, within its second
  joint's range (:func:`check_regular_postures`, :func:`check_reachable_postures`);
* then, on the controllers' model (:func:`check_study`): the arrays the study will hold
  (:func:`memory_estimate`) fit in the memory limit of
  :func:`scara.core.validate.memory_limit`; the CLIK gains are within their discrete
  stability bounds at ``study.dt`` (``clik.transpose.K``'s needs the arm's link lengths);
  the path is feasible (:func:`check_path_feasible`); every run's controller is built with
  its gains and prepared (:func:`check_gains`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from scara.apps.study_spec import RunSpec, StudyConfig
from scara.core.errors import ScaraError, ScenarioError
from scara.core.validate import check_memory
from scara.motion.trajectory.scenario import one_line

# Floats (8 bytes) per time sample that the study holds at its peak, counted from the code:
TRAJECTORY_SAMPLES = 13  # study._run: t and x, xdot, xddot of the whole path, kept throughout
CLIK_RESULT = 23  # t; q, dq, ddq, x, x_ref (N, 4); manipulability, manipulability_reduced
CLIK_WORKING = 44  # in clik.solve: J_A (N, 4, 4), [x, xdot, xddot] (N, 12), the manipulability
# determinants' temporaries (N, 3, 3) and the time grid
SIM_RESULT = 29  # t; q, dq, ddq, tau, x, x_ref, q_ref (N, 4)
SIM_WORKING = 70  # in simulate: placements H (N, 4, 4), the controller's references on the
# grid (q_d, dq_d, ddq_d, x_d, and its packed copy R), reference_arrays' list of per-step
# tuples (about 10 floats' worth of Python objects per step), the poses' temporaries
# (a controller's per-step logs: Controller.log_columns, e.g. the adaptive law's 48 estimates)


def memory_estimate(cfg: StudyConfig, jobs: int = 1, sweep: bool = True) -> float:
    """Bytes the study's arrays need at their peak, for ``cfg.n_samples`` time samples.

    The study keeps the sampled path, the four CLIK results and every controller result
    until the end; each of the ``jobs`` processes working at the same time holds one run's
    working arrays and (in the control stage) its own copy of the joint reference. The
    count is of float64 arrays only (see the constants above, and each controller's
    :meth:`~scara.control.Controller.log_columns`); fixed-size overheads (the interpreter,
    Numba, figures) are not included.
    """
    runs = cfg.all_runs(sweep)
    logs = [r.controller_class().log_columns(cfg.nv) for r in runs]
    held = TRAJECTORY_SAMPLES + len(cfg.clik) * CLIK_RESULT
    held += sum(SIM_RESULT + n for n in logs)
    busy = max(1, min(int(jobs), len(runs)))
    working = busy * max(CLIK_WORKING, SIM_WORKING + CLIK_RESULT + max(logs, default=0))
    return 8.0 * float(cfg.n_samples) * (held + working)


def path_duration(path_file: Path, src: Path, bare: bool) -> float:
    """Read and build the path scenario; its duration [s]."""
    return float(read_path(path_file, src, bare).trajectory.duration)


def read_path(path_file: Path, src: Path, bare: bool, read: Any = None) -> Any:
    """Read and build the path scenario, once (a
    :class:`~scara.motion.trajectory.scenario.ScenarioFile`: its trajectory, table and
    digest); a failure is a ScenarioError that names ``study.path`` (unless ``bare``).
    ``read``: (table, digest) of the path file already read (a bare trajectory scenario is
    the study file itself), built without reading it again."""
    from scara.motion.trajectory.scenario import ScenarioFile, build_file, load_file

    try:
        if read is not None:
            table, digest = read
            return ScenarioFile(str(path_file), table, digest, build_file(table, path_file))
        return load_file(path_file)
    except ScaraError as exc:
        msg = one_line(str(exc))
        if bare:
            raise ScenarioError(msg) from None
        raise ScenarioError(f"{src}: study.path: {msg}") from None


def check_samples(duration: float, dt: float, src: Path) -> float:
    """``duration / dt``, the path's steps, at least enough for three samples (a run's
    metrics split it in thirds)."""
    steps = duration / dt
    if not steps >= 1.5:  # round(steps) + 1 samples; NaN-safe, no round() of inf
        raise ScenarioError(
            f"{src}: study.dt = {dt:g} s is too long for the path ({duration:g} s: "
            f"{int(round(steps)) + 1} samples); the runs need at least three samples "
            "(their metrics split each run in thirds)"
        )
    return steps


def check_regular_postures(values: list, src: Path) -> None:
    """No ``kinematics.ellipsoid_th2_deg`` is a singular posture (th2 = 0 or 180 deg)."""
    for i, th2 in enumerate(values):
        if abs(math.sin(math.radians(float(th2)))) < 1e-6:  # the force ellipse is unbounded
            raise ScenarioError(
                f"{src}: kinematics.ellipsoid_th2_deg[{i}] = {th2:g} deg is a singular posture "
                "(th2 = 0 or 180 deg: the force ellipse is unbounded); choose one strictly between"
            )


def check_reachable_postures(values: list, model: Any, src: Path) -> None:
    """Each ``kinematics.ellipsoid_th2_deg`` is a posture of the arm: th2 within the second
    joint's range."""
    if model.model.nq < 2:
        return
    lo, hi = (math.degrees(float(v)) for v in (model.q_lower[1], model.q_upper[1]))
    for i, th2 in enumerate(values):
        if not lo <= float(th2) <= hi:
            raise ScenarioError(
                f"{src}: kinematics.ellipsoid_th2_deg[{i}] = {float(th2):g} deg is outside the "
                f"range of {model.joint_names[1]!r}, [{lo:g}, {hi:g}] deg"
            )


def check_rotor_coupling(model: Any, src: Path) -> None:
    """The study's arm can have its rotors' coupling in the plant
    (:func:`scara.model.rotors.coupling_matrix`), checked before any work when a run or
    ``study.rotor_coupling_row`` asks for it.

    Raises:
        ScenarioError: the arm's rotors ride on carriers turning about other axes.
    """
    from scara.model.rotors import coupling_matrix

    try:
        coupling_matrix(model)
    except ScaraError as exc:
        raise ScenarioError(f"{src}: {one_line(str(exc), 400)}") from None


def check_control_periods(runs: Iterable[RunSpec], dt: float, duration: float, src: Path) -> None:
    """Every run's control period is at most half the path (three control samples)."""
    for spec in runs:
        if 2 * spec.substeps * dt > duration:  # fewer than 3 control samples
            raise ScenarioError(
                f"{src}: runs ({spec.name}).control_rate = {1.0 / (spec.substeps * dt):g} Hz: "
                f"the control period ({spec.substeps * dt:g} s) must be at most half the path's "
                f"duration ({duration:g} s)"
            )


def check_study(cfg: StudyConfig, model: Any, jobs: int | None = None, bare: bool = False) -> None:
    """The checks on the controllers' ``model``, in this order: the memory the study needs
    with ``jobs`` worker processes, the CLIK gains' discrete bounds, the path's feasibility
    (``bare``: a trajectory scenario, named without ``study.path``) and every run's gains.

    Raises:
        ResourceError: the study's arrays would not fit in memory.
        ScenarioError: the message names the key or the run.
    """
    src, dt, duration = cfg.source, cfg.dt, cfg.duration
    steps = duration / dt
    what = (
        f"{src}: the study ({duration:g} s at study.dt = {dt:g} s: {steps + 1:.3g} samples "
        f"per run, {len(cfg.clik)} CLIK and {len(cfg.control_runs())} control runs)"
    )
    check_memory(memory_estimate(cfg, jobs or 1), what)
    _check_discrete_bounds(cfg, src)
    _check_transpose_bound(cfg, model, src)
    _check_null_space_weights(cfg, model, src)
    check_path_feasible(cfg, model, bare)
    check_gains(cfg, model)


def _check_discrete_bounds(cfg: StudyConfig, src: Path) -> None:
    """The CLIK schemes' stability bounds that need only the gains and dt (as clik.solve's)."""
    import numpy as np

    from scara.motion.gains import check_first_order_bound, check_second_order_bound

    eye = np.eye(4)
    so = cfg.clik["second_order"]
    checks: list[tuple[str, Callable[..., None], tuple]] = [
        (f"clik.{s}.K", check_first_order_bound, (cfg.clik[s]["K"] * eye, cfg.dt, "K"))
        for s in ("inverse", "pseudoinverse", "pseudoinverse_joint_range")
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


def check_path_feasible(cfg: StudyConfig, model: Any, bare: bool = False) -> None:
    """The study's path checked on ``model`` as the study's trajectory stage does
    (:meth:`~scara.trajectory.Trajectory.check_feasible`: workspace, joint limits, joint
    velocity limits), before any work.

    Raises:
        ScenarioError: names ``study.path``, the time and the segment.
    """
    try:
        cfg.path_trajectory().check_feasible(model)
    except ScaraError as exc:
        msg = one_line(str(exc), 400)
        if bare:
            raise ScenarioError(f"{cfg.source}: {msg}") from None
        raise ScenarioError(f"{cfg.source}: study.path: {msg}") from None


def _check_transpose_bound(cfg: StudyConfig, model: Any, src: Path) -> None:
    """clik.transpose.K against the bound clik.solve checks (it needs the arm's lengths)."""
    import numpy as np

    from scara.model import kinematics as kin
    from scara.motion.gains import check_first_order_bound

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


def _check_null_space_weights(cfg: StudyConfig, model: Any, src: Path) -> None:
    """The pseudoinverse runs' k0 and k_range against the bounds clik.solve checks."""
    from scara.motion.clik import check_null_space_weights as check

    for name, gains in cfg.clik.items():
        if "k0" in gains or "k_range" in gains:
            try:
                check(model, gains, cfg.dt)
            except ScaraError as exc:
                raise ScenarioError(f"{src}: clik.{name}: {one_line(str(exc), 400)}") from None


def check_gains(cfg: StudyConfig, model: Any) -> None:
    """Build every run's controller on ``model`` and run its gain checks at ``cfg.dt``.

    Each controller is constructed with the run's gains (and those of its sweep) and
    prepared on a two-sample grid (a resting joint reference, or the path), which runs the
    same checks as the study's runs do at their start (ranges, Routh-Hurwitz, sampled-data
    stability at ``dt``), without simulating anything.

    Raises:
        ScenarioError: names the run (``runs[2] (adaptive)``).
    """
    import numpy as np

    nv = int(model.model.nv)
    t, ref, traj = _start_grid(cfg, nv)
    index = {r.name: i for i, r in enumerate(cfg.runs)}
    for run in cfg.runs:
        for label, spec in (("", run), *run.sweep_runs().items()):
            where = f"{cfg.source}: runs[{index[run.name]}] ({run.name})"
            if spec is not run:
                where += f" with {label}"  # the sweep's value, "p = 0"
            if spec.disturbance is not None and len(spec.disturbance) != nv:
                raise ScenarioError(
                    f"{where}.disturbance has {len(spec.disturbance)} values; the arm has "
                    f"{nv} joints"
                )
            cls = spec.controller_class()
            try:
                mid = 0.5 * (model.q_lower + model.q_upper)
                q_mid = np.where(np.isfinite(mid), mid, 0.0)
                spec.plant_options().arrays(model, q_mid, cfg.dt, 1)
            except ScaraError as exc:
                raise ScenarioError(f"{where}.plant: {one_line(str(exc), 400)}") from None
            try:
                period = cfg.dt * spec.substeps  # [s] the control period: the sensors' step
                samples = int(round(cfg.duration / period)) + 1  # as simulate() counts them
                spec.sensor_options().arrays(model, samples, period)
            except ScaraError as exc:
                raise ScenarioError(f"{where}.sensors: {one_line(str(exc), 400)}") from None
            try:
                _start(cls, spec, model, ref, traj, t)
            except ScaraError as exc:
                raise ScenarioError(f"{where}: {one_line(str(exc), 400)}") from None
            except Exception as exc:  # a plug-in's own bug, named as such
                raise ScenarioError(
                    f"{where}: the controller {spec.controller!r} failed to start: "
                    f"{type(exc).__name__}: {one_line(str(exc), 300)}"
                ) from None


def _start_grid(cfg: StudyConfig, nv: int) -> tuple[Any, Any, Any]:
    """(t, joint reference, path) on which :func:`check_gains` prepares each controller: two
    samples, a resting joint reference and the study's path."""
    import numpy as np

    from scara.motion.clik import ClikResult

    t = np.array([0.0, cfg.dt])
    rest, pose = np.zeros((2, nv)), np.zeros((2, 4))
    ref = ClikResult(scheme=cfg.reference_scheme, t=t, q=rest, dq=rest, ddq=rest, x=pose,
                     x_ref=pose, manipulability=np.zeros(2),
                     manipulability_reduced=np.zeros(2))  # fmt: skip
    return t, ref, cfg.path_trajectory()


def _start(cls: type, spec: RunSpec, model: Any, ref: Any, traj: Any, t: Any) -> None:
    """Build the run's controller on a copy of ``model`` and prepare it (its gain checks)."""
    ctrl = cls(model.copy(), **spec.gains)  # the study goes on with model
    ctrl.expect_sensors(spec.sensor_options())
    ctrl.prepare(ref if cls.reference_kind == "joint" else traj, t)


def seed_gain_refusals(cfg: StudyConfig, model: Any) -> dict[str, str]:
    """The runs of :meth:`~scara.apps.study_spec.StudyConfig.seed_gain_runs` whose seed gains
    the controller's own checks refuse on this study's sensors and ``dt`` (a delay can make a
    gain the seed study accepts sampled-data unstable): run name -> the one-line reason. Such
    a run is not run again; the report says why."""
    t, ref, traj = _start_grid(cfg, int(model.model.nv))
    out = {}
    for name, spec in cfg.seed_gain_runs(include_refused=True).items():
        try:
            _start(spec.controller_class(), spec, model, ref, traj, t)
        except ScaraError as exc:
            out[name] = one_line(str(exc), 2000)  # shown under the table, whole
    return out
