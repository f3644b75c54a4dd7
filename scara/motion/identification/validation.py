"""What an identification is worth: an unknown payload from a second experiment, the torque
it predicts on other trajectories, and the computed-torque controller built on it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from scara.model import dynamics as dyn
from scara.model.robot import Robot, payload_inertia
from scara.motion.identification.consistency import projection
from scara.motion.identification.estimation import CUTOFF_FACTOR, Estimate, filter_log
from scara.motion.identification.measurement import MeasurementLog
from scara.motion.identification.regressor import stacked_regressor

VALIDATION_CUTOFF_FACTOR = 10.0  # validation filter's cut-off / the excitation's bandwidth
MOVES = 0.01  # a joint moves when its peak speed exceeds this fraction of its limit
PAYLOAD_ITERATIONS = 5  # of the point mass's second moments (fixed point)
PAYLOAD_RESOLVED = 5.0  # a payload's offset is given when its mass exceeds this many std


def identify_payload(robot: Robot, arm: Estimate, loaded: Estimate) -> dict[str, object]:
    """The payload from the change of the base parameters between two experiments.

    The payload is a point mass m at r in the frame of the joint that carries the
    end-effector frame: it adds ``[m, m r, m (|r|^2 1 - r r^T)]`` to that body's parameters,
    and ``P`` of those to the base parameters. Generalised least squares on
    ``theta_loaded - theta_arm`` (covariance the sum of the two estimates') gives ``m`` and
    the first moments ``m r`` that the base parameters see (the others are unobservable:
    for a SCARA, the height of the payload on the vertical last axis), the second moments
    following ``r`` by fixed-point iteration.

    Returns:
        ``{"estimate": kg, "std": kg, "com_offset_m": [x, y, z] or None per axis (None:
        unobservable, or a mass within :data:`PAYLOAD_RESOLVED` std of 0), "observable":
        [...]}``, the offset from the end-effector frame.
    """
    P = projection(arm.basis)
    jid, unit = payload_inertia(robot.model, robot.ee_frame_id, 1.0)
    r_frame = unit.lever.copy()  # the end-effector frame's origin in the joint's frame
    cols = 10 * (jid - 1) + np.arange(4)
    A_full = P[:, cols]  # d theta / d [m, m rx, m ry, m rz]
    observable = [bool(np.linalg.norm(A_full[:, k]) > 1e-9) for k in range(1, 4)]
    keep = [0] + [k + 1 for k in range(3) if observable[k]]
    A = A_full[:, keep]
    rank = arm.basis.rank
    d = loaded.base - arm.base
    C = arm_cov(arm)[:rank, :rank] + arm_cov(loaded)[:rank, :rank]
    Ci = np.linalg.pinv(C)
    r = r_frame.copy()
    second = 10 * (jid - 1) + np.arange(4, 10)
    x = np.zeros(len(keep))
    for _ in range(PAYLOAD_ITERATIONS):
        # second moments per kg at the current r: [Ixx, Ixy, Iyy, Ixz, Iyz, Izz] of a point
        S = np.array([r[1] ** 2 + r[2] ** 2, -r[0] * r[1], r[0] ** 2 + r[2] ** 2,
                      -r[0] * r[2], -r[1] * r[2], r[0] ** 2 + r[1] ** 2])  # fmt: skip
        A_m = A.copy()
        A_m[:, 0] += P[:, second] @ S
        N = A_m.T @ Ci @ A_m
        x = np.linalg.solve(N, A_m.T @ Ci @ d)
        m = x[0]
        r = r_frame.copy()
        if abs(m) <= PAYLOAD_RESOLVED * math.sqrt(max(np.linalg.inv(N)[0, 0], 0.0)):
            break  # the mass is noise: no offset to follow
        for i, k in enumerate(keep[1:]):
            r[k - 1] = x[i + 1] / m
    cov = np.linalg.inv(N)
    # the offset is m r / m: meaningless where the mass is lost in its noise
    resolved = abs(x[0]) > PAYLOAD_RESOLVED * math.sqrt(max(cov[0, 0], 0.0))
    offset = [float(r[k] - r_frame[k]) if observable[k] and resolved else None for k in range(3)]
    return {
        "estimate": float(x[0]),
        "std": float(math.sqrt(max(cov[0, 0], 0.0))),
        "com_offset_m": offset,
        "observable": [a for a, o in zip("xyz", observable) if o],
    }


def arm_cov(e: Estimate) -> np.ndarray:
    """The covariance of an estimate (from its standard deviations if not kept)."""
    return np.diag(e.std**2) if e.covariance is None else e.covariance


def torque_validation(robot: Robot, estimate: Estimate, log: MeasurementLog,
                      plant: Robot | None = None,
                      cutoff: float | None = None) -> dict[str, Any]:  # fmt: skip
    """The torque the identified model predicts along a logged motion against the logged
    torque, both through the identification's filter design: per joint the RMS error, the
    RMS torque, their ratio, and whether the joint moves (peak speed above :data:`MOVES` of
    its limit).

    The cut-off is :data:`VALIDATION_CUTOFF_FACTOR` times the excitation's bandwidth unless
    given: a torque comparison needs no 1e-9 passband, and the current noise that passes
    grows with the cut-off. With ``plant`` (a simulation's truth), the same comparison for
    the plant's own model gives the floor that noise and filtering alone leave.

    Returns:
        ``{"rms_torque_error": [...], "rms_torque": [...], "relative": [...],
        "moves": [...], "cutoff_hz", "t", "measured", "predicted"}`` (the last three arrays,
        for figures), and ``"relative_true_model"`` with ``plant``.
    """
    assert estimate.filtered is not None  # estimate() always keeps it
    bandwidth = estimate.filtered.cutoff / CUTOFF_FACTOR
    fc = VALIDATION_CUTOFF_FACTOR * bandwidth if cutoff is None else float(cutoff)
    f = filter_log(log, bandwidth, cutoff=fc, decimation=1)
    pred = estimate.torque(robot, f.q, f.dq, f.ddq, f.sign_dq)
    rms = np.sqrt(np.mean(f.tau**2, axis=0))

    def relative_error(p: np.ndarray) -> np.ndarray:
        return np.sqrt(np.mean((p - f.tau) ** 2, axis=0))

    err = relative_error(pred)
    moves = np.abs(f.dq).max(axis=0) > MOVES * robot.velocity_limit
    out = {
        "rms_torque_error": err.tolist(),
        "rms_torque": rms.tolist(),
        "relative": (err / np.maximum(rms, 1e-300)).tolist(),
        "moves": moves.tolist(),
        "cutoff_hz": fc,
    }
    if plant is not None:
        W = stacked_regressor(plant, f.q, f.dq, f.ddq)
        true = (W @ dyn.parameters(plant)).reshape(-1, plant.model.nv)
        true += plant.coulomb_friction * f.sign_dq
        out["relative_true_model"] = (relative_error(true) / np.maximum(rms, 1e-300)).tolist()
    return {**out, "t": f.t, "measured": f.tau, "predicted": pred}


def true_base(robot: Robot, basis: dyn.BaseParameters, coulomb: bool = False) -> np.ndarray:
    """The base parameters of a (simulated) plant, then its Coulomb friction if ``coulomb``:
    the truth an estimate (:attr:`Estimate.theta`) is judged by."""
    base = basis.reduce(dyn.parameters(robot))
    return np.concatenate([base, robot.coulomb_friction]) if coulomb else base
