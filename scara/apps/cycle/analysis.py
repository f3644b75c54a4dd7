"""What limits the cycle: per segment the constraint that holds the arm back, per joint its
peak and RMS torque and its peak speed, each from the full model recomputed along the
timing (RNEA with friction, not TOPP-RA's rows)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from scara.model.robot import Robot
from scara.motion.timing_optimal import OptimalTiming
from scara.motion.timing_optimal.timing import ACTIVE

SAMPLE_DT = 1e-3  # [s] the recomputation's step
STILL = 1e-9  # [rad/s or m/s] a joint slower than this is still (its q' is 0 but for round-off)


def recomputed(robot: Robot, timing: OptimalTiming, dt: float = SAMPLE_DT) -> dict[str, np.ndarray]:
    """t, q, dq, ddq and tau (RNEA + F_v dq + F_c sign(dq)) sampled along ``timing`` (a joint
    that the path does not move has no Coulomb term: its dq is round-off)."""
    n = max(2, int(np.ceil(timing.duration / dt)) + 1)
    t = np.linspace(0.0, timing.duration, n)
    q, dq, ddq = timing.joint_motion(t)
    tau = np.array([pin.rnea(robot.model, robot.data, a, b, c) for a, b, c in zip(q, dq, ddq)])
    moving = np.where(np.abs(dq) > STILL, np.sign(dq), 0.0)  # a still joint: no Coulomb term
    tau += robot.viscous_friction * dq + robot.coulomb_friction * moving
    return {"t": t, "q": q, "dq": dq, "ddq": ddq, "tau": tau}


def joint_table(robot: Robot, motion: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """Per joint: peak |tau| / effort limit, RMS torque [N m or N] and its fraction, peak
    |dq| / velocity limit."""
    t, tau, dq = motion["t"], motion["tau"], motion["dq"]
    rms = np.sqrt(np.trapezoid(tau**2, t, axis=0) / (t[-1] - t[0]))
    out = []
    for i, name in enumerate(robot.joint_names):
        out.append({
            "joint": name,
            "peak_torque_fraction": float(np.abs(tau[:, i]).max() / robot.effort_limit[i]),
            "rms_torque": float(rms[i]),
            "rms_torque_fraction": float(rms[i] / robot.effort_limit[i]),
            "peak_speed_fraction": float(np.abs(dq[:, i]).max() / robot.velocity_limit[i]),
        })  # fmt: skip
    return out


def segment_table(robot: Robot, timing: OptimalTiming) -> list[dict[str, Any]]:
    """Per primitive of the path: the constraint active for the longest time on it (a joint's
    torque or velocity at >= :data:`ACTIVE` of its limit), with that share of its time."""
    path = timing.path
    labels = [f"{n} torque" for n in robot.joint_names] + [
        f"{n} velocity" for n in robot.joint_names
    ]
    share = np.zeros((len(path.primitives), len(labels)))
    seg_time = np.zeros(len(path.primitives))
    for p in timing.pieces:
        frac = np.hstack(
            [np.abs(p.torque()) / robot.effort_limit, p.speed() / robot.velocity_limit]
        )
        w = np.zeros(len(p.t))  # each grid point holds half of its neighbouring intervals
        w[:-1] += 0.5 * np.diff(p.t)
        w[1:] += 0.5 * np.diff(p.t)
        seg = path.segment_of(p.s)
        seg[-1] = path.segment_of(p.s[-2:-1])[0]  # the piece's end belongs to its last segment
        for k in range(len(p.s)):
            seg_time[seg[k]] += w[k]
            j = int(np.argmax(frac[k]))
            if frac[k, j] >= ACTIVE:
                share[seg[k], j] += w[k]
    out = []
    for i, prim in enumerate(path.primitives):
        j = int(np.argmax(share[i]))
        active = share[i, j] > 0.0
        joint, kind = labels[j].rsplit(" ", 1) if active else (None, None)
        out.append({
            "segment": prim.name,
            "duration_s": float(seg_time[i]),
            "limit": kind,
            "joint": joint,
            "active_fraction": float(share[i, j] / seg_time[i]) if seg_time[i] > 0 else 0.0,
        })  # fmt: skip
    return out
