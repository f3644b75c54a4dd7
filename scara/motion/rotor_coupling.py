"""The rotors' inertial coupling in the plant step (``plant = { rotor_coupling = true }``).

Pinocchio's ABA holds a motor only as its armature ``k_r^2 I_m`` on the diagonal of B(q).
With the option on, the plant's joint acceleration is that of the full rotor model,

    (B(q) + B_c) ddq = tau_net - n(q, dq),

B_c the constant coupling matrix of :func:`scara.model.rotors.coupling_matrix` (derived in
its docstring; an arm where B_c would vary with q is refused there). :func:`accel` gets it from
ABA's rigid-body acceleration a0 = B^-1 (tau_net - n) and CRBA's B at the same q, since
``B a0 = tau_net - n``: ``ddq = (B + B_c)^-1 B a0``, a Cholesky solve in the workspace R. ABA
runs first, so the joint placements it leaves in Pinocchio's data (which the end-effector
placement reads) are those at q, as without the option.

Every acceleration of the plant step comes from :func:`accel`: the four RK4 stages, stiction's
stick-slip test and its holds (a column of (B + B_c)^-1 is again the difference of two
accelerations, as the acceleration is affine in the torque) and the kinetic energy that a
caught joint loses (:func:`add_coupling`). With the option off (R with no rows) :func:`accel`
is ABA alone: the same arithmetic as before, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from scara.model.native.calls import aba, crba


def workspace(plant, on: bool) -> np.ndarray:
    """R: (3, nv, nv) with B_c in R[0] and scratch in R[1] (B + B_c, its Cholesky factor) and
    R[2, 0] (B a0) when ``on``; (0, nv, nv) when off.

    Raises:
        InputError: the arm's rotors cannot be modelled (:func:`coupling_matrix`).
    """
    nv = plant.model.nv
    if not on:
        return np.zeros((0, nv, nv))
    from scara.model.rotors import coupling_matrix

    R = np.zeros((3, nv, nv))
    R[0] = coupling_matrix(plant)
    return R


@njit(cache=True)
def accel(nat, h, R, q, v, tau, a):
    """a = the plant's joint acceleration at (q, v) under the net torque tau: ABA's, and with
    the coupling (R has rows) ``(B + B_c)^-1 B a0`` (the module docstring)."""
    aba(nat, h, q, v, tau, a)
    if R.shape[0] == 0:
        return
    n = a.size
    M, b = R[1], R[2, 0]
    crba(nat, h, q, M)  # B, upper triangle
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += (M[i, j] if j >= i else M[j, i]) * a[j]
        b[i] = s  # B a0 = tau - n(q, v)
    for i in range(n):
        for j in range(i, n):
            M[j, i] = M[i, j] + R[0, i, j]  # B + B_c into the lower triangle
    for j in range(n):  # Cholesky, L in the lower triangle: B + B_c = L L^T
        s = M[j, j]
        for k in range(j):
            s -= M[j, k] * M[j, k]
        d = math.sqrt(s)
        M[j, j] = d
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= M[i, k] * M[j, k]
            M[i, j] = s / d
    for i in range(n):  # L y = b
        s = b[i]
        for k in range(i):
            s -= M[i, k] * a[k]
        a[i] = s / M[i, i]
    for i in range(n - 1, -1, -1):  # L^T a = y
        s = a[i]
        for k in range(i + 1, n):
            s -= M[k, i] * a[k]
        a[i] = s / M[i, i]


@njit(cache=True)
def add_coupling(R, B):
    """B_c added to the upper triangle of B (CRBA's) when the coupling is on: the plant's
    kinetic energy ``1/2 dq^T (B + B_c) dq``."""
    if R.shape[0] == 0:
        return
    n = B.shape[0]
    for i in range(n):
        for j in range(i, n):
            B[i, j] += R[0, i, j]
