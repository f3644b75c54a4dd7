"""Whether parameter estimates are physically consistent, body by body.

A body's 10 inertial parameters ``[m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` (h = m c, I about
the body frame's origin: :func:`scara.dynamics.parameters`) are physical exactly when its
pseudo-inertia ``J = [[tr(I)/2 1 - I, h], [h^T, m]]`` is positive semidefinite (Wensing,
Kim and Slotine 2017): then m >= 0 and the inertia about the centre of mass is a positive
semidefinite tensor that satisfies the triangle inequalities. Armatures and viscous
friction must be >= 0.

Over a run's estimates, :func:`below_tolerance` tells, sample by sample, whether a
pseudo-inertia's smallest eigenvalue is below -:data:`PHYSICAL_TOLERANCE` by two Cholesky
factorisations of J shifted by the tolerance each way (compiled), and only where those cannot
decide, within rounding of the threshold, by the eigenvalues themselves.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: [kg m^2, kg m, kg] below this smallest eigenvalue a pseudo-inertia counts as not physical
#: (rounding of a body with a zero moment, a point mass, is not a violation)
PHYSICAL_TOLERANCE = 1e-9


def pseudo_inertias(pi: np.ndarray, n_bodies: int) -> np.ndarray:
    """J (..., n_bodies, 4, 4) of parameter vectors pi (..., n_par), 10 per body first."""
    p = np.asarray(pi, dtype=float)[..., : 10 * n_bodies].reshape(*pi.shape[:-1], n_bodies, 10)
    J = np.zeros((*p.shape[:-1], 4, 4))
    tr = 0.5 * (p[..., 4] + p[..., 6] + p[..., 9])
    J[..., 0, 0], J[..., 1, 1], J[..., 2, 2] = tr - p[..., 4], tr - p[..., 6], tr - p[..., 9]
    J[..., 0, 1] = J[..., 1, 0] = -p[..., 5]
    J[..., 0, 2] = J[..., 2, 0] = -p[..., 7]
    J[..., 1, 2] = J[..., 2, 1] = -p[..., 8]
    for i in range(3):
        J[..., i, 3] = J[..., 3, i] = p[..., 1 + i]
    J[..., 3, 3] = p[..., 0]
    return J


def smallest_eigenvalues(pi: np.ndarray, n_bodies: int) -> np.ndarray:
    """(..., n_bodies): the smallest eigenvalue of each body's pseudo-inertia."""
    return np.linalg.eigvalsh(pseudo_inertias(pi, n_bodies))[..., 0]


#: the shift either side of the tolerance, relative to the pseudo-inertia's largest entry,
#: beyond which a Cholesky factorisation decides the eigenvalue test: far above the rounding
#: of the factorisation (about 4 n eps) and of the eigenvalues (a small multiple of n eps)
DECIDED_SHIFT = 1e-11


@njit(cache=True)
def _factors(J, shift):
    """True when the Cholesky factorisation of J + shift 1 (4 x 4) runs to its end, every
    pivot positive."""
    L = np.zeros((4, 4))
    for j in range(4):
        d = J[j, j] + shift
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, 4):
            x = J[i, j]
            for k in range(j):
                x -= L[i, k] * L[j, k]
            L[i, j] = x / L[j, j]
    return True


@njit(cache=True)
def _cholesky_below(pi, n_bodies, tol, below, undecided):
    """below[s, b]: body b's pseudo-inertia at sample s has its smallest eigenvalue below
    -tol, as decided by :func:`_factors` at -tol shifted by :data:`DECIDED_SHIFT` of its
    largest entry each way; undecided[s] where, for some body, neither decides (or an
    entry is not finite)."""
    J = np.zeros((4, 4))
    for s in range(pi.shape[0]):
        for b in range(n_bodies):
            p = pi[s, 10 * b : 10 * b + 10]
            tr = 0.5 * (p[4] + p[6] + p[9])
            J[0, 0], J[1, 1], J[2, 2], J[3, 3] = tr - p[4], tr - p[6], tr - p[9], p[0]
            J[1, 0] = -p[5]
            J[2, 0] = -p[7]
            J[2, 1] = -p[8]
            J[3, 0], J[3, 1], J[3, 2] = p[1], p[2], p[3]
            scale, finite = 0.0, True
            for i in range(4):
                for j in range(i + 1):
                    scale = max(scale, abs(J[i, j]))
                    finite = finite and np.isfinite(J[i, j])
            if not finite:
                undecided[s] = True
                continue
            margin = DECIDED_SHIFT * (scale + tol)
            if _factors(J, tol - margin):  # smallest eigenvalue above -tol + margin / 2
                below[s, b] = False
            elif not _factors(J, tol + margin):  # below -tol - margin / 2
                below[s, b] = True
            else:
                undecided[s] = True


def below_tolerance(pi: np.ndarray, n_bodies: int, tol: float = PHYSICAL_TOLERANCE) -> np.ndarray:
    """(N, n_bodies) bool of estimates pi (N, n_par): ``smallest_eigenvalues(pi, n_bodies)
    < -tol``, the same test, without the eigenvalues where two Cholesky factorisations
    decide it (:func:`_cholesky_below`); the samples they leave undecided by the
    eigenvalues."""
    P = np.ascontiguousarray(pi, dtype=float)
    below = np.zeros((P.shape[0], n_bodies), dtype=np.bool_)
    undecided = np.zeros(P.shape[0], dtype=np.bool_)
    _cholesky_below(P, n_bodies, float(tol), below, undecided)
    rows = np.flatnonzero(undecided)
    if rows.size:
        below[rows] = smallest_eigenvalues(P[rows], n_bodies) < -tol
    return below


def consistency_metrics(pi_hat: np.ndarray, joints: list[str]) -> dict[str, float]:
    """Of estimates pi^(t) (N, n_par), per body (named by its joint) and for the motor terms:

    * ``pi_body:<joint>:kg m^2:min_eigenvalue``: the final estimate's smallest
      pseudo-inertia eigenvalue, and ``...:inconsistent_fraction`` of the samples where it
      is below -:data:`PHYSICAL_TOLERANCE`;
    * ``pi_motor:<joint>:-:negative``: 1 when the final armature or viscous friction is < 0;
    * ``pi_inconsistent_bodies``: how many bodies (or motors) end not physical.
    """
    nv = len(joints)
    last = smallest_eigenvalues(np.asarray(pi_hat)[-1:], nv)[0]  # (nv,)
    below = below_tolerance(pi_hat, nv)  # (N, nv)
    out: dict[str, float] = {}
    bad = 0
    for b, j in enumerate(joints):
        out[f"pi_body:{j}:kg m^2:min_eigenvalue"] = float(last[b])
        out[f"pi_body:{j}:kg m^2:inconsistent_fraction"] = float(np.mean(below[:, b]))
        bad += int(last[b] < -PHYSICAL_TOLERANCE)
    motor = np.asarray(pi_hat)[-1, 10 * nv :].reshape(2, nv)
    for i, j in enumerate(joints):
        negative = bool(np.any(motor[:, i] < 0.0))
        out[f"pi_motor:{j}:-:negative"] = int(negative)
        bad += int(negative)
    out["pi_inconsistent_bodies"] = bad
    return out
