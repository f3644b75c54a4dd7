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
``substeps`` classical Runge-Kutta (RK4) steps of ``dt / substeps`` (with
``PlantOptions(rotor_coupling=True)``, ``(B + B_c) ddq = tau - friction(dq) - n(q, dq)``:
:mod:`scara.motion.rotor_coupling`). Plant and controller
model are two Robot objects: the plant may carry a payload or perturbed parameters that the
model does not know.

Failures are reported, not hidden: a non-finite torque or state, a joint more than half its
range beyond a limit, or a kinetic energy above :data:`ENERGY_FACTOR` times the energy at
the velocity limits (checked every :data:`CHECK_EVERY` control steps) stops the run with a
:class:`~scara.errors.SimulationError` naming the time, the state and the likely cause.
Steps outside the joint limits or above the effort limits are counted in the result.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from scara.core.errors import ControllerError, ScaraError, SimulationError, SingularityError
from scara.core.kernels import PLANT_ROWS
from scara.core.progress import bar as progress_bar
from scara.core.progress import on_terminal
from scara.core.validate import as_numbers, check_memory
from scara.model import kinematics as kin
from scara.model.native import NativeModel
from scara.model.robot import Robot, as_robot
from scara.motion.control.base import Controller, compiled_law
from scara.motion.divergence import DivergenceGuard, check_state, divergence_guard
from scara.motion.loop import (
    CHECK_FAILED,
    CHUNK,
    LAW_FAILED,
    compiled_run,
    plant_ok,
    plant_step,
)
from scara.motion.plant import PlantOptions
from scara.motion.rotor_coupling import workspace as rotor_workspace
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
from scara.motion.stiction import scratch as stiction_scratch
from scara.motion.stiction import static_levels

_W_IN, _W_LOSS = PLANT_ROWS.index("w_in"), PLANT_ROWS.index("w_loss")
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
    if hasattr(controller, "expect_sensors"):  # the gain checks see the run's sensors
        controller.expect_sensors(sensors if isinstance(sensors, SensorOptions) else None)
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
    native = _native_plant(plant, guard, rows, dt, substeps, opts.rotor_coupling)
    _loop(controller, guard, native, logs, sensed, _progress(n, progress, label), t)
    check_state(guard, t, n - 1, rows.q, rows.dq, logs.TT[0], logs.Q)
    run = _result(plant, controller, name, label, t, logs, opts, sens, sensed)
    run.energy = {"work_in": rows.S[_W_IN].tolist(), "losses": rows.S[_W_LOSS].tolist()}
    return run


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
    rows["fs"][:] = static_levels(plant)
    for key, value in limits.items():
        rows[key][:] = value
    return _PlantRows(S, *(rows[r] for r in _PlantRows._fields[1:]))


def _progress(n: int, progress: bool | None, label: str):
    """A tqdm bar over the run's n steps if ``progress`` (None: only when stderr is a
    terminal) and stderr is a terminal, else None (no frames in a log)."""
    if progress is None:
        progress = on_terminal()
    return progress_bar(n, label, "step", bool(progress), leave=False, mininterval=0.5)


class _Plant(NamedTuple):
    """The plant's step in compiled code (:func:`scara.motion.loop.plant_step`): the native
    model, the workspace rows, ABA's scratch, the torque, the RK4 steps; the state check's
    bounds and CRBA's scratch."""

    native: NativeModel
    args: tuple  # (nat, h, S, A, tau, substeps, hh, hs, h6, W, B, sticky, R): run_law's `plant`
    checks: tuple  # (check_every, lower, upper, B, e_max): run_law's `checks`


def _native_plant(plant: Robot, guard: DivergenceGuard, rows: _PlantRows, dt: float,
                  substeps: int, rotor_coupling: bool = False) -> _Plant:  # fmt: skip
    R = rotor_workspace(plant, rotor_coupling)  # refuses an arm it cannot model, before work
    native = NativeModel(plant)
    nv = plant.model.nv
    h = dt / substeps
    sticky = bool(np.any(rows.S[PLANT_ROWS.index("fs")] > 0.0))
    args = (native.nat, native.h, rows.S, np.zeros(nv), np.zeros(nv), substeps, 0.5 * h, h,
            h / 6.0, stiction_scratch(nv), np.zeros((nv, nv)), sticky, R)  # fmt: skip
    checks = (CHECK_EVERY, guard.lower, guard.upper, np.zeros((nv, nv)), float(guard.e_max))
    return _Plant(native, args, checks)


def _loop(
    controller: Controller,
    guard: DivergenceGuard,
    native: _Plant,
    logs: _Logs,
    sensed: _Sensed | None,
    bar,
    t: np.ndarray,
) -> None:
    """The run: a compiled law with the plant in one compiled loop (:func:`_compiled`), or a
    controller's Python ``torque`` with the compiled plant step (:func:`_stepped`); errors
    raised inside named after the run."""
    label = guard.who[0]
    law = compiled_law(controller)
    k = [0]  # the step reached, for a controller's error
    try:
        if law is None:
            _stepped(controller, guard, native, logs, sensed, bar, t, k)
        else:
            _compiled(controller, law, guard, native, logs, sensed, bar, t, k)
    except (SimulationError, SingularityError) as exc:  # e.g. a controller's singularity
        if str(exc).startswith(f"run {label!r}"):
            raise
        raise type(exc)(f"run {label!r}: {exc}") from exc
    except (Exception, SystemExit) as exc:  # a controller of the user's may call exit()
        if isinstance(exc, ScaraError) or type(controller).__module__.split(".")[0] == "scara":
            raise  # the package's own: a bug is a bug, an input error already says so
        raise _controller_failed(controller, exc, label, k[0], t[k[0]]) from exc
    finally:
        if bar is not None:
            bar.close()


def _compiled(controller, law, guard, native, logs, sensed, bar, t, k) -> None:
    """The whole run in compiled code, :data:`scara.motion.loop.CHUNK` steps per call (the
    loop returns to Python between two chunks: signals, the progress bar)."""
    fn, ctx = law
    plant, checks = native.args, native.checks
    C, NOISE, QM, DQM, delay = sensed if sensed is not None else _NO_SENSORS
    sensors = (sensed is not None, C, NOISE, QM, DQM, float(t[1] - t[0]), delay)
    n = len(t)
    run = compiled_run(fn, ctx, 0, 0, plant, logs, sensors, checks)
    while k[0] < n:
        k1 = min(n, k[0] + CHUNK)
        k[0], what, code = run(fn, ctx, k[0], k1, plant, logs, sensors, checks)
        if what == LAW_FAILED:
            raise controller.law_error(code, k[0], logs.Q[k[0]])
        if what == CHECK_FAILED:
            _check_failed(guard, t, k[0], native, logs)
            k[0] += 1
        if bar is not None:
            bar.update(k[0] - bar.n)


def _stepped(controller, guard, native, logs, sensed, bar, t, k) -> None:
    """A controller's Python ``torque`` each step, then the compiled plant step: one crossing
    into compiled code per control step."""
    nat, h, S, A, _, substeps, hh, hs, h6, W, Bs, sticky, R = native.args
    check_every, lower, upper, B, e_max = native.checks
    Q, DQ, DDQ, TT, H = logs
    TAU, n, nv, who = TT[0], len(Q), Q.shape[1], guard.who
    sensing, sense = sensed is not None, _sense
    C, NOISE, QM, DQM, delay = sensed if sensed is not None else _NO_SENSORS
    dt = float(t[1] - t[0])
    torque, f64, shape = controller.torque, np.dtype(np.float64), (nv,)
    step, ok = plant_step, plant_ok
    tick = max(1, n // 200)
    for i in range(n):
        k[0] = i
        if sensing:
            j = sense(i, Q, DQ, C, NOISE, QM, DQM, dt, delay)
            tau = torque(i, QM[j], DQM[j])
        else:
            tau = torque(i, Q[i], DQ[i])
        if type(tau) is not np.ndarray or tau.dtype != f64 or tau.shape != shape or i == 0:
            tau = np.ascontiguousarray(checked_torque(tau, nv, who))
        elif not tau.flags.c_contiguous:
            tau = np.ascontiguousarray(tau)
        last = i == n - 1
        step(nat, h, S, A, tau, TT, i, Q, DQ, DDQ, H, substeps, hh, hs, h6, last, W, Bs, sticky,
             R)  # fmt: skip
        if i == n - 1:
            break
        if not ok(nat, h, S, B, TAU, i, check_every, lower, upper, e_max):
            _check_failed(guard, t, i, native, logs)
        if bar is not None and i % tick == 0:
            bar.update(i - bar.n)


def _check_failed(guard: DivergenceGuard, t: np.ndarray, k: int, native: _Plant,
                  logs: _Logs) -> None:  # fmt: skip
    """The cheap check after step k failed: the full check, which raises with its message
    (or lets a borderline state pass)."""
    S = native.args[2]
    check_state(guard, t, k + 1, S[0], S[1], logs.TT[0], logs.Q)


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
