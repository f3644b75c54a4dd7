"""Fixed-step closed-loop simulation of a plant (a Robot) under a controller.

Example::

    >>> import scara
    >>> from scara import clik, simulation
    >>> from scara.control import ComputedTorqueController, RobustController
    >>> robot = scara.load_robot()  # the controllers' model
    >>> traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    >>> ref = clik.solve(robot, traj, "second_order", dt=1e-3, duration=0.5)
    >>> plant = scara.load_robot(payload=3.0)  # a payload the model does not know
    >>> for ctrl in (ComputedTorqueController(robot), RobustController(robot, eps=0.005)):
    ...     run = simulation.simulate(plant, ctrl, ref, dt=1e-3, duration=0.5)
    ...     error = run.metrics()["max_position_error_m"]  # [m]
    ...     print(ctrl.name, run.q.shape, f"{error * 1e3:.0f} mm")
    computed_torque (501, 4) 11 mm
    robust (501, 4) 4 mm

The controller is sampled every ``dt`` and its torque held constant over the step (zero-order
hold). The plant ``ddq = ABA(q, dq, tau - friction(dq))`` is integrated over each step with
``substeps`` classical Runge-Kutta (RK4) steps of ``dt / substeps``. Plant and controller
model are two Robot objects: the plant may carry a payload or perturbed parameters that the
model does not know.

Failures are reported, not hidden: a non-finite torque or state, a joint more than half its
range beyond a limit, or a kinetic energy above :data:`ENERGY_FACTOR` times the energy at
the velocity limits (checked every :data:`CHECK_EVERY` control steps) stops the run with a
:class:`~scara.errors.SimulationError` naming the time, the state and the likely cause.
Steps outside the joint limits or above the effort limits are counted in the result.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from scara.core import kernels as _kernels
from scara.core.errors import (
    ControllerError,
    InputError,
    ScaraError,
    SimulationError,
    SingularityError,
)
from scara.core.io import json_safe
from scara.core.validate import (
    as_int,
    as_numbers,
    as_positions,
    as_scalar,
    as_torques,
    as_vector,
    check_memory,
)
from scara.model import kinematics as kin
from scara.model.robot import Robot, as_robot
from scara.motion.control.base import Controller
from scara.motion.plant import PlantOptions
from scara.motion.runfile import load_npz, save_npz
from scara.motion.sensors import SensorOptions
from scara.motion.sensors import sense as _sense

RUN_KEYS = ("t", "q", "dq", "ddq", "tau", "x", "x_ref")
ENERGY_FACTOR = 100.0
CHECK_EVERY = 10  # control steps between divergence checks (10 ms at 1 kHz)
#: float64 values per control step that simulate allocates besides the controller's:
#: Q, DQ, DDQ, TAU and q_ref (nv each) are counted apart; the placements H (16), t (1),
#: the poses X and their temporaries (8)
SIM_COLUMNS = 16 + 1 + 8
#: RK4 substeps per control step at most: dt / 1000 is far below where RK4's error
#: (h^4) meets double precision at any sensible dt
MAX_SUBSTEPS = 1000


@dataclass
class SimResult:
    """A closed-loop run.

    Attributes:
        t: (N,) [s].  q, dq, ddq: (N, nv) plant state and acceleration.
        tau: (N, nv) torque applied over [t_k, t_k+1) [N m, N] (saturated: scara.plant).
        tau_cmd: (N, nv) torque the controller commanded (None in an older run file: then
            taken as ``tau``).
        x: (N, 4) pose reached.  x_ref: (N, 4) desired pose.
        q_ref: (N, nv) joint reference (NaN for operational-space control).
        effort_limit: (nv,) from the plant's URDF.
        joint_limit_steps, torque_limit_steps: (nv,) how many steps were outside the joint
            limits / commanded above the effort limits.
        logs: the controller's extra arrays (e.g. ``pi_hat``).
        name, controller, gains: labels for reports.
        plant_options: the plant's limits (:meth:`scara.plant.PlantOptions.describe`).
        plant: which plant ran: ``{"urdf": path, "payload": kg}`` (rebuild it with
            ``scara.load_robot(urdf, payload=payload)``); empty in an older run file.
        q_meas, dq_meas: (N, nv) what the controller measured, with sensors
            (:class:`scara.sensors.SensorOptions`, described in ``sensors``); else None.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    x: np.ndarray
    x_ref: np.ndarray
    q_ref: np.ndarray
    effort_limit: np.ndarray
    joint_limit_steps: np.ndarray
    torque_limit_steps: np.ndarray
    logs: dict[str, np.ndarray] = field(default_factory=dict)
    name: str = ""
    controller: str = ""
    gains: dict = field(default_factory=dict)
    tau_cmd: np.ndarray | None = None
    plant_options: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)
    q_meas: np.ndarray | None = None
    dq_meas: np.ndarray | None = None
    sensors: dict = field(default_factory=dict)
    title: str = ""  # the controller in words, recorded as text (a replay imports nothing)

    def error(self) -> np.ndarray:
        """(N, 4) pose error x_ref - x (orientation wrapped)."""
        return kin._pose_error(self.x_ref, self.x)

    def metrics(self) -> dict[str, object]:
        """Tracking errors, joint error, peak torque against the limit, chattering."""
        e = self.error()
        ep = np.linalg.norm(e[:, :3], axis=1)
        span = float(self.t[-1] - self.t[0]) or 1.0
        out: dict[str, object] = {
            "max_position_error_m": float(ep.max()),
            "rms_position_error_m": float(np.sqrt(np.mean(ep**2))),
            "max_orientation_error_rad": float(np.abs(e[:, 3]).max()),
            "final_position_error_m": float(ep[-1]),
            "peak_torque": np.abs(self.tau).max(axis=0).tolist(),
            "effort_limit": self.effort_limit.tolist(),
            "peak_torque_fraction_of_limit": (
                np.abs(self.tau).max(axis=0) / self.effort_limit
            ).tolist(),
            "torque_variation_per_s": (
                np.abs(np.diff(self.tau, axis=0)).sum(axis=0) / span
            ).tolist(),
            "joint_limit_steps": self.joint_limit_steps.tolist(),
            "torque_limit_steps": self.torque_limit_steps.tolist(),
        }
        cmd = self.tau if self.tau_cmd is None else self.tau_cmd
        saturated = np.sum(cmd != self.tau, axis=0)
        out["saturated_steps"] = saturated.tolist()
        out["saturated_fraction"] = (saturated / len(self.t)).tolist()
        out["peak_commanded_torque"] = np.abs(cmd).max(axis=0).tolist()
        dt = np.diff(self.t)
        out["torque_squared_integral"] = float(np.sum(self.tau[:-1] ** 2 * dt[:, None]))
        if np.all(np.isfinite(self.q_ref)):
            out["max_joint_error"] = np.abs(self.q_ref - self.q).max(axis=0).tolist()
        return out

    def save(self, path) -> None:
        import json

        arrays = {k: getattr(self, k) for k in RUN_KEYS + ("q_ref", "effort_limit")}
        arrays["joint_limit_steps"] = self.joint_limit_steps
        arrays["torque_limit_steps"] = self.torque_limit_steps
        for key in ("tau_cmd", "q_meas", "dq_meas"):
            if getattr(self, key) is not None:
                arrays[key] = getattr(self, key)
        meta = {"name": self.name, "controller": self.controller, "gains": self.gains}
        if self.title:
            meta["title"] = self.title
        if self.plant_options:
            meta["plant_options"] = self.plant_options
        if self.plant:
            meta["plant"] = self.plant
        if self.sensors:
            meta["sensors"] = self.sensors
        arrays["meta"] = np.array(json.dumps(meta))
        for k, v in self.logs.items():
            arrays[f"log_{k}"] = v
        save_npz(path, arrays)

    @classmethod
    def load(cls, path) -> SimResult:
        """Read a run written by :meth:`save`, checked (scara.runfile.RUN_SCHEMA).

        Raises:
            RunFileError: the file is missing, corrupt or not a sound run (names the array).
        """
        import json

        from scara.core.errors import RunFileError

        a = load_npz(path, RUN_KEYS + ("tau", "meta"))
        meta = json.loads(str(a["meta"]))  # a JSON object: checked by load_npz
        for key, kind in (("name", str), ("controller", str), ("title", str), ("gains", dict),
                          ("plant_options", dict), ("plant", dict),
                          ("sensors", dict)):  # fmt: skip
            if key in meta and not isinstance(meta[key], kind):
                raise RunFileError(f"{path}: array 'meta': {key!r} must be a {kind.__name__}")
        nv = a["q"].shape[1]
        return cls(
            t=a["t"],
            q=a["q"],
            dq=a["dq"],
            ddq=a["ddq"],
            tau=a["tau"],
            x=a["x"],
            x_ref=a["x_ref"],
            q_ref=a.get("q_ref", np.full_like(a["q"], np.nan)),
            effort_limit=a.get("effort_limit", np.full(nv, np.inf)),
            joint_limit_steps=a.get("joint_limit_steps", np.zeros(nv, int)),
            torque_limit_steps=a.get("torque_limit_steps", np.zeros(nv, int)),
            logs={k[4:]: v for k, v in a.items() if k.startswith("log_")},
            name=meta.get("name", ""),
            controller=meta.get("controller", ""),
            gains=meta.get("gains", {}),
            tau_cmd=a.get("tau_cmd"),
            plant_options=meta.get("plant_options", {}),
            plant=meta.get("plant", {}),
            q_meas=a.get("q_meas"),
            dq_meas=a.get("dq_meas"),
            sensors=meta.get("sensors", {}),
            title=meta.get("title", ""),
        )


def simulate(
    plant: Robot,
    controller: Controller,
    reference: object,
    dt: float = 1e-3,
    duration: float | None = None,
    substeps: int = 1,
    q0: np.ndarray | None = None,
    dq0: np.ndarray | None = None,
    progress: bool | None = None,
    name: str = "",
    disturbance: np.ndarray | None = None,
    plant_options: PlantOptions | None = None,
    sensors: SensorOptions | None = None,
    q0_offset: np.ndarray | None = None,
) -> SimResult:
    """Run ``controller`` on ``plant`` along ``reference`` with control step ``dt`` [s].

    Args:
        reference: what the controller tracks (a ClikResult or a Trajectory), or None for
            controllers without one.
        duration: simulated time [s]; default the reference's duration.
        substeps: RK4 plant steps per control step.
        q0, dq0: initial plant state; default the controller's (the reference start, at rest).
        progress: show a tqdm bar; default only when stderr is a terminal.
        disturbance: constant external joint torque (nv,) acting on the plant, unknown to the
            controller [N m, N].
        name: the run's name, in the progress bar, the result and every error message.
        plant_options: actuator saturation (on by default), torque rate limit, hard stops
            (:class:`scara.plant.PlantOptions`).
        sensors: what the controller measures (:class:`scara.sensors.SensorOptions`:
            quantisation, noise, filtered velocity, delay); default the true state.
        q0_offset: added to the initial position (``q0`` or the controller's) [rad or m]:
            a campaign's error in the initial state; the reference is unchanged.

    Raises:
        InputError: a wrong argument (type, shape, non-finite), a plant with other joints
            than the controller's model, or a reference of the wrong type.
        NotScaraError: a pose-based controller (or one built for a SCARA) on another arm.
        ResourceError: the run's arrays would not fit in memory.
        GainError: gains the sampled loop cannot keep stable at this ``dt``.
        SimulationError, SingularityError: the run diverged (naming the run, time, state).
    """
    plant = as_robot(plant, "plant")
    label, dt, substeps, n, q_start, dq_start, d_ext = _checked_arguments(
        plant, controller, reference, dt, duration, substeps, q0, dq0, progress, name, disturbance
    )
    nv = plant.model.nv
    t = np.arange(n) * dt
    controller.prepare(reference, t)
    q_init, dq_init = controller.initial_state()
    q = np.array(q_init if q_start is None else q_start, dtype=float)
    dq = np.array(dq_init if dq_start is None else dq_start, dtype=float)
    if q0_offset is not None:
        q = q + as_vector(q0_offset, plant.model.nv, "q0_offset")
    model, data = plant.model, plant.model.createData()
    if (
        q.shape != (nv,)
        or dq.shape != (nv,)
        or not (np.isfinite(q).all() and np.isfinite(dq).all())
    ):
        raise InputError(
            f"run {label!r}: the initial state must be {nv} finite positions and velocities, "
            f"got q0 = {q.tolist()}, dq0 = {dq.tolist()}"
        )
    lo, hi = plant.q_lower, plant.q_upper
    span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    bounds = (lo - 0.5 * span, hi + 0.5 * span)
    B0 = np.diag(pin.crba(model, data, q))
    vlim = np.where(np.isfinite(plant.velocity_limit), plant.velocity_limit, 10.0)
    e_max = ENERGY_FACTOR * 0.5 * float(np.sum(B0 * vlim**2))

    opts = PlantOptions() if plant_options is None else plant_options
    if not isinstance(opts, PlantOptions):
        raise InputError(
            f"plant_options must be a scara.plant.PlantOptions, got {type(opts).__name__}"
        )
    limits = opts.arrays(plant, q, dt, substeps)
    sens = SensorOptions() if sensors is None else sensors
    if not isinstance(sens, SensorOptions):
        raise InputError(
            f"sensors must be a scara.sensors.SensorOptions, got {type(sens).__name__}"
        )
    sensing = sens.active
    if sensing:
        check_memory(8.0 * n * 3 * nv, f"run {label!r}: the sensors' {n} measurements")
        C, NOISE = sens.arrays(plant, n, dt)
        QM, DQM = np.zeros((n, nv)), np.zeros((n, nv))
        delay, sense = int(sens.delay), _sense
    Q, DQ, DDQ = (np.zeros((n, nv)) for _ in range(3))
    TT = np.zeros((2, n, nv))  # the torque applied (TAU) and commanded (TCMD), one array
    TAU, TCMD = TT
    Q[0], DQ[0] = q, dq
    controller.bind_plant_log(TT)  # what the plant applies, as the run goes
    h = dt / substeps
    hh, h6 = 0.5 * h, h / 6.0
    # the plant's vectors, rows of one workspace (scara._kernels.PLANT_ROWS), and views of them
    S = np.zeros((len(_kernels.PLANT_ROWS), nv))
    rows = dict(zip(_kernels.PLANT_ROWS, S))
    rows["q"][:], rows["dq"][:], rows["d_ext"][:] = q, dq, d_ext
    rows["fv"][:], rows["fc"][:] = plant.viscous_friction, plant.coulomb_friction
    for key, value in limits.items():
        rows[key][:] = value
    q, dq, tau_net, q2, v2, q3, v3, q4, v4 = (
        rows[r] for r in ("q", "dq", "tau_net", "q2", "v2", "q3", "v3", "q4", "v4")
    )
    # ABA in Pinocchio's WORLD convention also leaves the joint placements in data (and was
    # a little faster than LOCAL here): the logged pose then costs one frame placement
    aba, world, place, torque = (
        pin.aba,
        pin.Convention.WORLD,
        pin.updateFramePlacement,
        controller.torque,
    )
    fid = plant.ee_frame_id
    placement, H = data.oMf[fid], np.empty((n, 4, 4))  # a live view; the placements at Q[k]
    hold, net, stage, update = (
        _kernels.plant_hold,
        _kernels.net_torque,
        _kernels.plant_stage,
        _kernels.plant_update,
    )
    steps = range(n)
    if progress is None:
        progress = sys.stderr.isatty()
    if progress:
        from tqdm import tqdm

        steps = tqdm(steps, desc=label, unit="step", mininterval=0.5, leave=False)
    f64, shape, ctrl = np.dtype(np.float64), (nv,), controller.name
    who = (label, ctrl)  # the run and the controller, for messages
    # Hot loop: the controller sees the logged rows Q[k], DQ[k]; the plant state lives in q, dq.
    # No per-step checks beyond the logs (see _check_state, every CHECK_EVERY steps). The try
    # costs nothing per step; it puts the run's name into a divergence raised inside.
    k = 0
    try:
        if sensing:
            j = sense(0, Q, DQ, C, NOISE, QM, DQM, dt, delay)
            tau = _as_torque(torque(0, QM[j], DQM[j]), nv, who)
        else:
            tau = _as_torque(torque(0, Q[0], DQ[0]), nv, who)
        for k in steps:
            if k:
                if sensing:
                    j = sense(k, Q, DQ, C, NOISE, QM, DQM, dt, delay)
                    tau = torque(k, QM[j], DQM[j])
                else:
                    tau = torque(k, Q[k], DQ[k])
                if type(tau) is not np.ndarray or tau.dtype != f64 or tau.shape != shape:
                    tau = _as_torque(tau, nv, who)
            hold(S, tau, TT, k)
            a1 = aba(model, data, q, dq, tau_net, world)
            place(model, data, fid)
            H[k] = placement.homogeneous
            if k == n - 1:
                DDQ[k] = a1
                break
            for sub in range(substeps):
                if sub:
                    net(S, 1)
                    a1 = aba(model, data, q, dq, tau_net, world)
                stage(S, a1, hh, 2, DDQ, -1 if sub else k)
                a2 = aba(model, data, q2, v2, tau_net, world)
                stage(S, a2, hh, 3, DDQ, -1)
                a3 = aba(model, data, q3, v3, tau_net, world)
                stage(S, a3, h, 4, DDQ, -1)
                update(S, aba(model, data, q4, v4, tau_net, world), h6, Q, DQ, k + 1)
            if k % CHECK_EVERY == CHECK_EVERY - 1:
                if not _kernels.state_ok(
                    TAU, k + 1 - CHECK_EVERY, k + 1, S, *bounds, pin.crba(model, data, q), e_max
                ):
                    _check_state(plant, t, k + 1, q, dq, TAU, Q, bounds, e_max, model, data, who)
    except (SimulationError, SingularityError) as exc:  # e.g. a controller's singularity
        if str(exc).startswith(f"run {label!r}"):
            raise
        raise type(exc)(f"run {label!r}: {exc}") from exc
    except (Exception, SystemExit) as exc:  # a controller of the user's may call exit()
        cls = type(controller)
        if isinstance(exc, ScaraError) or cls.__module__.split(".")[0] == "scara":
            raise  # the package's own: a bug is a bug, an input error already says so
        raise ControllerError(
            f"run {label!r}: the controller {cls.__module__}:{cls.__qualname__} raised "
            f"{type(exc).__name__} at step {k} (t = {t[k]:.4g} s): {exc}"
        ) from exc
    _check_state(plant, t, n - 1, q, dq, TAU, Q, bounds, e_max, model, data, who)

    X = poses_from_placements(plant, Q, H)
    x_ref, q_ref = controller.reference_arrays()
    logs, gains = _checked_outputs(controller, n, label)
    return SimResult(
        t=t,
        q=Q,
        dq=DQ,
        ddq=DDQ,
        tau=TAU,
        x=X,
        x_ref=x_ref,
        q_ref=np.full((n, nv), np.nan) if q_ref is None else q_ref,
        effort_limit=plant.effort_limit.copy(),
        joint_limit_steps=np.sum((Q < lo) | (Q > hi), axis=0),
        torque_limit_steps=np.sum(np.abs(TCMD) > plant.effort_limit, axis=0),
        tau_cmd=TCMD,
        plant_options=opts.describe(),
        plant={"urdf": str(plant.urdf_path), "payload": float(plant.payload)},
        q_meas=QM if sensing else None,
        dq_meas=DQM if sensing else None,
        sensors=sens.describe() if sensing else {},
        logs=logs,
        name=name or controller.name,
        controller=controller.name,
        gains=gains,
        title=str(getattr(controller, "title", "") or ""),
    )


def _checked_outputs(controller: Controller, n: int, label: str) -> tuple[dict, dict]:
    """The controller's :meth:`~Controller.logs` and :meth:`~Controller.gains` at the end of
    a run, checked: logs a mapping of names to float arrays of ``n`` rows (one per logged
    step, as the run file needs), gains JSON data (a report writes them).

    Raises:
        ControllerError: one line naming the run, the controller's class and what is wrong.
    """

    cls = type(controller)
    who = f"run {label!r}: controller {cls.__module__}:{cls.__qualname__}"
    gains = controller.gains()
    if not isinstance(gains, dict):
        raise ControllerError(f"{who}: gains() returned a {type(gains).__name__}, not a dict")
    try:
        json_safe(gains, path="gains()")
    except ScaraError as exc:
        raise ControllerError(f"{who}: {exc}") from None
    logs = controller.logs()
    if not isinstance(logs, dict):
        raise ControllerError(f"{who}: logs() returned a {type(logs).__name__}, not a dict")
    out = {}
    for key, value in logs.items():
        if not (isinstance(key, str) and key.isidentifier()):
            raise ControllerError(f"{who}: logs() key {key!r} is not a name (letters, digits, _)")
        try:
            a = np.asarray(value)
        except (TypeError, ValueError):  # a ragged list
            a = np.asarray(None)
        if a.dtype.kind not in "biuf":
            raise ControllerError(
                f"{who}: logs()[{key!r}] is {type(value).__name__} {a.dtype}, not numbers"
            )
        if a.ndim == 0 or a.shape[0] != n:
            raise ControllerError(
                f"{who}: logs()[{key!r}] has shape {a.shape}; its first axis must be the run's "
                f"{n} logged steps"
            )
        if a.size and not np.any(np.isfinite(a)):
            raise ControllerError(f"{who}: logs()[{key!r}] holds no finite number")
        if np.any(np.isinf(a)):
            raise ControllerError(f"{who}: logs()[{key!r}] holds an infinite value")
        out[key] = a
    return out, gains


def _checked_arguments(
    plant: Robot,
    controller: object,
    reference: object,
    dt: object,
    duration: object,
    substeps: object,
    q0: object,
    dq0: object,
    progress: object,
    name: object,
    disturbance: object,
) -> tuple[str, float, int, int, np.ndarray | None, np.ndarray | None, np.ndarray]:
    """:func:`simulate`'s arguments checked before any work, and the plant against the
    controller's model; the run's memory estimated and refused above the limit.

    Returns:
        (label, dt, substeps, n steps, q0 or None, dq0 or None, disturbance).
    """
    if not isinstance(controller, Controller):
        raise InputError(
            "controller must be a scara.control.Controller (e.g. RobustController(model)), "
            f"got {type(controller).__name__}"
        )
    if not isinstance(name, str):
        raise InputError(f"name must be a string, got {type(name).__name__}")
    if progress is not None and not isinstance(progress, bool | np.bool_):
        raise InputError(f"progress must be True, False or None, got {progress!r}")
    label = name or controller.name
    dt = as_scalar(dt, "dt", positive=True, unit="s")
    substeps = as_int(substeps, "substeps", minimum=1)
    if substeps > MAX_SUBSTEPS:
        raise InputError(f"substeps must be at most {MAX_SUBSTEPS}, got {substeps}")
    if duration is None:
        duration = _reference_duration(reference)
        if duration is None:
            raise InputError(
                "duration must be given: the reference "
                f"({type(reference).__name__}) has no duration"
            )
    duration = as_scalar(duration, "duration", positive=True, unit="s")
    steps_f = duration / dt
    if steps_f < 0.5:
        raise InputError(f"duration {duration:g} s is shorter than one step dt = {dt:g} s")
    nv = plant.model.nv
    controller.check_plant(plant)  # before any work: the arm the controller was built for
    columns = 6 * nv + SIM_COLUMNS + controller.columns_per_step()
    check_memory(
        8.0 * (steps_f + 1) * columns,
        f"run {label!r} ({duration:g} s at dt = {dt:g} s, {steps_f + 1:.3g} steps)",
    )
    n = int(round(steps_f)) + 1
    try:
        q_start = None if q0 is None else as_positions(q0, nv, "q0").copy()
        dq_start = None if dq0 is None else as_numbers(dq0, (nv,), "dq0")
    except InputError as exc:
        raise InputError(f"initial state: {exc}") from None
    d_ext = np.zeros(nv) if disturbance is None else as_torques(disturbance, nv, "disturbance")
    return label, dt, substeps, n, q_start, dq_start, d_ext


def _reference_duration(reference: object) -> float | None:
    """The reference's duration [s]: a Trajectory's, or the last time of a ClikResult."""
    duration = getattr(reference, "duration", None)
    if duration is None and hasattr(reference, "t"):
        t = np.asarray(reference.t)
        duration = float(t[-1]) if t.ndim == 1 and t.size and t.dtype.kind in "iuf" else None
    return duration


def _as_torque(tau: object, nv: int, who: tuple[str, str]) -> np.ndarray:
    """A controller's torque as a contiguous float array (nv,), or a SimulationError.

    Non-finite values pass: the divergence checks report them with the time and state.
    """
    label, ctrl = who
    try:
        a = np.asarray(tau)
    except (TypeError, ValueError):  # a ragged list
        a = np.asarray(None)
    if a.dtype.kind not in "iuf" or a.shape != (nv,):
        got = f"shape {a.shape}" if a.dtype.kind in "iuf" else f"{type(tau).__name__} {tau!r:.40}"
        raise SimulationError(
            f"run {label!r}: {ctrl} returned a torque of {got}; expected ({nv},) numbers"
        )
    return np.ascontiguousarray(a, dtype=float)


def poses(robot: Robot, Q: np.ndarray) -> np.ndarray:
    """(N, 4) poses [x, y, z, phi] of a SCARA along the configurations Q (NaN for other arms)."""
    Q = as_numbers(Q, (None, as_robot(robot).nq), "Q")
    check_memory(8.0 * len(Q) * 30, f"poses of {len(Q)} configurations")
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    placement = data.oMf[fid]  # a live view of the frame's placement in data
    H = np.empty((len(Q), 4, 4))
    fk, update = pin.forwardKinematics, pin.updateFramePlacement
    for k in range(len(Q)):
        fk(model, data, Q[k])
        update(model, data, fid)
        H[k] = placement.homogeneous
    return poses_from_placements(robot, Q, H)


def poses_from_placements(robot: Robot, Q: np.ndarray, H: np.ndarray) -> np.ndarray:
    """(N, 4) poses from the end-effector placements H (N, 4, 4) at Q (NaN for other arms),
    by :func:`scara.kinematics.pose_from_homogeneous`."""
    try:
        heading = np.array(kin.heading_coefficients(robot))
    except ScaraError:
        return np.full((len(Q), 4), np.nan)
    X = np.empty((len(Q), 4))
    kin.poses_from_homogeneous(np.ascontiguousarray(H), np.ascontiguousarray(Q), heading, X)
    return X


def _check_state(robot, t, k, q, dq, TAU, Q, bounds, e_max, model, data, who) -> None:
    """Divergence checks with their messages: torques, finiteness, joint range, energy.

    The simulator calls it every CHECK_EVERY steps where the compiled ``state_ok`` fails,
    and at the end of the run. ``who`` = (run name, controller name), named in each message.
    """
    label, ctrl_name = who
    run = f"run {label!r}: "
    window = TAU[max(0, k + 1 - CHECK_EVERY - 1) : k + 1]
    if not np.isfinite(window).all():
        bad = ~np.isfinite(TAU[: k + 1]).all(axis=1)
        j = int(np.argmax(bad))
        raise SimulationError(
            f"{run}t = {t[j]:.3f} s: {ctrl_name} returned torque {TAU[j].tolist()}; expected finite "
            f"values (state q = {np.round(Q[j], 4).tolist()}); likely cause: a singular or "
            "unstable controller"
        )

    def state() -> str:
        return f"q = {np.round(q, 4).tolist()}, dq = {np.round(dq, 4).tolist()}"

    if not (np.isfinite(q).all() and np.isfinite(dq).all()):
        raise SimulationError(
            f"{run}t = {t[k]:.3f} s: the state is not finite ({state()}); likely cause: an unstable gain "
            "for this control step, or a too-large dt"
        )
    far = np.flatnonzero((q < bounds[0]) | (q > bounds[1]))
    if far.size:
        i = int(far[0])
        raise SimulationError(
            f"{run}t = {t[k]:.3f} s: joint {robot.joint_names[i]!r} at {q[i]:.4g}, far beyond its limits "
            f"[{robot.q_lower[i]:.4g}, {robot.q_upper[i]:.4g}] ({state()}); likely cause: the "
            "controller diverged or the reference leaves the workspace"
        )
    energy = _kernels.kinetic_energy(pin.crba(model, data, q), dq)
    if energy > e_max:
        raise SimulationError(
            f"{run}t = {t[k]:.3f} s: kinetic energy {energy:.4g} J exceeds {e_max:.4g} J "
            f"({ENERGY_FACTOR:g}x the energy at the velocity limits; {state()}); likely cause: an "
            "unstable loop (gains too high for dt) or a model far from the plant"
        )
