"""Stiction in the plant step: a joint at rest holds while its friction can hold it.

A joint with Coulomb friction F_c has a static level F_s >= F_c (the URDF's
``<dynamics static_friction>``, default F_s = F_c: :attr:`scara.robot.Robot.static_friction`).
Its friction is a stick-slip switch, decided at the start of each RK4 step of the plant:

* **Stuck** (its velocity exactly zero): the joint is held by the friction torque f that
  keeps its acceleration zero. ABA is affine in the torque, so ABA with a unit torque added
  on a stuck joint, minus ABA without, is that joint's column of B^-1; the stuck joints' f
  solves ``(B^-1)_ss f = -a_s`` at each RK4 stage (the joint's acceleration is then exactly
  zero: it does not creep). With the rotors' coupling (:mod:`scara.motion.rotor_coupling`)
  the same differences give the columns of (B + B_c)^-1, the acceleration being affine in the
  torque there too. When ``|f_i| <= F_s,i`` for every stuck joint, they stay stuck
  over the step; else the joint with the largest ``|f_i| / F_s,i`` breaks away, in the
  direction of -f_i, with its kinetic friction F_c opposing that direction, and the rest are
  tested again.
* **Slipping**: the Coulomb term is F_c times the direction of motion at the start of the
  step, held over the step (so RK4 integrates a smooth right-hand side). A joint whose
  velocity reaches zero or reverses within the step is caught: its velocity is set to zero
  (the kinetic energy this removes goes into the energy ledger's losses) and the next step
  tests whether it sticks.

Runs without Coulomb friction never come here (their plant step is as before, bit for bit).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from scara.core.kernels import PLANT_ROWS, kinetic_energy, net_torque, sign, solve
from scara.model.native.calls import crba
from scara.motion.rotor_coupling import accel, add_coupling

_Q, _DQ, _TN, _FS, _DIR, _STK, _WLOSS = (
    PLANT_ROWS.index(r) for r in ("q", "dq", "tau_net", "fs", "dir", "stk", "w_loss")
)
#: rows of the plant's scratch W (nv + 11 rows, nv columns): the torque with a unit added,
#: the stuck joints' indices, their holding torques, the state and ledger at the start of a
#: step and of its split (scara.motion.loop: a step redone where it meets a stop), then
#: one column of B^-1
#: per stuck joint
W_TAU, W_IDX, W_F, W_SAVE, W_COL = 0, 1, 2, 3, 11


def static_levels(plant) -> np.ndarray:
    """F_s per joint: the plant's ``static_friction`` where it has Coulomb friction or a
    static level, at least F_c; 0 elsewhere (no stiction)."""
    fc = np.asarray(plant.coulomb_friction, dtype=float)
    fs = getattr(plant, "static_friction", None)
    fs = fc if fs is None else np.asarray(fs, dtype=float)
    return np.maximum(fs, fc)


def scratch(nv: int) -> np.ndarray:
    """The scratch W of the plant step (:func:`hold`, the saved start of a step)."""
    return np.zeros((W_COL + nv, nv))


@njit(cache=True)
def hold(nat, h, R, S, A, q_row, v_row, W):
    """Hold the stuck joints (row stk) at the stage (q, v) in rows q_row, v_row whose ABA
    acceleration is A: A becomes the acceleration with each stuck joint's holding torque f
    added (its own acceleration exactly 0), f goes into W[W_F]. Returns how many are stuck."""
    nv = S.shape[1]
    m = 0
    for i in range(nv):
        if S[_STK, i] > 0.0:
            W[W_IDX, m] = i
            m += 1
    if m == 0:
        return 0
    M = np.empty((m, m))
    r = np.empty((m, 1))
    for b in range(m):
        j = int(W[W_IDX, b])
        for c in range(nv):
            W[W_TAU, c] = S[_TN, c]
        W[W_TAU, j] += 1.0
        col = W[W_COL + b]
        accel(nat, h, R, S[q_row], S[v_row], W[W_TAU], col)
        for c in range(nv):
            col[c] -= A[c]
    for a in range(m):
        i = int(W[W_IDX, a])
        r[a, 0] = -A[i]
        for b in range(m):
            M[a, b] = W[W_COL + b, i]
    f = solve(M, r)
    for b in range(m):
        for c in range(nv):
            A[c] += W[W_COL + b, c] * f[b, 0]
    for a in range(m):
        i = int(W[W_IDX, a])
        A[i] = 0.0
        W[W_F, i] = f[a, 0]
    return m


@njit(cache=True)
def stick_start(nat, h, R, S, A, W):
    """The start of an RK4 step at (q, dq): each joint with static friction is stuck when its
    velocity is zero (else it slips, its Coulomb direction that of its velocity); the stuck
    joints that their static friction cannot hold break away one at a time (see the module
    docstring). Leaves the step's net torque in tau_net and its first acceleration in A."""
    nv = S.shape[1]
    for i in range(nv):
        if S[_FS, i] > 0.0:
            v = S[_DQ, i]
            S[_STK, i] = 1.0 if v == 0.0 else 0.0
            S[_DIR, i] = sign(v)
    for _ in range(nv + 1):
        net_torque(S, _DQ)
        accel(nat, h, R, S[_Q], S[_DQ], S[_TN], A)
        m = hold(nat, h, R, S, A, _Q, _DQ, W)
        worst, ratio = -1, 1.0
        for a in range(m):
            i = int(W[W_IDX, a])
            x = abs(W[W_F, i]) / S[_FS, i]
            if x > ratio:
                worst, ratio = i, x
        if worst < 0:
            return
        S[_STK, worst] = 0.0
        S[_DIR, worst] = -sign(W[W_F, worst])


@njit(cache=True)
def catch(nat, h, R, S, B, DQ, k):
    """After an RK4 step: a slipping joint with static friction whose velocity reached zero
    or reversed (against its direction of the step) is caught at zero velocity, in S and in
    DQ[k]; the kinetic energy removed goes into the ledger's w_loss (shared between the
    joints caught together)."""
    nv = S.shape[1]
    caught = 0
    for i in range(nv):
        if S[_FS, i] > 0.0 and S[_STK, i] == 0.0 and S[_DQ, i] * S[_DIR, i] <= 0.0:
            caught += 1
    if caught == 0:
        return
    crba(nat, h, S[_Q], B)
    add_coupling(R, B)  # the rotors' coupling, when the plant has it
    e0 = kinetic_energy(B, S[_DQ])
    for i in range(nv):
        if S[_FS, i] > 0.0 and S[_STK, i] == 0.0 and S[_DQ, i] * S[_DIR, i] <= 0.0:
            S[_DQ, i] = 0.0
            DQ[k, i] = 0.0
            S[_STK, i] = 1.0
    de = (e0 - kinetic_energy(B, S[_DQ])) / caught
    for i in range(nv):
        if S[_FS, i] > 0.0 and S[_STK, i] == 1.0 and S[_DQ, i] == 0.0 and S[_DIR, i] != 0.0:
            S[_WLOSS, i] += de
            S[_DIR, i] = 0.0
