"""Drive sizing: the cycle time as one joint's gear reduction varies, its motor held.

A motor is its peak torque tau_m = effort limit / k_r, its top speed w_m = velocity limit
x k_r, its rotor inertia I_m and its motor-side viscous friction f_m. With the reduction
k_r' = f k_r the joint gets the effort limit f x effort, the velocity limit velocity / f,
the armature k_r'^2 I_m = f^2 x armature and the viscous friction k_r'^2 f_m = f^2 x F_v;
its Coulomb friction (joint side, from the URDF) stays. The inertia ratio is the load
inertia seen at the motor, (B_jj - armature) / k_r^2, over the rotor inertia I_m (for the
prismatic quill a mass through the screw's k_r in rad/m), its largest value over the cycle.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from scara.core.errors import ScaraError
from scara.model.robot import Robot
from scara.motion.timing_optimal import OptimalTiming

RANGE = (0.5, 2.0)  # the reduction's factors swept, against the URDF's
FLAT = 1e-3  # cycle times within this fraction of the shortest count as equally short


def with_reduction(robot: Robot, j: int, factor: float) -> Robot:
    """A copy of ``robot`` whose joint ``j`` has ``factor`` times its gear reduction, its
    motor held (module docstring)."""
    out = robot.copy()
    out.gear_ratio[j] *= factor
    out.effort_limit[j] *= factor
    out.velocity_limit[j] /= factor
    out.viscous_friction[j] *= factor**2
    arm = np.array(out.model.armature, dtype=float)
    arm[j] *= factor**2
    out.model.armature = arm
    out.data = out.model.createData()
    return out


def inertia_ratios(robot: Robot, timing: OptimalTiming, n: int = 200) -> np.ndarray:
    """(nq,) the largest load-to-rotor inertia ratio of each joint over the cycle."""
    t = np.linspace(0.0, timing.duration, n)
    q, _, _ = timing.joint_motion(t)
    arm = np.asarray(robot.model.armature, dtype=float)
    diag = np.array([np.diag(pin.crba(robot.model, robot.data, qk)) for qk in q])
    load = (diag - arm) / robot.gear_ratio**2
    return load.max(axis=0) / robot.rotor_inertia


def sweep(robot: Robot, timing: OptimalTiming, solve: Callable[[Robot], float], points: int = 9,
          progress: Callable[[str], None] | None = None) -> list[dict[str, Any]]:  # fmt: skip
    """Per joint: the cycle time at ``points`` reductions from 0.5 to 2 times the URDF's
    (geometric steps, 1 among them for an odd count), the best reduction, the inertia ratio.

    ``solve(robot)`` is the cycle time of an arm; a reduction at which no timing is
    feasible (the quill cannot hold the payload) has time None and its reason.
    """
    factors = np.geomspace(*RANGE, points)
    ratios = inertia_ratios(robot, timing)
    out = []
    for j, name in enumerate(robot.joint_names):
        times: list[float | None] = []
        reasons: list[str | None] = []
        for f in factors:
            try:
                times.append(float(solve(with_reduction(robot, j, float(f)))))
                reasons.append(None)
            except ScaraError as exc:
                times.append(None)
                reasons.append(str(exc))
        best_t, best_f = _best(times, factors)
        out.append({
            "joint": name,
            "gear_ratio": float(robot.gear_ratio[j]),
            "factors": factors.tolist(),
            "gear_ratios": (factors * robot.gear_ratio[j]).tolist(),
            "cycle_time_s": times,
            "infeasible_reason": reasons,
            "best_factor": None if best_f is None else float(best_f),
            "best_cycle_time_s": best_t,
            "inertia_ratio": float(ratios[j]),
        })  # fmt: skip
        if progress is not None:
            progress(f"gear sweep of {name}: best {best_f and round(best_f, 3)} x k_r")
    return out


def _best(times: list[float | None], factors: np.ndarray) -> tuple[float | None, float | None]:
    """The shortest time and its factor; among factors within :data:`FLAT` of the shortest
    time, the one closest to the URDF's (a flat curve says: leave this joint as it is)."""
    ok = [(t, float(f)) for t, f in zip(times, factors) if t is not None]
    if not ok:
        return None, None
    t_min = min(t for t, _ in ok)
    near = [(abs(np.log(f)), t, f) for t, f in ok if t <= t_min * (1.0 + FLAT)]
    _, t, f = min(near)
    return t, f


def first_to_change(rows: list[dict[str, Any]], cycle_time: float) -> dict[str, Any] | None:
    """The joint whose best reduction gains the most cycle time, with the gain [s]."""
    gains = [(cycle_time - r["best_cycle_time_s"], r) for r in rows
             if r["best_cycle_time_s"] is not None]  # fmt: skip
    if not gains:
        return None
    gain, row = max(gains, key=lambda g: g[0])
    return {"joint": row["joint"], "factor": row["best_factor"], "gain_s": gain,
            "cycle_time_s": row["best_cycle_time_s"]}  # fmt: skip
