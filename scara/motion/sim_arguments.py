"""The checks of :func:`scara.simulation.simulate` around its loop: its arguments before any
work, the initial state and the plant's options, a controller's torque of the wrong type or
shape, and the controller's logs and gains at the end of a run.

Each raises one line naming the run and what is wrong: an
:class:`~scara.errors.InputError` for an argument, a :class:`~scara.errors.SimulationError`
for a torque the loop cannot use, a :class:`~scara.errors.ControllerError` for a
controller's outputs.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from scara.core.errors import ControllerError, InputError, ScaraError, SimulationError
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
from scara.model.robot import Robot
from scara.motion.control.base import Controller
from scara.motion.plant import PlantOptions
from scara.motion.sensors import SensorOptions

#: float64 values per control step that simulate allocates besides the controller's:
#: Q, DQ, DDQ, TAU and q_ref (nv each) are counted apart; the placements H (16), t (1),
#: the poses X and their temporaries (8)
SIM_COLUMNS = 16 + 1 + 8
#: RK4 substeps per control step at most: dt / 1000 is far below where RK4's error
#: (h^4) meets double precision at any sensible dt
MAX_SUBSTEPS = 1000


class Arguments(NamedTuple):
    """:func:`~scara.simulation.simulate`'s arguments, checked (:func:`checked_arguments`)."""

    label: str  # the run's name in messages: ``name`` or the controller's
    dt: float  # [s] control step
    substeps: int  # RK4 plant steps per control step
    n: int  # logged steps, the start and the end included
    q0: np.ndarray | None  # (nv,) initial position, or None: the controller's
    dq0: np.ndarray | None  # (nv,) initial velocity, or None: the controller's
    d_ext: np.ndarray  # (nv,) constant external torque [N m, N]


def checked_arguments(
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
) -> Arguments:
    """:func:`~scara.simulation.simulate`'s arguments checked before any work, and the plant
    against the controller's model; the run's memory estimated and refused above the limit.

    Raises:
        InputError: an argument of the wrong type or value (named), or a plant with other
            joints than the controller's model (:meth:`~Controller.check_plant`).
        NotScaraError: a controller built for a SCARA on another arm.
        ResourceError: the run's arrays would not fit in memory.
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
        duration = reference_duration(reference)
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
    return Arguments(label, dt, substeps, n, q_start, dq_start, d_ext)


def reference_duration(reference: object) -> float | None:
    """The reference's duration [s]: a Trajectory's, or the last time of a ClikResult."""
    duration = getattr(reference, "duration", None)
    if duration is None and hasattr(reference, "t"):
        t = np.asarray(reference.t)
        duration = float(t[-1]) if t.ndim == 1 and t.size and t.dtype.kind in "iuf" else None
    return duration


def initial_state(
    plant: Robot,
    controller: Controller,
    q_start: np.ndarray | None,
    dq_start: np.ndarray | None,
    q0_offset: object,
    label: str,
) -> tuple[np.ndarray, np.ndarray]:
    """The plant's initial (q, dq): ``q_start``, ``dq_start`` or the controller's
    (:meth:`~Controller.initial_state`), ``q0_offset`` added to q; checked finite, (nv,) each.

    Raises:
        InputError: names the run and the state.
    """
    nv = plant.model.nv
    q_init, dq_init = controller.initial_state()
    q = np.array(q_init if q_start is None else q_start, dtype=float)
    dq = np.array(dq_init if dq_start is None else dq_start, dtype=float)
    if q0_offset is not None:
        q = q + as_vector(q0_offset, plant.model.nv, "q0_offset")
    if (
        q.shape != (nv,)
        or dq.shape != (nv,)
        or not (np.isfinite(q).all() and np.isfinite(dq).all())
    ):
        raise InputError(
            f"run {label!r}: the initial state must be {nv} finite positions and velocities, "
            f"got q0 = {q.tolist()}, dq0 = {dq.tolist()}"
        )
    return q, dq


def checked_options(
    plant: Robot,
    plant_options: object,
    sensors: object,
    q: np.ndarray,
    dt: float,
    substeps: int,
) -> tuple[PlantOptions, dict[str, np.ndarray], SensorOptions]:
    """(plant options, their arrays at the initial position ``q``, sensor options): the
    defaults for None, each checked in this order.

    Raises:
        InputError: an option of the wrong type, or a value :meth:`PlantOptions.arrays`
            refuses.
    """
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
    return opts, limits, sens


def checked_torque(tau: object, nv: int, who: tuple[str, str]) -> np.ndarray:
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


def plugin_label(cls: type, run: str) -> str:
    """``run 'r': controller module:Class``, how the end-of-run checks name what failed."""
    return f"run {run!r}: controller {cls.__module__}:{cls.__qualname__}"


def checked_json(value: object, what: str, who: str) -> dict:
    """``value`` (what a controller's ``what``, e.g. ``gains()``, returned) if it is a dict of
    JSON data, else a one-line :class:`ControllerError` naming ``who``, ``what`` and the key."""
    if not isinstance(value, dict):
        raise ControllerError(f"{who}: {what} returned a {type(value).__name__}, not a dict")
    try:
        json_safe(value, path=what)
    except ScaraError as exc:
        raise ControllerError(f"{who}: {exc}") from None
    return value


def checked_outputs(controller: Controller, n: int, label: str) -> tuple[dict, dict]:
    """The controller's :meth:`~Controller.logs` and :meth:`~Controller.gains` at the end of
    a run, checked: logs a mapping of names to float arrays of ``n`` rows (one per logged
    step, as the run file needs), gains JSON data (a report writes them).

    Raises:
        ControllerError: one line naming the run, the controller's class and what is wrong.
    """

    who = plugin_label(type(controller), label)
    gains = checked_json(controller.gains(), "gains()", who)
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
