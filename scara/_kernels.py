"""Compiled per-step arithmetic for the hot loops (Numba).

Pinocchio's algorithms cost about a microsecond per call for this arm; the NumPy operations
between them cost about 0.3 us each on 4-vectors, mostly dispatch, and a plain RK4 step or
control law needs dozens of them. Each kernel here fuses the arithmetic between two
Pinocchio calls into one compiled call (about 0.4 us), writing into buffers the caller owns.
The rigid-body algorithms stay in Pinocchio.

Each kernel writes out its textbook formula; the tests hold them against the same formulas
in NumPy (tests/test_simulation.py, tests/test_control.py) and the seed study's numbers are
those of the former NumPy loops to 1e-12. Compiled code is cached next to this file
(``cache=True``): the first run of a fresh install compiles it once, in about 20 s.
"""

from __future__ import annotations

import math
from pathlib import Path

import numba
import numpy as np
from numba import njit

from scara import kinematics as kin

TWO_PI = 2.0 * math.pi


def cached() -> bool:
    """Whether Numba's cache holds compiled code of this module (else first calls compile it).

    Looks where Numba writes it: ``__pycache__`` beside this file, ``NUMBA_CACHE_DIR``, or the
    user-wide cache for a read-only install.
    """
    here = Path(__file__)
    dirs = [here.parent / "__pycache__", Path.home() / ".cache" / "numba"]
    cache_dir = getattr(numba.config, "CACHE_DIR", "")  # NUMBA_CACHE_DIR
    if cache_dir:
        dirs.append(Path(cache_dir))
    return any(any(d.rglob(f"{here.stem}.*.nbi")) for d in dirs if d.is_dir())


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
def solve(A, B):
    """X with A X = B (A n x n, B n x m): Gaussian elimination with partial pivoting.

    The algorithm of LAPACK's dgesv, written out for the 3 x 3 and 4 x 4 systems of the hot
    loops, where a call to np.linalg.solve costs ten times the arithmetic. A is not checked
    for singularity: callers solve only away from singularities (or damped).
    """
    n, m = B.shape
    M = np.empty((n, n + m))
    M[:, :n] = A
    M[:, n:] = B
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
    X = np.empty((n, m))
    for i in range(n - 1, -1, -1):
        for col in range(m):
            s = M[i, n + col]
            for j in range(i + 1, n):
                s -= M[i, j] * X[j, col]
            X[i, col] = s / M[i, i]
    return X


@njit(cache=True)
def solve_vector(A, b):
    """x with A x = b (see :func:`solve`)."""
    return solve(A, b.reshape((b.size, 1)))[:, 0]


# ---------------------------------------------------------------------------------------------
# Plant: RK4 on ddq = ABA(q, dq, tau - F_v dq - F_c sign(dq)), torque held over the step.
# Numba's dispatch costs about 70 ns per array argument, so the plant's vectors are rows of
# one workspace array S (see PLANT_ROWS); Pinocchio reads and writes views of its rows.
# ---------------------------------------------------------------------------------------------

#: Rows of the plant workspace S (nv columns): state, held torque, friction, stage states.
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
)
_Q, _DQ, _TE, _FV, _FC, _DEXT, _TN, _Q2, _A1 = (
    PLANT_ROWS.index(r) for r in ("q", "dq", "te", "fv", "fc", "d_ext", "tau_net", "q2", "a1")
)


@njit(cache=True)
def plant_hold(S, tau, TAU, k):
    """Log TAU[k] = tau; held torque te = tau + d_ext and its net torque te - friction(dq)."""
    for i in range(S.shape[1]):
        TAU[k, i] = tau[i]
        S[_TE, i] = tau[i] + S[_DEXT, i]
    net_torque(S, _DQ)


@njit(cache=True)
def net_torque(S, v_row):
    """tau_net = te - F_v v - F_c sign(v) for the velocity in row v_row of S."""
    for i in range(S.shape[1]):
        v = S[v_row, i]
        S[_TN, i] = S[_TE, i] - S[_FV, i] * v - S[_FC, i] * sign(v)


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


@njit(cache=True)
def add_friction(tau, dq, F):
    """tau += F_v dq + F_c sign(dq) in place, F = [F_v; F_c] (2, nv): friction compensation."""
    for i in range(tau.size):
        tau[i] = tau[i] + F[0, i] * dq[i] + F[1, i] * sign(dq[i])


# ---------------------------------------------------------------------------------------------
# Controllers
# ---------------------------------------------------------------------------------------------


@njit(cache=True)
def robust_accel(k, q, dq, R, G, W, w_norm, rho, eps):
    """y = ddq_d + [KP KD] xi + w(z), z = D^T Q xi, xi = [e, de], e = q_d - q; |w| in w_norm[k].

    R[k] = [q_d, dq_d, ddq_d]; G = [D^T Q; KP KD] (2 n, 2 n); W = [xi, z, y] (workspace).
    """
    n = q.size
    for i in range(n):
        W[i] = R[k, i] - q[i]
        W[n + i] = R[k, n + i] - dq[i]
    nz2 = 0.0
    for i in range(n):
        s = 0.0
        for j in range(2 * n):
            s += G[i, j] * W[j]
        W[2 * n + i] = s
        nz2 += s * s
    nz = math.sqrt(nz2)
    w_norm[k] = rho * min(1.0, nz / eps)
    gain = rho / (nz if nz >= eps else eps)
    for i in range(n):
        s = 0.0
        for j in range(2 * n):
            s += G[n + i, j] * W[j]
        W[3 * n + i] = R[k, 2 * n + i] + s + W[2 * n + i] * gain


#: Rows of the Slotine-Li workspace W (nv columns).
SLOTINE_LI_ROWS = ("dq_r", "ddq_r", "sigma", "v_plus", "v_minus", "half_ddq_r", "lambda", "kd")


@njit(cache=True)
def slotine_li_references(k, q, dq, R, W, c):
    """Rows of W: dq_r = dq_d + Lambda e, ddq_r = ddq_d + Lambda de, sigma = dq_r - dq, and
    the regressors' arguments c (dq + dq_r), (dq - dq_r) / 2, ddq_r / 2; R[k] = [q_d, dq_d,
    ddq_d] (see :func:`scara.dynamics.regressor`)."""
    n = q.size
    for i in range(n):
        lam = W[6, i]
        e = R[k, i] - q[i]
        de = R[k, n + i] - dq[i]
        W[0, i] = R[k, n + i] + lam * e
        W[1, i] = R[k, 2 * n + i] + lam * de
        W[2, i] = W[0, i] - dq[i]
        W[3, i] = c * (dq[i] + W[0, i])
        W[4, i] = 0.5 * (dq[i] - W[0, i])
        W[5, i] = 0.5 * W[1, i]


@njit(cache=True)
def _polar(yp, ym):
    """One inertial entry of the Slotine-Li regressor from its two Pinocchio terms."""
    return 2.0 * yp - ym


@njit(cache=True)
def polarised_regressor(Yp, Ym, dq_r, ddq_r, Y):
    """Y = [2 Yp - Ym, diag(ddq_r), diag(dq_r)] (see :func:`scara.dynamics.regressor`)."""
    nv, n_in = Yp.shape
    for i in range(nv):
        for j in range(n_in):
            Y[i, j] = _polar(Yp[i, j], Ym[i, j])
        Y[i, n_in + i] = ddq_r[i]
        Y[i, n_in + nv + i] = dq_r[i]


@njit(cache=True)
def slotine_li_update(k, Yp, Ym, W, P, pi_log):
    """u = Y pi^ + KD sigma (returned); pi^ += dt K_pi^-1 Y^T sigma, Y from its two terms.

    One pass over the regressor, which is not stored. P = [pi^; dt K_pi^-1] (2, n_par),
    pi^ updated in place and logged (before) in pi_log[k]; W: :data:`SLOTINE_LI_ROWS`.
    """
    nv, n_in = Yp.shape
    npar = P.shape[1]
    dq_r, ddq_r, sigma, kd = W[0], W[1], W[2], W[7]
    for j in range(npar):
        pi_log[k, j] = P[0, j]
    u = np.empty(nv)
    g = np.zeros(npar)  # Y^T sigma
    for i in range(nv):
        s = 0.0
        for j in range(n_in):
            y = _polar(Yp[i, j], Ym[i, j])
            s += y * P[0, j]
            g[j] += y * sigma[i]
        # the armature and friction columns: Y[i, n_in + i] = ddq_r, Y[i, n_in + nv + i] = dq_r
        s += ddq_r[i] * P[0, n_in + i]
        s += dq_r[i] * P[0, n_in + nv + i]
        g[n_in + i] += ddq_r[i] * sigma[i]
        g[n_in + nv + i] += dq_r[i] * sigma[i]
        u[i] = s + kd[i] * sigma[i]
    for j in range(npar):
        P[0, j] = P[0, j] + P[1, j] * g[j]
    return u


@njit(cache=True)
def pose_from_homogeneous(H, q, coeff, x):
    """SCARA pose [x, y, z, phi] from the end-effector placement H (4 x 4) at q, into x.

    phi follows th1, th2, th4 linearly (``coeff`` = phi0, sign1, sign2, sign4) and is
    corrected by the wrapped heading of H, as :func:`scara.kinematics.pose_from_placement`.
    """
    phi_lin = coeff[0] + coeff[1] * q[0] + coeff[2] * q[1] + coeff[3] * q[3]
    x[0] = H[0, 3]
    x[1] = H[1, 3]
    x[2] = H[2, 3]
    x[3] = phi_lin + wrap(math.atan2(H[1, 0], H[0, 0]) - phi_lin)


ROWS = tuple(kin.ROWS)  # rows of a 6-D frame Jacobian that form the analytic Jacobian


@njit(cache=True)
def operational_space_accel(k, q, dq, J6, Jdot6, H, R, K, C, W, integral_log):
    """Joint acceleration y = J_A^-1 (xddot_d + KD edot + KP e + KI int(e) - Jdot_A dq).

    R[k] = [x_d, xdot_d, xddot_d]; K = [KP; KD; KI] (3, 4); C = [phi0, sign1, sign2,
    sign4, a1 a2, sin_min, dt]; W = [J_A (4 rows); x; y; int(e)] (7, 4), written in place.
    Logs int(e) in integral_log[k] and advances it by dt e. Returns |sin th2| (from the 2 x 2
    planar block of J_A); below sin_min it stops there, y and the integral untouched.
    """
    for r in range(4):
        for j in range(4):
            W[r, j] = J6[ROWS[r], j]
    pose_from_homogeneous(H, q, C[:4], W[4])
    s = abs(W[0, 0] * W[1, 1] - W[0, 1] * W[1, 0]) / C[4]
    if s < C[5]:
        return s
    a = np.empty(4)
    for i in range(4):
        e = R[k, i] - W[4, i]
        if i == 3:
            e = wrap(e)
        jdq = 0.0
        jddq = 0.0
        for j in range(4):
            jdq += W[i, j] * dq[j]
            jddq += Jdot6[ROWS[i], j] * dq[j]
        edot = R[k, 4 + i] - jdq
        a[i] = R[k, 8 + i] + K[1, i] * edot + K[0, i] * e + K[2, i] * W[6, i] - jddq
        integral_log[k, i] = W[6, i]
        W[6, i] = W[6, i] + C[6] * e
    W[5] = solve_vector(W[:4], a)
    return s


# ---------------------------------------------------------------------------------------------
# CLIK (scara.clik.solve): one call per step after the Pinocchio calls
# ---------------------------------------------------------------------------------------------

#: Scheme numbers of :func:`clik_step`, in the order of scara.clik.SCHEMES.
CLIK_SCHEMES = ("inverse", "transpose", "pseudoinverse", "second_order")
#: Entries of the constants vector C of :func:`clik_step`.
CLIK_CONSTANTS = ("dt", "sin_min", "damping", "a1", "a2", "phi0", "sign1", "sign2", "sign4", "k0")


@njit(cache=True)
def _matvec(A, x, out):
    for i in range(out.size):
        s = 0.0
        for j in range(x.size):
            s += A[i, j] * x[j]
        out[i] = s


@njit(cache=True)
def _gram(J):
    """J J^T."""
    m, n = J.shape
    A = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            s = 0.0
            for c in range(n):
                s += J[i, c] * J[j, c]
            A[i, j] = s
    return A


@njit(cache=True)
def _damped_solve(J, lam2, v, out):
    """out = J^T (J J^T + lam2 I)^-1 v (damped least squares)."""
    m, n = J.shape
    A = _gram(J)
    for i in range(m):
        A[i, i] += lam2
    w = solve_vector(A, v)
    for j in range(n):
        s = 0.0
        for i in range(m):
            s += J[i, j] * w[i]
        out[j] = s


@njit(cache=True)
def _damping2(s, sin_min, damping):
    """lambda^2 of the damped inverse at closeness s; -1 when undamped and singular."""
    if s >= sin_min:
        return 0.0
    if damping < 0.0:
        return -1.0
    return damping * damping * (1.0 - (s / sin_min) ** 2)


@njit(cache=True)
def _det3(A):
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


@njit(cache=True)
def reduced_manipulability_gradient(Jr, A, w, D1, D2, moving, g):
    """g = dw/dq for w = sqrt(det(Jr Jr^T)), A = Jr Jr^T (see scara.clik, same name).

    dw/dq_i = w tr(J^+ dJ/dq_i), the sum of the entries of (A^-1 Jr) * dJ_i; D1, D2 are the
    6-D partials dJ/dq_i for the (at most two) joints i in ``moving``; the others are 0.
    """
    AinvJ = solve(A, Jr)  # (J J^T)^-1 J = (J^+)^T
    for i in range(g.size):
        g[i] = 0.0
    for m in range(moving.size):
        Dm = D1 if m == 0 else D2
        s = 0.0
        for r in range(3):
            for j in range(4):
                s += AinvJ[r, j] * Dm[ROWS[r + 1], j]
        g[moving[m]] = w * s


@njit(cache=True)
def clik_step(k, scheme, J6, H, D1, D2, moving, S, R, K, C, Q, DQ, DDQ, X, JH):
    """One CLIK step at t_k (see :mod:`scara.clik` for the schemes and the integration rule).

    J6: frame Jacobian at q; H: end-effector placement; D1, D2: for ``second_order`` D1 is
    dJ/dt at (q, dq), for ``pseudoinverse`` the partials dJ/dq_i for i in ``moving``.
    S = [q; dq] (state, advanced in place); R[k] = [x_d, xdot_d, xddot_d]; K = [K or KP; KD]
    (2, 4, 4), the pseudoinverse's K in the top-left 3 x 3; C: :data:`CLIK_CONSTANTS`
    (damping < 0: none). Logs q, dq, ddq, the pose and J_A in row k.

    Returns -1, or the closeness to the singularity when it stops there (no damping): the
    step is then not taken.
    """
    dt, sin_min, damping = C[0], C[1], C[2]
    q = S[0]
    dq = S[1]
    J = np.empty((4, 4))
    for r in range(4):
        for j in range(4):
            J[r, j] = J6[ROWS[r], j]
    x = np.empty(4)
    pose_from_homogeneous(H, q, C[5:9], x)
    e = np.empty(4)
    for i in range(4):
        e[i] = R[k, i] - x[i]
    e[3] = wrap(e[3])
    ddq = np.zeros(4)
    dq_new = np.empty(4)
    v = np.empty(4)
    if scheme == 2:  # pseudoinverse on the rows y, z, phi
        Jr = J[1:]
        A = _gram(Jr)
        w = math.sqrt(max(0.0, _det3(A)))
        lam2 = _damping2(w / (C[3] + C[4]), sin_min, damping)
        if lam2 < 0.0:
            return w / (C[3] + C[4])
        v3 = np.empty(3)
        Ke = np.empty(3)
        _matvec(K[0, :3, :3], e[1:], Ke)
        for i in range(3):
            v3[i] = R[k, 5 + i] + Ke[i]
        k0 = C[9]
        if k0 > 0.0:
            g = np.empty(4)
            reduced_manipulability_gradient(Jr, A, w, D1, D2, moving, g)
            for i in range(4):
                g[i] = k0 * g[i]
            Jg = np.empty(3)
            _matvec(Jr, g, Jg)
            for i in range(3):
                v3[i] = v3[i] - Jg[i]
        else:
            g = np.zeros(4)
        if lam2 > 0.0:
            for i in range(3):
                A[i, i] += lam2
        y = solve_vector(A, v3)
        for j in range(4):
            s = 0.0
            for i in range(3):
                s += Jr[i, j] * y[i]
            dq_new[j] = s + g[j] if k0 > 0.0 else s
    else:
        closeness = abs(J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) / (C[3] * C[4])
        Ke = np.empty(4)
        _matvec(K[0], e, Ke)
        if scheme == 1:  # transpose
            for j in range(4):
                s = 0.0
                for i in range(4):
                    s += J[i, j] * Ke[i]
                dq_new[j] = s
        else:
            lam2 = _damping2(closeness, sin_min, damping)
            if lam2 < 0.0:
                return closeness
            if scheme == 0:  # inverse
                for i in range(4):
                    v[i] = R[k, 4 + i] + Ke[i]
            else:  # second order: xddot_d + KD edot + KP e - Jdot dq, edot = xdot_d - J dq
                Jdq = np.empty(4)
                _matvec(J, dq, Jdq)
                edot = np.empty(4)
                for i in range(4):
                    edot[i] = R[k, 4 + i] - Jdq[i]
                KDe = np.empty(4)
                _matvec(K[1], edot, KDe)
                for i in range(4):
                    jd = 0.0
                    for j in range(4):
                        jd += D1[ROWS[i], j] * dq[j]
                    v[i] = R[k, 8 + i] + KDe[i] + Ke[i] - jd
            out = ddq if scheme == 3 else dq_new
            if lam2 == 0.0:
                out[:] = solve_vector(J, v)
            else:
                _damped_solve(J, lam2, v, out)
    for i in range(4):
        Q[k, i] = q[i]
        X[k, i] = x[i]
        DDQ[k, i] = ddq[i]
        for j in range(4):
            JH[k, i, j] = J[i, j]
    if scheme == 3:
        for i in range(4):
            DQ[k, i] = dq[i]
            q[i] = q[i] + dt * dq[i] + (0.5 * dt * dt) * ddq[i]
            dq[i] = dq[i] + dt * ddq[i]
    else:
        for i in range(4):
            DQ[k, i] = dq_new[i]
            dq[i] = dq_new[i]
            q[i] = q[i] + dt * dq_new[i]
    return -1.0
