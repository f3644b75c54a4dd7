"""Whether parameter estimates are physically consistent, body by body.

A body's 10 inertial parameters ``[m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` (h = m c, I about
the body frame's origin: :func:`scara.dynamics.parameters`) are physical exactly when its
pseudo-inertia ``J = [[tr(I)/2 1 - I, h], [h^T, m]]`` is positive semidefinite (Wensing,
Kim and Slotine 2017): then m >= 0 and the inertia about the centre of mass is a positive
semidefinite tensor that satisfies the triangle inequalities. Armatures and viscous
friction must be >= 0.
"""

from __future__ import annotations

import numpy as np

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


def consistency_metrics(pi_hat: np.ndarray, joints: list[str]) -> dict[str, float]:
    """Of estimates pi^(t) (N, n_par), per body (named by its joint) and for the motor terms:

    * ``pi_body:<joint>:kg m^2:min_eigenvalue``: the final estimate's smallest
      pseudo-inertia eigenvalue, and ``...:inconsistent_fraction`` of the samples where it
      is below -:data:`PHYSICAL_TOLERANCE`;
    * ``pi_motor:<joint>:-:negative``: 1 when the final armature or viscous friction is < 0;
    * ``pi_inconsistent_bodies``: how many bodies (or motors) end not physical.
    """
    nv = len(joints)
    lam = smallest_eigenvalues(pi_hat, nv)  # (N, nv)
    out: dict[str, float] = {}
    bad = 0
    for b, j in enumerate(joints):
        out[f"pi_body:{j}:kg m^2:min_eigenvalue"] = float(lam[-1, b])
        out[f"pi_body:{j}:kg m^2:inconsistent_fraction"] = float(
            np.mean(lam[:, b] < -PHYSICAL_TOLERANCE)
        )
        bad += int(lam[-1, b] < -PHYSICAL_TOLERANCE)
    motor = np.asarray(pi_hat)[-1, 10 * nv :].reshape(2, nv)
    for i, j in enumerate(joints):
        negative = bool(np.any(motor[:, i] < 0.0))
        out[f"pi_motor:{j}:-:negative"] = int(negative)
        bad += int(negative)
    out["pi_inconsistent_bodies"] = bad
    return out
