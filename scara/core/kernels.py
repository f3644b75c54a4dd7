"""Generic compiled numerics of the hot loops (Numba): scalars, small solves, the plant's RK4.

Pinocchio's algorithms cost about a microsecond per call for this arm; the NumPy operations
between them cost about 0.3 us each on 4-vectors, mostly dispatch. The control laws and CLIK
schemes are compiled where they are written (``scara.control.robust``, ``scara.clik.inverse``,
...); this module holds only what they and the simulator share and that belongs to no law:
sign and angle wrapping, friction, small dense solves (Gauss, Gram, damped least squares),
the RK4 stages of the plant and its cheap state check.

The tests hold each function against NumPy (tests/test_kernels.py). Compiled code is cached
next to each module (``cache=True``): the first run of a fresh install compiles it once, in
about 20 s.
"""

from __future__ import annotations

import math
from pathlib import Path

import numba
import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi


#: The package's modules that hold compiled functions (paths below ``scara/``, no suffix).
COMPILED_MODULES = (
    "core/kernels",
    "model/forward",
    "model/dynamics",
    "model/estimate_path",
    "model/physical",
    "model/native/calls",
    "motion/clik/base",
    "motion/clik/inverse",
    "motion/clik/transpose",
    "motion/clik/pseudoinverse",
    "motion/clik/second_order",
    "motion/control/robust",
    "motion/control/adaptive",
    "motion/control/operational_space",
    "motion/control/computed_torque",
    "motion/control/pd_gravity",
    "motion/sensors",
    "motion/loop",
    "motion/stiction",
    "motion/rotor_coupling",
)


def cached() -> bool:
    """Whether Numba's cache holds compiled code of every module in :data:`COMPILED_MODULES`
    (else first calls compile it).

    Looks where Numba writes it: ``__pycache__`` beside each module, ``NUMBA_CACHE_DIR``, or
    the user-wide cache for a read-only install.
    """
    root = Path(__file__).resolve().parents[1]  # the package folder
    shared = [Path.home() / ".cache" / "numba"]
    cache_dir = getattr(numba.config, "CACHE_DIR", "")  # NUMBA_CACHE_DIR
    if cache_dir:
        shared.append(Path(cache_dir))

    def has_cache(module: str) -> bool:
        source = root / f"{module}.py"
        dirs = [source.parent / "__pycache__", *shared]
        return any(any(d.rglob(f"{source.stem}.*.nbi")) for d in dirs if d.is_dir())

    return all(has_cache(m) for m in COMPILED_MODULES)


@njit(cache=True)
def sign(v: float) -> float:
    """np.sign of one float (0 at 0; NaN gives 0, the simulator's checks catch NaN states)."""
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit(cache=True)
def wrap(a: float) -> float:
    """Wrap an angle to (-pi, pi] (same rule as :func:`scara.kinematics.wrap_float`)."""
    return math.pi - (math.pi - a) % TWO_PI


@njit(cache=True)
def friction(fv: float, fc: float, v: float) -> float:
    """Joint friction F_v v + F_c sign(v) of one joint (viscous and Coulomb) [N m or N]."""
    return fv * v + fc * sign(v)


@njit(cache=True)
def add_friction(tau, dq, F):
    """tau += friction(dq) in place, F = [F_v; F_c] (2, nv): a controller's compensation."""
    for i in range(tau.size):
        tau[i] = tau[i] + friction(F[0, i], F[1, i], dq[i])


@njit(cache=True)
def solve(A, B):
    """X with A X = B (A n x n, B n x m): Gaussian elimination with partial pivoting.

    The algorithm of LAPACK's dgesv, written out for the 3 x 3 and 4 x 4 systems of the hot
    loops, where a call to np.linalg.solve costs ten times the arithmetic. A is not checked
    for singularity: callers solve only away from singularities (or damped).
    """
    n, m = B.shape
    M = np.empty((n, n + 2 * m))
    M[:, :n] = A
    M[:, n : n + m] = B
    eliminate(M, n, m)
    return M[:, n + m :].copy()


@njit(cache=True)
def eliminate(M, n, m):
    """:func:`solve` in the workspace M (n x (n + 2 m)) = [A | B | X], A and B given, X the
    result; A and B are overwritten. Allocates nothing."""
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if p != c:
            for j in range(n + m):
                M[c, j], M[p, j] = M[p, j], M[c, j]
        for r in range(c + 1, n):
            f = M[r, c] / M[c, c]
            for j in range(c + 1, n + m):
                M[r, j] -= f * M[c, j]
    x = n + m  # the first column of X
    for i in range(n - 1, -1, -1):
        for col in range(m):
            s = M[i, n + col]
            for j in range(i + 1, n):
                s -= M[i, j] * M[j, x + col]
            M[i, x + col] = s / M[i, i]


@njit(cache=True)
def solve_vector(A, b):
    """x with A x = b (see :func:`solve`)."""
    return solve(A, b.reshape((b.size, 1)))[:, 0]


@njit(cache=True)
def matvec(A, x, out):
    """out = A x."""
    for i in range(out.size):
        s = 0.0
        for j in range(x.size):
            s += A[i, j] * x[j]
        out[i] = s


@njit(cache=True)
def transpose_matvec(A, x, out):
    """out = A^T x."""
    for j in range(out.size):
        s = 0.0
        for i in range(x.size):
            s += A[i, j] * x[i]
        out[j] = s


@njit(cache=True)
def gram(J):
    """J J^T."""
    A = np.empty((J.shape[0], J.shape[0]))
    gram_into(J, A)
    return A


@njit(cache=True)
def gram_into(J, A):
    """J J^T (m x m) into the leading m x m block of A."""
    m, n = J.shape
    for i in range(m):
        for j in range(m):
            s = 0.0
            for c in range(n):
                s += J[i, c] * J[j, c]
            A[i, j] = s


@njit(cache=True)
def det3(A):
    """det A of a 3 x 3 matrix (cofactors along the first row)."""
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


@njit(cache=True)
def damped_solve(J, lam2, v, out):
    """out = J^-1 v for lam2 = 0, else J^T (J J^T + lam2 I)^-1 v (damped least squares)."""
    m = J.shape[0]
    damped_solve_into(J, lam2, v, out, np.empty((m, m + 2)))


@njit(cache=True)
def damped_solve_into(J, lam2, v, out, M):
    """:func:`damped_solve` in the workspace M (m x (m + 2), J m x n), allocating nothing:
    the same arithmetic (:func:`eliminate` on [J | v] or [J J^T + lam2 I | v])."""
    m, n = J.shape
    if lam2 != 0.0:
        gram_into(J, M)
    for i in range(m):  # element by element: a slice assignment copies when v lies in M
        if lam2 == 0.0:
            for j in range(n):
                M[i, j] = J[i, j]
        else:
            M[i, i] += lam2
        M[i, m] = v[i]
    eliminate(M, m, 1)
    if lam2 != 0.0:
        transpose_matvec(J, M[:, m + 1], out)
        return
    for i in range(m):
        out[i] = M[i, m + 1]


# ---------------------------------------------------------------------------------------------
# Plant: RK4 on ddq = ABA(q, dq, tau - F_v dq - F_c sign(dq) + tau_stop(q, dq)), the applied
# torque (the commanded one, saturated: scara.plant) held over the step. Numba's dispatch
# costs about 70 ns per array argument, so the plant's vectors are rows of one workspace
# array S (see PLANT_ROWS); Pinocchio reads and writes views of its rows.
# ---------------------------------------------------------------------------------------------

#: Rows of the plant workspace S (nv columns): state, held torque, friction, stage states,
#: then the plant's limits (scara.plant.PlantOptions.arrays): effort limit, rate bound per
#: control step, joint limits, hard-stop stiffness and damping, the previous applied torque;
#: the stiction rows (static friction F_s, 0 for a joint without Coulomb friction; the
#: Coulomb direction over the step; stuck, 1 or 0: scara.motion.stiction) and the energy
#: ledger per joint (work in of the held torque, work of friction and stops: see ledger),
#: the Stribeck velocity (0: none).
PLANT_ROWS = (
    "q",
    "dq",
    "te",
    "fv",
    "fc",
    "d_ext",
    "tau_net",
    "q2",
    "v2",
    "q3",
    "v3",
    "q4",
    "v4",
    "a1",
    "a2",
    "a3",
    "lim",
    "rate",
    "lo",
    "hi",
    "ks",
    "ds",
    "prev",
    "fs",
    "dir",
    "stk",
    "w_in",
    "w_loss",
    "vs",
)
_Q, _DQ, _TE, _FV, _FC, _DEXT, _TN, _Q2, _A1 = (
    PLANT_ROWS.index(r) for r in ("q", "dq", "te", "fv", "fc", "d_ext", "tau_net", "q2", "a1")
)
_LIM, _RATE, _LO, _HI, _KS, _DS, _PREV = (
    PLANT_ROWS.index(r) for r in ("lim", "rate", "lo", "hi", "ks", "ds", "prev")
)
_FS, _DIR, _WIN, _WLOSS, _VS = (PLANT_ROWS.index(r) for r in ("fs", "dir", "w_in", "w_loss", "vs"))


@njit(cache=True)
def plant_hold(S, tau, TT, k):
    """The commanded torque tau, logged in TT[1, k], saturated at the effort limit and (from
    k = 1) rate-limited against the previous applied torque: the applied torque, logged in
    TT[0, k]; held torque te = applied + d_ext and its net torque (friction, hard stops)."""
    for i in range(S.shape[1]):
        c = tau[i]
        TT[1, k, i] = c
        lim = S[_LIM, i]
        a = -lim if c < -lim else (lim if c > lim else c)  # NaN passes: the checks catch it
        if k > 0:
            r = S[_RATE, i]
            lo, hi = S[_PREV, i] - r, S[_PREV, i] + r
            a = lo if a < lo else (hi if a > hi else a)
        S[_PREV, i] = a
        TT[0, k, i] = a
        S[_TE, i] = a + S[_DEXT, i]
    net_torque(S, _DQ)


@njit(cache=True)
def hard_stop(x, v, lo, hi, ks, ds):
    """The stop's torque on a joint at x moving at v: -(K p + D v) into the upper stop,
    +(K p - D v) out of the lower one (p the penetration), never pulling; 0 inside."""
    if ks == 0.0:
        return 0.0
    if x > hi:
        f = ks * (x - hi) + ds * v
        return -f if f > 0.0 else 0.0
    if x < lo:
        f = ks * (lo - x) - ds * v
        return f if f > 0.0 else 0.0
    return 0.0


@njit(cache=True)
def net_torque(S, v_row):
    """tau_net = te - friction(v) + tau_stop(x, v) for the velocity v in row v_row of S and
    the position x in the row before it (every stage keeps its q and v adjacent).

    A joint with static friction (row fs > 0) takes its Coulomb term's direction from row
    dir, fixed over the step (0 while it sticks: scara.motion.stiction), not from sign(v),
    and with a Stribeck velocity v_s (row vs > 0) its level
    F_c + (F_s - F_c) exp(-(v / v_s)^2); any other joint's friction is F_v v + F_c sign(v),
    as :func:`friction`."""
    for i in range(S.shape[1]):
        v = S[v_row, i]
        stop = hard_stop(S[v_row - 1, i], v, S[_LO, i], S[_HI, i], S[_KS, i], S[_DS, i])
        fc = S[_FC, i]
        if S[_FS, i] > 0.0:
            c = S[_DIR, i]
            vs = S[_VS, i]
            if vs > 0.0:
                fc = fc + (S[_FS, i] - fc) * math.exp(-((v / vs) ** 2))
        else:
            c = sign(v)
        S[_TN, i] = (S[_TE, i] - (S[_FV, i] * v + fc * c)) + stop


@njit(cache=True)
def ledger(S, v_row, w):
    """Add one RK4 stage's work, weight w (h/6 or h/3), to the energy ledger: w te v into
    row w_in, w (te - tau_net) v (friction's and the stops' work taken out) into w_loss.
    Over a run, kinetic + potential energy + w_loss = initial energy + w_in to the RK4's
    accuracy (a stuck joint does not move, so its holding torque does no work)."""
    for i in range(S.shape[1]):
        v = S[v_row, i]
        S[_WIN, i] += w * (S[_TE, i] * v)
        S[_WLOSS, i] += w * ((S[_TE, i] - S[_TN, i]) * v)


@njit(cache=True)
def plant_stage(S, a_prev, c, j, DDQ, k):
    """RK4 stage j = 2, 3, 4: q_j = q + c v_(j-1), v_j = dq + c a_(j-1), and its net torque.

    a_prev is a_(j-1) from ABA, kept in S; for j = 2 it is also logged in DDQ[k] when k >= 0.
    """
    src_v = _DQ if j == 2 else _Q2 + 2 * (j - 3) + 1
    dst = _Q2 + 2 * (j - 2)
    for i in range(S.shape[1]):
        S[_A1 + j - 2, i] = a_prev[i]
        S[dst, i] = S[_Q, i] + c * S[src_v, i]
        S[dst + 1, i] = S[_DQ, i] + c * a_prev[i]
    net_torque(S, dst + 1)
    if j == 2 and k >= 0:
        for i in range(S.shape[1]):
            DDQ[k, i] = a_prev[i]


@njit(cache=True)
def plant_update(S, a4, h6, Q, DQ, k):
    """RK4 combination of the four stages into (q, dq), copied into row k of Q and DQ."""
    for i in range(S.shape[1]):
        v2, v3, v4 = S[_Q2 + 1, i], S[_Q2 + 3, i], S[_Q2 + 5, i]
        a1, a2, a3 = S[_A1, i], S[_A1 + 1, i], S[_A1 + 2, i]
        S[_Q, i] = S[_Q, i] + h6 * (S[_DQ, i] + (v2 + v2) + (v3 + v3) + v4)
        S[_DQ, i] = S[_DQ, i] + h6 * (a1 + (a2 + a2) + (a3 + a3) + a4[i])
        Q[k, i] = S[_Q, i]
        DQ[k, i] = S[_DQ, i]


@njit(cache=True)
def kinetic_energy(B, dq):
    """1/2 dq^T B dq from the upper triangle of B (what Pinocchio's CRBA fills)."""
    n = dq.size
    e = 0.0
    for i in range(n):
        e += 0.5 * B[i, i] * dq[i] * dq[i]
        for j in range(i + 1, n):
            e += B[i, j] * dq[i] * dq[j]
    return e


@njit(cache=True)
def state_ok(TAU, k0, k1, S, lo, hi, B, e_max):
    """True when TAU[k0:k1] and (q, dq) = S[0], S[1] are finite, q lies within [lo, hi] and
    the kinetic energy is at most e_max (the cheap path of the simulator's checks)."""
    for k in range(k0, k1):
        for i in range(TAU.shape[1]):
            if not math.isfinite(TAU[k, i]):
                return False
    for i in range(S.shape[1]):
        q, v = S[_Q, i], S[_DQ, i]
        if not (math.isfinite(q) and math.isfinite(v)) or q < lo[i] or q > hi[i]:
            return False
    return kinetic_energy(B, S[_DQ]) <= e_max
