"""The identification regressor stacked along a trajectory.

For identification the reference and the actual motion are the same, so the Slotine-Li
regressor of :func:`scara.dynamics.regressor` reduces to ``Y(q, dq, ddq) pi = B ddq + C dq +
F_v dq + g``: Pinocchio's joint torque regressor Y_0(q, dq, ddq) (one call per sample, about
10 us for the SCARA) beside the diagonal armature and viscous-friction columns. Rows are
sample-major: row ``k nv + j`` is joint j at sample k.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from scara.core.validate import check_memory
from scara.model.dynamics import N_INERTIAL, BaseParameters
from scara.model.robot import Robot


def stacked_regressor(robot: Robot, Q: np.ndarray, DQ: np.ndarray, DDQ: np.ndarray) -> np.ndarray:
    """W (N nv, 10 nb + 2 nv) with ``W pi`` the torques along (Q, DQ, DDQ), each (N, nv)."""
    m = robot.model
    d = m.createData()
    nv, n = m.nv, len(Q)
    n_in = N_INERTIAL * (m.njoints - 1)
    size = 8.0 * n * nv * (n_in + 2 * nv)
    if size > 2**26:  # reading the free memory costs more than a small regressor
        check_memory(size, f"the regressor of {n} samples")
    W = np.zeros((n, nv, n_in + 2 * nv))
    reg = pin.computeJointTorqueRegressor
    for k in range(n):
        W[k, :, :n_in] = reg(m, d, Q[k], DQ[k], DDQ[k])
    diag = np.arange(nv)
    W[:, diag, n_in + diag] = DDQ
    W[:, diag, n_in + nv + diag] = DQ
    return W.reshape(n * nv, -1)


def base_regressor(W: np.ndarray, basis: BaseParameters) -> np.ndarray:
    """The base columns of a stacked regressor: ``W pi = W_b pi_base``."""
    return W[:, basis.independent]


def coulomb_columns(S: np.ndarray) -> np.ndarray:
    """(N nv, nv): the Coulomb friction columns, ``S[:, j]`` on joint j's rows, where S
    (N, nv) is ``sign(dq)`` or a filtered sign (:attr:`.estimation.Filtered.sign_dq`)."""
    n, nv = S.shape
    C = np.zeros((n, nv, nv))
    diag = np.arange(nv)
    C[:, diag, diag] = S
    return C.reshape(n * nv, nv)


def joint_torques(W: np.ndarray, pi: np.ndarray, DQ: np.ndarray, fc: np.ndarray) -> np.ndarray:
    """(N, nv) torques ``W pi + F_c sign(dq)`` [N m, N]."""
    nv = DQ.shape[1]
    return (W @ pi).reshape(-1, nv) + fc * np.sign(DQ)
