"""The CLIK registry and each scheme's compiled step against its formula written in NumPy.

Every compiled step (scara.clik.inverse, transpose, pseudoinverse, second_order) is called on
random states (seeded) and compared with the textbook formula written here independently:
np.linalg.solve and np.linalg.pinv for the inverses, np.angle for the wrapped heading. The
tolerance is 1e-10 relative to the size of the quantity (a few hundred roundings of 4 x 4
solves on well-conditioned random Jacobians).
"""

from __future__ import annotations

import numpy as np
import pytest
from scara.clik.base import Scheme, constants
from scara.clik.inverse import inverse_step
from scara.clik.pseudoinverse import manipulability_gradient, pseudoinverse_step
from scara.clik.second_order import WORK_SHAPE, second_order_acceleration, second_order_step
from scara.clik.transpose import transpose_step
from scara.errors import InputError
from scara.trajectory import build

import scara
from scara import clik
from scara import kinematics as kin

ROWS = [0, 1, 2, 5]  # vx, vy, vz, wz of a 6-D Jacobian
A1A2, REACH = 0.25, 1.0  # a1 a2 [m^2], a1 + a2 [m] of the reference arm
HEADING = np.array([0.2, 1.0, 1.0, -1.0])  # phi = phi0 + th1 + th2 - th4
TOL = 1e-10


def consts(dt: float, sin_min: float, damping: float, k0: float = 0.0) -> np.ndarray:
    """The steps' constants record for the reference arm's a1 a2, a1 + a2 and heading."""
    return constants(dt, sin_min, damping, A1A2, REACH, k0, HEADING)


def wrap(a):
    return np.angle(np.exp(1j * np.asarray(a)))  # (-pi, pi]


def pose(H, q):
    """[x, y, z, phi]: the linear heading, corrected by the wrapped heading of H."""
    phi_lin = HEADING[0] + HEADING[1] * q[0] + HEADING[2] * q[1] + HEADING[3] * q[3]
    return np.r_[H[:3, 3], phi_lin + wrap(np.arctan2(H[1, 0], H[0, 0]) - phi_lin)]


def error(x_d, x):
    e = x_d - x
    e[3] = wrap(e[3])
    return e


class State:
    """A random state of one step: q, dq, the Jacobians, the placement, the reference row."""

    def __init__(self, rng: np.random.Generator, k: int = 2, n: int = 5) -> None:
        self.k = k
        self.q, self.dq = rng.normal(size=4), rng.normal(size=4)
        while True:
            self.J6 = rng.normal(size=(6, 4))
            J = self.J6[ROWS]
            if np.linalg.cond(J) < 30 and abs(np.linalg.det(J[:2, :2])) / A1A2 > 0.1:
                break
        self.Jdot6 = rng.normal(size=(6, 4))
        psi = rng.uniform(-np.pi, np.pi)
        self.H = np.eye(4)
        self.H[:2, :2] = [[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]]
        self.H[:3, 3] = rng.normal(size=3)
        self.R = rng.normal(size=(n, 12))
        self.S = np.vstack([self.q, self.dq])
        self.logs = tuple(np.zeros((n, 4)) for _ in range(4)) + (np.zeros((n, 4, 4)),)

    @property
    def J(self) -> np.ndarray:
        return self.J6[ROWS]

    def x_d(self) -> np.ndarray:
        return self.R[self.k, :4]

    def assert_logged(self, x, dq_k) -> None:
        Q, DQ, _, X, JH = self.logs
        k = self.k
        np.testing.assert_array_equal(Q[k], self.q)
        np.testing.assert_allclose(X[k], x, rtol=0, atol=TOL)
        np.testing.assert_array_equal(JH[k], self.J)
        np.testing.assert_allclose(DQ[k], dq_k, rtol=0, atol=TOL * max(1.0, np.abs(dq_k).max()))


def assert_euler(st: State, dq_k: np.ndarray, dt: float) -> None:
    scale = max(1.0, np.abs(dq_k).max())
    np.testing.assert_allclose(st.S[1], dq_k, rtol=0, atol=TOL * scale)
    np.testing.assert_allclose(st.S[0], st.q + dt * dq_k, rtol=0, atol=TOL * scale)


@pytest.mark.parametrize("seed", range(5))
def test_inverse_step_is_the_inverse_jacobian_law(seed) -> None:
    """dq = J_A^-1 (xdot_d + K e), q+ = q + dt dq."""
    st, rng, dt = State(np.random.default_rng(seed)), np.random.default_rng(100 + seed), 1e-3
    K = np.diag(rng.uniform(1, 100, size=4))
    c = inverse_step(st.k, st.J6, st.H, st.S, st.R, K, consts(dt, 1e-3, -1.0), *st.logs)
    assert c == -1.0
    x = pose(st.H, st.q)
    dq_k = np.linalg.solve(st.J, st.R[st.k, 4:8] + K @ error(st.x_d(), x))
    st.assert_logged(x, dq_k)
    assert_euler(st, dq_k, dt)


def test_inverse_step_damps_near_the_singularity_and_stops_without_damping() -> None:
    """Below sin_min: dq = J^T (J J^T + lambda^2 I)^-1 v, lambda^2 = lambda0^2 (1 - (s/s_min)^2);
    without damping the step returns s and leaves the state alone."""
    st, dt, sin_min, lam0 = State(np.random.default_rng(7)), 1e-3, 50.0, 0.3
    K = 10.0 * np.eye(4)
    s = abs(np.linalg.det(st.J[:2, :2])) / A1A2
    assert s < sin_min
    S0 = st.S.copy()
    c = inverse_step(st.k, st.J6, st.H, st.S, st.R, K, consts(dt, sin_min, -1.0), *st.logs)
    assert c == pytest.approx(s, rel=1e-14)
    np.testing.assert_array_equal(st.S, S0)
    inverse_step(st.k, st.J6, st.H, st.S, st.R, K, consts(dt, sin_min, lam0), *st.logs)
    lam2 = lam0**2 * (1.0 - (s / sin_min) ** 2)
    J = st.J
    v = st.R[st.k, 4:8] + K @ error(st.x_d(), pose(st.H, st.q))
    assert_euler(st, J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(4), v), dt)


@pytest.mark.parametrize("seed", range(5))
def test_transpose_step_is_the_transpose_law(seed) -> None:
    """dq = J_A^T K e."""
    st, dt = State(np.random.default_rng(seed)), 1e-3
    K = np.diag(np.random.default_rng(50 + seed).uniform(1, 10, size=4))
    assert transpose_step(st.k, st.J6, st.H, st.S, st.R, K, consts(dt, 0, 0), *st.logs) == -1.0
    x = pose(st.H, st.q)
    dq_k = st.J.T @ K @ error(st.x_d(), x)
    st.assert_logged(x, dq_k)
    assert_euler(st, dq_k, dt)


@pytest.mark.parametrize("k0", [0.0, 1.5])
@pytest.mark.parametrize("seed", range(4))
def test_pseudoinverse_step_is_the_null_space_law(seed, k0) -> None:
    """dq = J^+ (xdot_d + K e) + (I - J^+ J) k0 grad w, J = rows (y, z, phi),
    dw/dq_i = w tr(J^+ dJ/dq_i) for the moving joints (here 0 and 2), J^+ from np.linalg.pinv."""
    st, rng, dt = State(np.random.default_rng(seed)), np.random.default_rng(200 + seed), 1e-3
    K = np.diag(rng.uniform(1, 10, size=3))
    D1, D2 = rng.normal(size=(6, 4)), rng.normal(size=(6, 4))
    moving = np.array([0, 2], dtype=np.int64)
    c = pseudoinverse_step(
        st.k, st.J6, st.H, D1, D2, moving, st.S, st.R, K, consts(dt, 1e-6, -1.0, k0), *st.logs
    )
    assert c == -1.0
    Jr = st.J[1:]
    P = np.linalg.pinv(Jr)
    w = np.sqrt(np.linalg.det(Jr @ Jr.T))
    grad = np.zeros(4)
    for i, D in zip(moving, (D1, D2)):
        grad[i] = w * np.trace(P @ D[ROWS][1:])
    x = pose(st.H, st.q)
    e = error(st.x_d(), x)
    dq_k = P @ (st.R[st.k, 5:8] + K @ e[1:]) + (np.eye(4) - P @ Jr) @ (k0 * grad)
    st.assert_logged(x, dq_k)
    assert_euler(st, dq_k, dt)
    g = np.empty(4)
    manipulability_gradient(Jr.copy(), Jr @ Jr.T, w, D1, D2, moving, g)
    np.testing.assert_allclose(g, grad, rtol=0, atol=TOL * max(1.0, np.abs(grad).max()))


@pytest.mark.parametrize("seed", range(5))
def test_second_order_step_is_the_second_order_law_integrated_exactly(seed) -> None:
    """ddq = J_A^-1 (xddot_d + KD (xdot_d - J_A dq) + KP e - Jdot_A dq);
    q+ = q + dt dq + dt^2/2 ddq, dq+ = dq + dt ddq."""
    st, rng, dt = State(np.random.default_rng(seed)), np.random.default_rng(300 + seed), 1e-3
    KP, KD = np.diag(rng.uniform(1, 100, size=4)), np.diag(rng.uniform(1, 100, size=4))
    c = second_order_step(
        st.k, st.J6, st.Jdot6, st.H, st.S, st.R, KP, KD, consts(dt, 1e-3, -1.0), *st.logs
    )
    assert c == -1.0
    J, Jdot, r = st.J, st.Jdot6[ROWS], st.R[st.k]
    x = pose(st.H, st.q)
    a = r[8:] + KD @ (r[4:8] - J @ st.dq) + KP @ error(r[:4], x) - Jdot @ st.dq
    ddq = np.linalg.solve(J, a)
    st.assert_logged(x, st.dq)
    tol = TOL * max(1.0, np.abs(ddq).max())
    np.testing.assert_allclose(st.logs[2][st.k], ddq, rtol=0, atol=tol)
    np.testing.assert_allclose(st.S[0], st.q + dt * st.dq + dt**2 / 2 * ddq, rtol=0, atol=tol)
    np.testing.assert_allclose(st.S[1], st.dq + dt * ddq, rtol=0, atol=tol)


def test_second_order_acceleration_takes_a_bias_and_a_damped_inverse(rng) -> None:
    """The shared law: ddq = J^T (J J^T + lambda^2 I)^-1 (xddot + KD edot + KP e + b - Jdot dq)."""
    st = State(rng)
    KP, KD = np.diag(rng.uniform(1, 9, size=4)), np.diag(rng.uniform(1, 9, size=4))
    e, xdot, xddot, b = rng.normal(size=(4, 4))
    lam2 = 0.05
    ddq = np.empty(4)
    second_order_acceleration(st.J, st.Jdot6, st.dq, e, xdot, xddot, KP, KD, b, lam2, ddq,
                              np.zeros(WORK_SHAPE))  # fmt: skip
    J = st.J
    a = xddot + KD @ (xdot - J @ st.dq) + KP @ e + b - st.Jdot6[ROWS] @ st.dq
    expected = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(4), a)
    np.testing.assert_allclose(ddq, expected, rtol=0, atol=TOL * np.abs(expected).max())


# ------------------------------------------------------------------------------------------
# The registry: every scheme through the same properties
# ------------------------------------------------------------------------------------------

SHORT = {"duration": 1.5, "waypoints": [[0.45, 0.25, 0.2, 0.3], [0.45, 0.30, 0.25, 0.5]]}
FAST = {  # gains for a 1.5 s path (the transpose K within 2 / (dt ||J||^2))
    "inverse": {"K": 100.0},
    "transpose": {"K": 200.0},
    "pseudoinverse": {"K": 100.0, "k0": 1.0},
    "second_order": {"KP": 400.0, "KD": 40.0},
}


def test_registry_maps_each_name_to_its_scheme_class() -> None:
    assert list(clik.SCHEMES) == ["inverse", "transpose", "pseudoinverse", "second_order"]
    for name, cls in clik.SCHEMES.items():
        assert issubclass(cls, Scheme) and cls.name == name
        assert clik.DEFAULT_GAINS[name] == cls.default_gains
        assert cls.__module__ == f"scara.motion.clik.{name}"
    assert set(FAST) == set(clik.SCHEMES)  # a new scheme needs its gains in this test


def test_unknown_scheme_is_refused_with_the_known_names(robot) -> None:
    with pytest.raises(InputError, match="inverse, transpose, pseudoinverse, second_order"):
        clik.solve(robot, build(SHORT), "euler")


@pytest.mark.parametrize("scheme", list(clik.SCHEMES))
def test_every_scheme_converges_finite_and_deterministic(robot, scheme) -> None:
    """From a start 5 cm / 0.05 rad off, the tracked error falls below 2 % of its start
    within 1 s (the transpose scheme to its lag of about (J J^T K)^-1 xdot_d); every array is
    finite, and a second run is bit-identical."""
    traj = build(SHORT)
    q0 = kin.inverse_kinematics(robot, traj.sample(0.0).x) + np.array([0.05, -0.05, 0.02, 0.05])
    runs = [clik.solve(robot, traj, scheme, dt=1e-3, q0=q0, **FAST[scheme]) for _ in range(2)]
    res = runs[0]
    for key in ("q", "dq", "ddq", "x", "manipulability", "manipulability_reduced"):
        assert np.isfinite(getattr(res, key)).all(), key
        np.testing.assert_array_equal(getattr(runs[1], key), getattr(res, key), err_msg=key)
    err = np.linalg.norm(res.error()[:, list(res.tracked)], axis=1)
    settled = err[res.t >= 1.0].max()
    assert settled < (0.05 if scheme == "transpose" else 0.02) * err[0]
    assert res.tracked == clik.SCHEMES[scheme].tracked


def test_the_steps_pose_is_the_kinematics_pose(robot, rng) -> None:
    """The pose each step logs is scara.kinematics.pose at the logged q (the one helper)."""
    traj = build(SHORT)
    res = clik.solve(robot, traj, "inverse", duration=0.2)
    for k in rng.integers(0, len(res.t), size=5):
        np.testing.assert_allclose(res.x[k], kin.pose(robot, res.q[k]), rtol=0, atol=1e-14)
    assert isinstance(robot, scara.Robot)


@pytest.mark.parametrize("scheme", ["pseudoinverse", "inverse"])
def test_joint_limit_counts_agree_with_a_recount_from_q(scheme) -> None:
    """The result's per-joint count of samples outside the URDF limits and the worst
    excursion, against a recount from q and the robot's limits. On the seed path's first
    20 s the pseudoinverse scheme drives th2 past its 165 deg limit; the inverse one stays
    inside (count 0, excursion 0)."""
    robot = scara.load_robot()
    traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    res = clik.solve(robot, traj, scheme, duration=20.0)
    m = res.metrics()
    lo, hi = robot.q_lower, robot.q_upper
    outside = (res.q < lo) | (res.q > hi)
    assert m["joint_limit_samples"] == outside.sum(axis=0).tolist()
    excursion = np.maximum(np.maximum(lo - res.q, res.q - hi).max(axis=0), 0.0)
    assert m["joint_limit_excursion"] == excursion.tolist()
    assert m["n_samples"] == len(res.t)
    if scheme == "pseudoinverse":
        assert m["joint_limit_samples"][1] > 0 and m["joint_limit_excursion"][1] > 0.01
    else:
        assert m["joint_limit_samples"] == [0, 0, 0, 0]


def test_joint_limits_round_trip_through_the_run_file(tmp_path) -> None:
    robot = scara.load_robot()
    traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    res = clik.solve(robot, traj, "inverse", duration=0.5)
    res.save(tmp_path / "r.npz")
    back = clik.ClikResult.load(tmp_path / "r.npz")
    assert back.q_lower.tolist() == robot.q_lower.tolist()
    assert back.metrics() == res.metrics()
