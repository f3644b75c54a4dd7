"""The run's path as the parameter estimates see it: the regressor of the plant's motion
along the run in base coordinates, its rank and condition, which base parameters it
identifies, and each one's own time constant at the run's gains
(:func:`scara.model.estimates.estimate_study` uses them)."""

from __future__ import annotations

import numpy as np
from numba import njit

from scara.model.dynamics import (
    BaseParameters,
    polarisation_arguments,
    polarised_regressor,
    regressor,
)
from scara.model.native import NativeModel, calls
from scara.model.robot import Robot

#: Samples of the run at which the regressor is evaluated (evenly spread), for the path's
#: excitation and the predicted time constants.
PATH_SAMPLES = 3000
#: Singular values of the column-scaled path regressor below this times the largest count as
#: zero (its rank); a base parameter is *identifiable along the path* when its unit vector
#: has less than :data:`NULL_SHARE` of its norm in the null space that leaves.
PATH_RANK_TOL = 1e-6
NULL_SHARE = 0.01


def path_regressor(run, plant: Robot, lead: np.ndarray) -> np.ndarray:
    """(S, nv, rank) the regressor of the plant's motion, Y(q, dq, dq, ddq), at up to
    :data:`PATH_SAMPLES` samples of the run spread evenly, its columns those of the base
    parameters' leading entries ``lead``."""
    n = len(run.t)
    idx = np.unique(np.linspace(0, n - 1, min(n, PATH_SAMPLES)).round().astype(int))
    m = plant.model
    Y = np.zeros((len(idx), m.nv, 10 * (m.njoints - 1) + 2 * m.nv))
    native = NativeModel(plant)
    Q, DQ, DDQ = (np.ascontiguousarray(x, dtype=float) for x in (run.q, run.dq, run.ddq))
    _regressors(native.nat, native.h, Q, DQ, DDQ, idx, Y)
    if not np.isfinite(Y).all():  # the first sample that overflows, with its message
        for k in idx:
            regressor(plant, run.q[k], run.dq[k], run.dq[k], run.ddq[k])
    return Y[:, :, lead]


@njit(cache=True)
def _regressors(nat, h, Q, DQ, DDQ, idx, Y):
    """Y[s] = the regressor Y(q, dq, dq, ddq) (:func:`scara.model.dynamics.regressor`, the
    same two Pinocchio regressors, here the shim's) at sample idx[s] of the run's Q, DQ, DDQ;
    Y (S, nv, 10 nb + 2 nv) zeros."""
    nv = DQ.shape[1]
    n_in = Y.shape[2] - 2 * nv
    v_plus, v_minus, half_ddq_r, zero = np.empty(nv), np.empty(nv), np.empty(nv), np.zeros(nv)
    Yp, Ym = np.empty((nv, n_in)), np.empty((nv, n_in))
    for s in range(idx.size):
        k = idx[s]
        q, dq, ddq = Q[k], DQ[k], DDQ[k]
        polarisation_arguments(dq, dq, ddq, v_plus, v_minus, half_ddq_r)
        calls.regressor(nat, h, q, v_plus, half_ddq_r, Yp)
        calls.regressor(nat, h, q, v_minus, zero, Ym)
        polarised_regressor(Yp, Ym, dq, ddq, Y[s])


def path_identifiability(Yb: np.ndarray) -> tuple[int, float, np.ndarray]:
    """(rank, condition number, identifiable (rank,) bool) of the path regressor ``Yb`` of
    :func:`path_regressor`, its excited columns scaled to unit norm (:data:`PATH_RANK_TOL`,
    :data:`NULL_SHARE`); inf as the condition when the rank is zero."""
    n_base = Yb.shape[2]
    W = Yb.reshape(-1, n_base)
    norms = np.linalg.norm(W, axis=0)
    excited = norms > 0.0
    Ws = W[:, excited] / norms[excited]
    lam, V = np.linalg.eigh(Ws.T @ Ws)  # singular values^2 of Ws, ascending (rank x rank)
    sv = np.sqrt(np.clip(lam[::-1], 0.0, None))
    V = V[:, ::-1]
    rank = int(np.sum(sv > PATH_RANK_TOL * sv[0])) if sv.size else 0
    condition = float(sv[0] / sv[rank - 1]) if rank else float("inf")
    V0 = V[:, rank:]  # null space of the scaled regressor (excited columns)
    identifiable = np.zeros(n_base, bool)
    identifiable[np.flatnonzero(excited)] = np.linalg.norm(V0, axis=1) < NULL_SHARE
    return rank, condition, identifiable


def predicted_time_constants(run, plant: Robot, base: BaseParameters, Yb: np.ndarray) -> np.ndarray:
    """(rank,) [s] each base parameter's own time constant along the path regressor ``Yb``
    (:attr:`scara.model.estimates.EstimateStudy.tau_predicted`: quasi-static sigma,
    K_pi^-1 = gamma I); inf when not excited or the run does not record its gains
    ``K_pi_inv`` and ``KD``."""
    gains = getattr(run, "gains", None) or {}
    tau_pred = np.full(base.rank, np.inf)
    gamma = gains.get("K_pi_inv")
    kd = np.asarray(gains.get("KD", []), dtype=float).ravel()
    nv = plant.model.nv
    if gamma is not None and kd.size in (1, nv):
        damping = np.broadcast_to(kd, (nv,)) + plant.viscous_friction  # KD + F_v per joint
        excitation = np.einsum("sji,j->i", Yb**2, 1.0 / damping) / len(Yb)
        rate = float(gamma) * (1.0 + np.sum(base.beta**2, axis=1)) * excitation
        with np.errstate(divide="ignore"):
            tau_pred = np.where(rate > 0.0, 1.0 / rate, np.inf)
    return tau_pred
