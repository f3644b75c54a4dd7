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
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from scara.core.errors import ControllerError, ScaraError, SimulationError, SingularityError
from scara.core.kernels import (
    PLANT_ROWS,
    net_torque,
    plant_hold,
    plant_stage,
    plant_update,
    state_ok,
)
from scara.core.validate import as_numbers, check_memory
from scara.model import kinematics as kin
from scara.model.robot import Robot, as_robot
from scara.motion.control.base import Controller
from scara.motion.divergence import DivergenceGuard, check_state, divergence_guard
from scara.motion.plant import PlantOptions
from scara.motion.run_result import RUN_KEYS, SimResult  # noqa: F401 (RUN_KEYS: as before)
from scara.motion.sensors import SensorOptions
from scara.motion.sensors import sense as _sense
from scara.motion.sim_arguments import (  # noqa: F401 (MAX_SUBSTEPS, SIM_COLUMNS: as before)
    MAX_SUBSTEPS,
    SIM_COLUMNS,
    checked_arguments,
    checked_options,
    checked_outputs,
    checked_torque,
    initial_state,
)

ENERGY_FACTOR = 100.0
CHECK_EVERY = 10  # control steps between divergence checks (10 ms at 1 kHz)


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
    args = checked_arguments(
        plant, controller, reference, dt, duration, substeps, q0, dq0, progress, name, disturbance
    )
    label, dt, substeps, n = args.label, args.dt, args.substeps, args.n
    t = np.arange(n) * dt
    controller.prepare(reference, t)
    q, dq = initial_state(plant, controller, args.q0, args.dq0, q0_offset, label)
    model, data = plant.model, plant.model.createData()
    who = (label, controller.name)  # the run and the controller, for messages
    guard = divergence_guard(plant, q, model, data, ENERGY_FACTOR, CHECK_EVERY, who)
    opts, limits, sens = checked_options(plant, plant_options, sensors, q, dt, substeps)
    sensed = _sensors(sens, plant, n, dt, label)
    logs = _logs(n, model.nv, q, dq)
    controller.bind_plant_log(logs.TT)  # what the plant applies, as the run goes
    rows = _plant_rows(plant, q, dq, args.d_ext, limits)
    steps = _steps(n, progress, label)
    _loop(controller, guard, rows, logs, sensed, steps, t, dt, substeps)
    check_state(guard, t, n - 1, rows.q, rows.dq, logs.TT[0], logs.Q)
    return _result(plant, controller, name, label, t, logs, opts, sens, sensed)


class _Logs(NamedTuple):
    """The arrays a run logs, one row per control step (n rows)."""

    Q: np.ndarray  # (n, nv) plant positions
    DQ: np.ndarray  # (n, nv) plant velocities
    DDQ: np.ndarray  # (n, nv) plant accelerations
    TT: np.ndarray  # (2, n, nv) the torque applied (TAU) and commanded (TCMD), one array
    H: np.ndarray  # (n, 4, 4) end-effector placements at Q[k]


class _Sensed(NamedTuple):
    """What the sensors need in the loop (:func:`scara.sensors.sense`)."""

    C: np.ndarray  # (SENSOR_ROWS, nv) constants
    NOISE: np.ndarray  # (n, nv) the noise of each step
    QM: np.ndarray  # (n, nv) measured positions
    DQM: np.ndarray  # (n, nv) measured velocities
    delay: int  # [steps]


#: what the loop holds for the sensors when the controller reads the true state (never read)
_EMPTY = np.empty((0, 0))
_NO_SENSORS = _Sensed(_EMPTY, _EMPTY, _EMPTY, _EMPTY, 0)


class _PlantRows(NamedTuple):
    """The plant workspace S (rows :data:`scara.core.kernels.PLANT_ROWS`) and views of the rows
    that Pinocchio reads: the state and the RK4 stages."""

    S: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau_net: np.ndarray
    q2: np.ndarray
    v2: np.ndarray
    q3: np.ndarray
    v3: np.ndarray
    q4: np.ndarray
    v4: np.ndarray


def _sensors(sens: SensorOptions, plant: Robot, n: int, dt: float, label: str) -> _Sensed | None:
    """The sensors' arrays for ``n`` steps, or None when the controller reads the true state."""
    if not sens.active:
        return None
    nv = plant.model.nv
    check_memory(8.0 * n * 3 * nv, f"run {label!r}: the sensors' {n} measurements")
    C, NOISE = sens.arrays(plant, n, dt)
    return _Sensed(C, NOISE, np.zeros((n, nv)), np.zeros((n, nv)), int(sens.delay))


def _logs(n: int, nv: int, q: np.ndarray, dq: np.ndarray) -> _Logs:
    """The run's logs, zero but for the initial state (q, dq) in row 0; H empty."""
    Q, DQ, DDQ = (np.zeros((n, nv)) for _ in range(3))
    TT = np.zeros((2, n, nv))
    Q[0], DQ[0] = q, dq
    return _Logs(Q, DQ, DDQ, TT, np.empty((n, 4, 4)))


def _plant_rows(
    plant: Robot, q: np.ndarray, dq: np.ndarray, d_ext: np.ndarray, limits: dict
) -> _PlantRows:
    """The plant's vectors, rows of one workspace: the state (q, dq), the disturbance, the
    friction and the limits (:meth:`scara.plant.PlantOptions.arrays`)."""
    S = np.zeros((len(PLANT_ROWS), plant.model.nv))
    rows = dict(zip(PLANT_ROWS, S))
    rows["q"][:], rows["dq"][:], rows["d_ext"][:] = q, dq, d_ext
    rows["fv"][:], rows["fc"][:] = plant.viscous_friction, plant.coulomb_friction
    for key, value in limits.items():
        rows[key][:] = value
    return _PlantRows(S, *(rows[r] for r in _PlantRows._fields[1:]))


def _steps(n: int, progress: bool | None, label: str) -> Iterable[int]:
    """range(n), in a tqdm bar if ``progress`` (None: only when stderr is a terminal)."""
    steps = range(n)
    if progress is None:
        progress = sys.stderr.isatty()
    if progress:
        from tqdm import tqdm

        steps = tqdm(steps, desc=label, unit="step", mininterval=0.5, leave=False)
    return steps


def _loop(
    controller: Controller,
    guard: DivergenceGuard,
    rows: _PlantRows,
    logs: _Logs,
    sensed: _Sensed | None,
    steps: Iterable[int],
    t: np.ndarray,
    dt: float,
    substeps: int,
) -> None:
    """The hot loop: the controller's torque held over each step (ZOH), ``substeps`` RK4 steps
    of the plant, the logs filled in place; divergence checked every :data:`CHECK_EVERY` steps."""
    plant, model, data, lower, upper, e_max, _, _, who = guard
    S, q, dq, tau_net, q2, v2, q3, v3, q4, v4 = rows
    Q, DQ, DDQ, TT, H = logs
    TAU, n, nv, label = TT[0], len(Q), Q.shape[1], who[0]
    sensing, sense = sensed is not None, _sense
    C, NOISE, QM, DQM, delay = sensed if sensed is not None else _NO_SENSORS  # read if sensing
    h = dt / substeps
    hh, h6 = 0.5 * h, h / 6.0
    # ABA in Pinocchio's WORLD convention also leaves the joint placements in data (and was
    # a little faster than LOCAL here): the logged pose then costs one frame placement
    aba, world, place = pin.aba, pin.Convention.WORLD, pin.updateFramePlacement
    hold, net, stage, update = plant_hold, net_torque, plant_stage, plant_update
    torque, fid, f64, shape = controller.torque, plant.ee_frame_id, np.dtype(np.float64), (nv,)
    placement = data.oMf[fid]  # a live view: the placement at Q[k] after place()
    # Hot loop: the controller sees the logged rows Q[k], DQ[k]; the plant state lives in q, dq.
    # No per-step checks beyond the logs (see check_state, every CHECK_EVERY steps). The try
    # costs nothing per step; it puts the run's name into a divergence raised inside.
    k = 0
    try:
        if sensing:
            j = sense(0, Q, DQ, C, NOISE, QM, DQM, dt, delay)
            tau = checked_torque(torque(0, QM[j], DQM[j]), nv, who)
        else:
            tau = checked_torque(torque(0, Q[0], DQ[0]), nv, who)
        for k in steps:
            if k:
                if sensing:
                    j = sense(k, Q, DQ, C, NOISE, QM, DQM, dt, delay)
                    tau = torque(k, QM[j], DQM[j])
                else:
                    tau = torque(k, Q[k], DQ[k])
                if type(tau) is not np.ndarray or tau.dtype != f64 or tau.shape != shape:
                    tau = checked_torque(tau, nv, who)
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
            if k % CHECK_EVERY == CHECK_EVERY - 1 and not state_ok(
                TAU, k + 1 - CHECK_EVERY, k + 1, S, lower, upper, pin.crba(model, data, q), e_max
            ):
                check_state(guard, t, k + 1, q, dq, TAU, Q)
    except (SimulationError, SingularityError) as exc:  # e.g. a controller's singularity
        if str(exc).startswith(f"run {label!r}"):
            raise
        raise type(exc)(f"run {label!r}: {exc}") from exc
    except (Exception, SystemExit) as exc:  # a controller of the user's may call exit()
        if isinstance(exc, ScaraError) or type(controller).__module__.split(".")[0] == "scara":
            raise  # the package's own: a bug is a bug, an input error already says so
        raise _controller_failed(controller, exc, label, k, t[k]) from exc


def _controller_failed(
    controller: Controller, exc: BaseException, label: str, k: int, t_k: float
) -> ControllerError:
    """The error for an exception a user's controller raised at step ``k`` (time t_k [s])."""
    cls = type(controller)
    return ControllerError(
        f"run {label!r}: the controller {cls.__module__}:{cls.__qualname__} raised "
        f"{type(exc).__name__} at step {k} (t = {t_k:.4g} s): {exc}"
    )


def _result(
    plant: Robot,
    controller: Controller,
    name: str,
    label: str,
    t: np.ndarray,
    logs: _Logs,
    opts: PlantOptions,
    sens: SensorOptions,
    sensed: _Sensed | None,
) -> SimResult:
    """The run's result from its logs: the poses, the controller's reference, logs and gains,
    the limit counts and what ran (the plant, its options, the sensors)."""
    Q, DQ, DDQ, TT, H = logs
    TAU, TCMD = TT
    n, nv = Q.shape
    X = poses_from_placements(plant, Q, H)
    x_ref, q_ref = controller.reference_arrays()
    controller_logs, gains = checked_outputs(controller, n, label)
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
        joint_limit_steps=np.sum((Q < plant.q_lower) | (Q > plant.q_upper), axis=0),
        torque_limit_steps=np.sum(np.abs(TCMD) > plant.effort_limit, axis=0),
        tau_cmd=TCMD,
        plant_options=opts.describe(),
        plant={"urdf": str(plant.urdf_path), "payload": float(plant.payload)},
        q_meas=None if sensed is None else sensed.QM,
        dq_meas=None if sensed is None else sensed.DQM,
        sensors={} if sensed is None else sens.describe(),
        logs=controller_logs,
        name=name or controller.name,
        controller=controller.name,
        gains=gains,
        title=str(getattr(controller, "title", "") or ""),
    )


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
