"""The divergence checks of :func:`scara.simulation.simulate`, with their messages.

A run stops with a :class:`~scara.errors.SimulationError` naming the run, the time, the state
and the likely cause when a torque or the state is not finite, a joint is more than half its
range beyond a limit, or the kinetic energy exceeds ``energy_factor`` times the energy at the
velocity limits (:func:`divergence_guard`). The loop runs the cheap compiled test
(:func:`scara.core.kernels.state_ok`) every ``check_every`` control steps and calls
:func:`check_state` only where it fails, and once at the end of the run.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from scara.core import kernels as _kernels
from scara.core.errors import SimulationError
from scara.model.robot import Robot


class DivergenceGuard(NamedTuple):
    """When a run counts as diverged, and what its messages name (:func:`divergence_guard`)."""

    robot: Robot  # the plant: its joint names and limits in the messages
    model: pin.Model
    data: pin.Data  # the plant's workspace (CRBA for the energy)
    lower: np.ndarray  # (nv,) [rad or m] half a joint's range below its lower limit
    upper: np.ndarray  # (nv,) [rad or m] half a joint's range above its upper limit
    e_max: float  # [J] kinetic energy above which the loop is taken as unstable
    energy_factor: float  # e_max over the energy at the velocity limits
    check_every: int  # control steps between two checks
    who: tuple[str, str]  # (run name, controller name)


def divergence_guard(
    robot: Robot,
    q: np.ndarray,
    model: pin.Model,
    data: pin.Data,
    energy_factor: float,
    check_every: int,
    who: tuple[str, str],
) -> DivergenceGuard:
    """The joint bounds (half the range beyond each limit; none for an unlimited joint) and
    ``energy_factor`` times the kinetic energy at the velocity limits (10 where a limit is
    not finite) with the inertia's diagonal at ``q`` (CRBA, in ``data``)."""
    lo, hi = robot.q_lower, robot.q_upper
    span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    B0 = np.diag(pin.crba(model, data, q))
    vlim = np.where(np.isfinite(robot.velocity_limit), robot.velocity_limit, 10.0)
    e_max = energy_factor * 0.5 * float(np.sum(B0 * vlim**2))
    lower, upper = lo - 0.5 * span, hi + 0.5 * span
    return DivergenceGuard(robot, model, data, lower, upper, e_max, energy_factor, check_every, who)


def check_state(
    guard: DivergenceGuard,
    t: np.ndarray,
    k: int,
    q: np.ndarray,
    dq: np.ndarray,
    TAU: np.ndarray,
    Q: np.ndarray,
) -> None:
    """Divergence checks with their messages: torques, finiteness, joint range, energy.

    The state (q, dq) is the plant's at ``t[k]``; the torques checked are those of the
    ``guard.check_every`` steps up to ``k`` (and the one before), TAU and Q the run's logs.

    Raises:
        SimulationError: the first check that fails, naming the run, the time and the state.
    """
    robot, model, data, lower, upper, e_max, energy_factor, check_every, who = guard
    label, ctrl_name = who
    run = f"run {label!r}: "
    window = TAU[max(0, k + 1 - check_every - 1) : k + 1]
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
    far = np.flatnonzero((q < lower) | (q > upper))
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
            f"({energy_factor:g}x the energy at the velocity limits; {state()}); likely cause: an "
            "unstable loop (gains too high for dt) or a model far from the plant"
        )
