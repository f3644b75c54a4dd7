"""Each controller's compiled law against its formula written independently in NumPy.

The law functions (scara.control.robust.robust_acceleration, scara.control.adaptive's
slotine_li_references and slotine_li_update, scara.control.operational_space's
operational_space_acceleration) are called on random states, gains and regressors (seeded)
and compared with the textbook formulas (Siciliano et al., sec. 8.5.3, 8.5.4, 8.6.2) written
here with NumPy, to 1e-12 relative (1e-10 where a 4 x 4 solve is involved). The controllers'
torques, with Pinocchio's dynamics around the laws, are checked in tests/test_control.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from scara.clik.second_order import WORK_SHAPE
from scara.control.adaptive import SLOTINE_LI_ROWS, slotine_li_references, slotine_li_update
from scara.control.computed_torque import computed_torque_acceleration
from scara.control.operational_space import (
    LAW_ROWS,
    finish_torque,
    integrate_error,
    law_constants,
    operational_space_acceleration,
)
from scara.control.pd_gravity import pd_gravity_torque
from scara.control.robust import robust_acceleration
from scara.dynamics import POLAR_C

import scara

ROWS = [0, 1, 2, 5]
HEADING = np.array([0.2, 1.0, 1.0, -1.0])
A1A2 = 0.25


def rel_err(a, b) -> float:
    return float(np.abs(np.asarray(a) - b).max() / max(1.0, np.abs(b).max()))


@pytest.mark.parametrize("inside", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_robust_acceleration_is_the_robust_law(seed, inside) -> None:
    """y = ddq_d + KD de + KP e + w, w = rho z / ||z|| outside the boundary layer and
    rho z / eps inside, z = D^T Q [e; de]; returns ||w||."""
    rng = np.random.default_rng(seed)
    n, k = 4, 3
    R = rng.normal(size=(6, 3 * n))
    q, dq = rng.normal(size=n), rng.normal(size=n)
    DtQ = rng.normal(size=(n, 2 * n))
    kp, kd = rng.uniform(1, 100, size=n), rng.uniform(1, 100, size=n)
    rho = 10.0
    e, de = R[k, :n] - q, R[k, n : 2 * n] - dq
    z = DtQ @ np.r_[e, de]
    eps = 10.0 * np.linalg.norm(z) if inside else 0.01 * np.linalg.norm(z)
    w = rho * z / (eps if inside else np.linalg.norm(z))
    y, z_out = np.empty(n), np.empty(n)
    w_norm = robust_acceleration(k, R, q, dq, DtQ, kp, kd, rho, eps, z_out, y)
    assert rel_err(y, R[k, 2 * n :] + kd * de + kp * e + w) < 1e-12
    assert rel_err(z_out, z) < 1e-12
    assert w_norm == pytest.approx(np.linalg.norm(w), rel=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_slotine_li_law_is_the_adaptive_law(seed) -> None:
    """dq_r = dq_d + Lambda e, ddq_r = ddq_d + Lambda de, sigma = dq_r - dq;
    Y = [2 Yp - Ym, diag(ddq_r), diag(dq_r)], u = Y pi^ + KD sigma,
    pi^+ = pi^ + dt K_pi^-1 Y^T sigma (pi^ logged before the update)."""
    rng = np.random.default_rng(seed)
    n, n_in, k = 4, 40, 2
    R = rng.normal(size=(5, 3 * n))
    q, dq = rng.normal(size=n), rng.normal(size=n)
    lam, kd = rng.uniform(0.5, 2, size=n), rng.uniform(100, 2000, size=n)
    W = np.zeros((len(SLOTINE_LI_ROWS), n))
    slotine_li_references(k, R, q, dq, lam, W)
    dq_r = R[k, n : 2 * n] + lam * (R[k, :n] - q)
    ddq_r = R[k, 2 * n :] + lam * (R[k, n : 2 * n] - dq)
    sigma = dq_r - dq
    rows = dict(zip(SLOTINE_LI_ROWS, W))
    expected = {
        "dq_r": dq_r,
        "ddq_r": ddq_r,
        "sigma": sigma,
        "v_plus": (dq + dq_r) / (2 * np.sqrt(2)),
        "v_minus": (dq - dq_r) / 2,
        "half_ddq_r": ddq_r / 2,
    }
    for name, value in expected.items():
        assert rel_err(rows[name], value) < 1e-12, name
    assert POLAR_C == pytest.approx(1 / (2 * np.sqrt(2)), rel=1e-15)

    Yp, Ym = rng.normal(size=(n, n_in)), rng.normal(size=(n, n_in))
    n_par = n_in + 2 * n
    pi = rng.normal(size=n_par)
    P = np.vstack([pi, rng.uniform(1e-3, 1e-2, size=n_par)])
    pi_log, Y_work = np.zeros((5, n_par)), np.zeros((n, n_par))
    TT = np.zeros((2, 5, n))  # the plant applied what was commanded
    u = slotine_li_update(k, Yp, Ym, W, kd, P, pi_log, Y_work, TT)
    Y = np.hstack([2 * Yp - Ym, np.diag(ddq_r), np.diag(dq_r)])
    assert rel_err(u, Y @ pi + kd * sigma) < 1e-12
    assert rel_err(P[0], pi + P[1] * (Y.T @ sigma)) < 1e-12
    np.testing.assert_array_equal(pi_log[k], pi)


@pytest.mark.parametrize("case", ["over the limit", "not applied", "free"])
def test_slotine_li_adaptation_freezes_while_the_actuators_saturate(case) -> None:
    """pi^ held when |u_i| > limit_i (W's row limit) or the plant applied at k - 1 another
    torque than commanded (TT[0, k-1] != TT[1, k-1]); u is the law's either way."""
    rng = np.random.default_rng(7)
    n, n_in, k = 4, 40, 2
    R = rng.normal(size=(5, 3 * n))
    q, dq = rng.normal(size=n), rng.normal(size=n)
    W = np.zeros((len(SLOTINE_LI_ROWS), n))
    slotine_li_references(k, R, q, dq, np.ones(n), W)
    Yp, Ym = rng.normal(size=(n, n_in)), rng.normal(size=(n, n_in))
    n_par = n_in + 2 * n
    pi = rng.normal(size=n_par)
    P = np.vstack([pi, np.full(n_par, 1e-3)])
    kd = np.full(n, 100.0)
    Y = np.hstack([2 * Yp - Ym, np.diag(W[1]), np.diag(W[0])])
    u_law = Y @ pi + kd * W[2]
    TT = np.zeros((2, 5, n))
    W[6] = np.abs(u_law) + 1.0  # every torque within its limit
    if case == "over the limit":
        W[6, 1] = 0.5 * abs(u_law[1])
    if case == "not applied":
        TT[1, k - 1, 3] = 1.0  # commanded 1, applied 0
    u = slotine_li_update(k, Yp, Ym, W, kd, P, np.zeros((5, n_par)), np.zeros((n, n_par)), TT)
    assert rel_err(u, u_law) < 1e-12
    if case == "free":
        assert rel_err(P[0], pi + P[1] * (Y.T @ W[2])) < 1e-12
    else:
        np.testing.assert_array_equal(P[0], pi)


def _projected(p: np.ndarray, floor: float) -> np.ndarray:
    """One body's parameters with its pseudo-inertia's eigenvalues clipped at floor, in
    NumPy: J = V diag(max(lambda, floor)) V^T, then m = J_33, h = J[:3, 3],
    I = tr(S) 1 - S with S = J[:3, :3]."""
    from scara.motion.identification.consistency import pseudo_inertia

    lam, V = np.linalg.eigh(pseudo_inertia(p))
    J = V @ np.diag(np.maximum(lam, floor)) @ V.T
    S = J[:3, :3]
    I = np.trace(S) * np.eye(3) - S
    return np.array([J[3, 3], *J[:3, 3], I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


@pytest.mark.parametrize("seed", range(3))
def test_projection_clips_each_pseudo_inertia_and_the_motor_terms(seed) -> None:
    from scara.control.adaptive import project_physical

    from scara.model.physical import smallest_eigenvalues

    rng = np.random.default_rng(seed)
    pi = scara.dynamics.parameters(scara.load_robot()).copy()
    original = pi.copy()
    project_physical(pi, 4, 1e-6)
    np.testing.assert_array_equal(pi, original)  # the URDF's parameters are physical
    bad = original + rng.normal(scale=0.5, size=original.size) * np.abs(original)
    bad[0], bad[-1] = -1.0, -0.2  # a negative mass, a negative friction
    got = bad.copy()
    project_physical(got, 4, 1e-6)
    for b in range(4):
        expected = _projected(bad[10 * b : 10 * b + 10], 1e-6)
        if smallest_eigenvalues(bad, 4)[b] >= 1e-6:
            expected = bad[10 * b : 10 * b + 10]
        assert np.abs(got[10 * b : 10 * b + 10] - expected).max() < 1e-12
    assert smallest_eigenvalues(got, 4).min() >= 1e-6 * (1 - 1e-6)
    np.testing.assert_array_equal(got[40:], np.maximum(bad[40:], 0.0))


def _wrap(a):
    return np.angle(np.exp(1j * np.asarray(a)))


@pytest.mark.parametrize("seed", range(4))
def test_operational_space_acceleration_is_the_operational_space_law(seed) -> None:
    """y = J_A^-1 (xddot_d + KD (xdot_d - J_A dq) + KP e + KI int e - Jdot_A dq), e = x_d - x
    (phi wrapped), e returned too; the integral is left to integrate_error."""
    rng = np.random.default_rng(seed)
    k, dt = 1, 1e-3
    while True:
        J6 = rng.normal(size=(6, 4))
        if np.linalg.cond(J6[ROWS]) < 30 and abs(np.linalg.det(J6[:2, :2])) / A1A2 > 0.1:
            break
    Jdot6 = rng.normal(size=(6, 4))
    psi = rng.uniform(-np.pi, np.pi)
    H = np.eye(4)
    H[:2, :2] = [[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]]
    H[:3, 3] = rng.normal(size=3)
    q, dq = rng.normal(size=4), rng.normal(size=4)
    R = rng.normal(size=(3, 12))
    kp, kd, ki = (rng.uniform(1, 100, size=4) for _ in range(3))
    W = np.zeros((len(LAW_ROWS), 4))  # rows e, integral, y, limit
    e_out, integral, y = W[0], W[1], W[2]
    integral[:] = rng.normal(scale=1e-2, size=4)
    W[3] = 1.0
    before = integral.copy()
    constants = law_constants(np.diag(kp), np.diag(kd), ki, HEADING, A1A2, 1e-3)
    s = operational_space_acceleration(k, J6, Jdot6, H, q, dq, R, constants, W,
                                       np.zeros(WORK_SHAPE))  # fmt: skip
    J = J6[ROWS]
    assert s == pytest.approx(abs(np.linalg.det(J[:2, :2])) / A1A2, rel=1e-14)
    phi_lin = HEADING @ np.r_[1.0, q[[0, 1, 3]]]
    x = np.r_[H[:3, 3], phi_lin + _wrap(np.arctan2(H[1, 0], H[0, 0]) - phi_lin)]
    e = R[k, :4] - x
    e[3] = _wrap(e[3])
    a = R[k, 8:] + kd * (R[k, 4:8] - J @ dq) + kp * e + ki * before - Jdot6[ROWS] @ dq
    assert rel_err(y, np.linalg.solve(J, a)) < 1e-10
    assert rel_err(e_out, e) < 1e-12
    np.testing.assert_array_equal(integral, before)  # untouched here
    log = np.zeros((3, 4))
    same = np.zeros((2, 3, 4))  # the plant applied what was commanded
    assert integrate_error(k, W, np.zeros(4), dt, log, same)
    np.testing.assert_array_equal(log[k], before)
    assert rel_err(integral, before + dt * e) < 1e-12


def test_integrate_error_holds_while_the_torque_is_beyond_a_limit() -> None:
    """Anti-windup by clamping: integral += dt e while every |tau_i| <= limit_i; held (and
    still logged) as soon as one joint's command exceeds its limit."""
    e, dt = np.array([1.0, -2.0, 3.0, 0.5]), 1e-3
    W = np.vstack([e, np.zeros(4), np.zeros(4), [200.0, 100.0, 300.0, 20.0]])  # LAW_ROWS
    integral, log, same = W[1], np.zeros((3, 4)), np.zeros((2, 3, 4))
    assert integrate_error(0, W, np.array([10.0, -100.0, 0.0, 0.0]), dt, log, same)
    np.testing.assert_array_equal(integral, dt * e)  # at the limit: still integrating
    assert not integrate_error(1, W, np.array([0.0, 0.0, 0.0, -20.5]), dt, log, same)
    np.testing.assert_array_equal(integral, dt * e)
    np.testing.assert_array_equal(log[1], dt * e)


def test_integrate_error_holds_after_a_step_the_plant_did_not_apply_as_commanded() -> None:
    """The plant's logs: after a step whose applied torque differs from the commanded one on
    any joint (a rate limit, a plant weaker than the model), the integral holds, although
    the new command is within every limit; it advances again once they agree."""
    e, dt = np.ones(4), 1e-3
    W = np.vstack([e, np.zeros(4), np.zeros(4), np.full(4, 100.0)])  # LAW_ROWS
    P = np.zeros((2, 4, 4))  # the plant's log: applied, commanded
    P[1, 0, 2], P[0, 0, 2] = 80.0, 60.0  # step 0: the plant gave 60 of 80
    integral, log = W[1], np.zeros((4, 4))
    assert not integrate_error(1, W, np.zeros(4), dt, log, P)
    np.testing.assert_array_equal(integral, 0.0)
    assert integrate_error(2, W, np.zeros(4), dt, log, P)  # step 1 was applied as commanded
    np.testing.assert_array_equal(integral, dt * e)


def test_operational_space_acceleration_stops_at_the_singularity() -> None:
    """Below sin_min it returns |sin th2| and leaves y untouched."""
    J6 = np.zeros((6, 4))
    J6[ROWS] = np.eye(4)
    J6[1, 1] = 1e-6  # |det of the planar block| / (a1 a2) = 4e-6
    W = np.zeros((len(LAW_ROWS), 4))
    integral, y = W[1], W[2]
    integral[:], y[:] = 1.0, 7.0
    constants = law_constants(np.eye(4), np.eye(4), np.ones(4), HEADING, A1A2, 1e-3)
    s = operational_space_acceleration(0, J6, np.zeros((6, 4)), np.eye(4), np.zeros(4),
                                       np.zeros(4), np.zeros((1, 12)), constants, W,
                                       np.zeros(WORK_SHAPE))  # fmt: skip
    assert s == pytest.approx(4e-6, rel=1e-12)
    np.testing.assert_array_equal(y, 7.0)
    np.testing.assert_array_equal(integral, 1.0)


@pytest.mark.parametrize("seed", range(4))
def test_computed_torque_acceleration_is_the_inverse_dynamics_pd_law(seed) -> None:
    """y = ddq_d + KD (dq_d - dq) + KP (q_d - q) (Siciliano eq. 8.57)."""
    rng = np.random.default_rng(seed)
    n, k = 4, 2
    R = rng.normal(size=(5, 3 * n))
    q, dq = rng.normal(size=n), rng.normal(size=n)
    kp, kd = rng.uniform(1, 100, size=n), rng.uniform(1, 100, size=n)
    y = np.full(n, np.nan)
    computed_torque_acceleration(k, R, q, dq, kp, kd, y)
    expected = R[k, 2 * n :] + np.diag(kd) @ (R[k, n : 2 * n] - dq) + np.diag(kp) @ (R[k, :n] - q)
    assert rel_err(y, expected) < 1e-12


@pytest.mark.parametrize("seed", range(4))
def test_pd_gravity_torque_is_the_pd_law_plus_gravity(seed) -> None:
    """u = KP (q_d - q) + KD (dq_d - dq) + g (Siciliano eq. 8.51 along a trajectory)."""
    rng = np.random.default_rng(seed)
    n, k = 4, 1
    R = rng.normal(size=(3, 2 * n))
    q, dq, g = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n) * 50
    kp, kd = rng.uniform(10, 3000, size=n), rng.uniform(1, 300, size=n)
    tau = np.full(n, np.nan)
    pd_gravity_torque(k, R, q, dq, kp, kd, g, tau)
    expected = np.diag(kp) @ (R[k, :n] - q) + np.diag(kd) @ (R[k, n:] - dq) + g
    assert rel_err(tau, expected) < 1e-12


def test_finish_torque_adds_the_friction_then_integrates_with_anti_windup() -> None:
    """tau += F_v dq + F_c sign(dq); then the integral advances by dt e unless the torque,
    friction included, exceeds a limit (here joint 2: 99.5 + 0.64 * 1 > 100)."""
    F = np.array([[1.0, 0.64, 0.98, 0.25], [0.0, 0.0, 0.0, 0.0]])
    dq, e, limit, dt = np.array([0.5, 1.0, -0.2, 0.0]), np.ones(4), np.full(4, 100.0), 1e-3
    for base, advances in ((10.0, True), (99.5, False)):
        tau = np.array([0.0, base, 0.0, 0.0])
        W = np.vstack([e, np.zeros(4), np.zeros(4), limit])  # LAW_ROWS
        integral, log, same = W[1], np.zeros((2, 4)), np.zeros((2, 2, 4))
        assert finish_torque(0, tau, dq, F, W, dt, log, same) == advances
        np.testing.assert_allclose(tau, np.array([0.0, base, 0.0, 0.0]) + F[0] * dq, rtol=1e-15)
        np.testing.assert_array_equal(integral, dt * e if advances else np.zeros(4))


# --- the whole compiled laws: the kernels above with Pinocchio's algorithms around them ------


@pytest.fixture(scope="module")
def prepared():
    """Each built-in controller prepared on 50 ms of the seed path (model: the reference
    arm), with a random state near the reference at step k = 20."""
    from scara.control import CONTROLLERS

    import scara
    from scara import clik

    model = scara.load_robot()
    traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    t = np.arange(51) * 1e-3
    ref = clik.solve(model, traj, "second_order", dt=1e-3, duration=0.05)
    out = {}
    for name, cls in CONTROLLERS.items():
        ctrl = cls(model)
        ctrl.prepare(traj if ctrl.reference_kind == "pose" else ref, t)
        out[name] = ctrl
    return model, ref, out


def _state(model, ref, k, seed):
    rng = np.random.default_rng(seed)
    return ref.q[k] + 1e-3 * rng.normal(size=4), ref.dq[k] + 1e-2 * rng.normal(size=4)


def _rnea(model, q, dq, y):
    import pinocchio as pin

    return pin.rnea(model.model, model.model.createData(), q, dq, y)


@pytest.mark.parametrize("seed", range(3))
def test_computed_torque_law_is_rnea_of_the_pd_acceleration_plus_friction(prepared, seed):
    from scara.control.computed_torque import computed_torque_law

    model, ref, ctrls = prepared
    c, k = ctrls["computed_torque"], 20
    q, dq = _state(model, ref, k, seed)
    y = c.ddq_d[k] + c.kd * (c.dq_d[k] - dq) + c.kp * (c.q_d[k] - q)
    expected = _rnea(model, q, dq, y) + model.viscous_friction * dq
    tau = np.full(4, np.nan)
    assert computed_torque_law(k, q, dq, tau, c.law_context()) == 0
    assert rel_err(tau, expected) < 1e-12


@pytest.mark.parametrize("seed", range(3))
def test_robust_law_is_rnea_of_the_robust_acceleration_plus_friction(prepared, seed):
    from scara.control.robust import robust_law

    model, ref, ctrls = prepared
    c, k = ctrls["robust"], 20
    q, dq = _state(model, ref, k, seed)
    e, de = c.q_d[k] - q, c.dq_d[k] - dq
    z = c.DtQ @ np.r_[e, de]
    w = c.rho * z / max(np.linalg.norm(z), c.eps)
    y = c.ddq_d[k] + c.kd * de + c.kp * e + w
    expected = _rnea(model, q, dq, y) + model.viscous_friction * dq
    tau = np.full(4, np.nan)
    assert robust_law(k, q, dq, tau, c.law_context()) == 0
    assert rel_err(tau, expected) < 1e-12
    assert c.w_norm[k] == pytest.approx(np.linalg.norm(w), rel=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_pd_gravity_law_is_the_pd_torque_plus_pinocchios_gravity(prepared, seed):
    import pinocchio as pin
    from scara.control.pd_gravity import pd_gravity_law

    model, ref, ctrls = prepared
    c, k = ctrls["pd_gravity"], 20
    q, dq = _state(model, ref, k, seed)
    g = pin.computeGeneralizedGravity(model.model, model.model.createData(), q)
    expected = c.kp * (c.q_d[k] - q) + c.kd * (c.dq_d[k] - dq) + g
    tau = np.full(4, np.nan)
    assert pd_gravity_law(k, q, dq, tau, c.law_context()) == 0
    assert rel_err(tau, expected) < 1e-12


@pytest.mark.parametrize("seed", range(3))
def test_adaptive_law_is_the_slotine_li_regressor_times_the_estimate(prepared, seed):
    from scara.control.adaptive import adaptive_law
    from scara.dynamics import regressor

    model, ref, ctrls = prepared
    c, k = ctrls["adaptive"], 20
    q, dq = _state(model, ref, k, seed)
    dq_r = c.dq_d[k] + c.lam * (c.q_d[k] - q)
    ddq_r = c.ddq_d[k] + c.lam * (c.dq_d[k] - dq)
    pi = c.pi_hat.copy()
    Y = regressor(model, q, dq, dq_r, ddq_r)
    tau = np.full(4, np.nan)
    assert adaptive_law(k, q, dq, tau, c.law_context()) == 0
    assert rel_err(tau, Y @ pi + c.kd * (dq_r - dq)) < 1e-10
    assert rel_err(c.pi_hat, pi + c.dt * c.gamma * (Y.T @ (dq_r - dq))) < 1e-10


@pytest.mark.parametrize("seed", range(3))
def test_operational_space_law_is_rnea_of_its_acceleration_plus_friction(prepared, seed):
    import pinocchio as pin
    from scara.control.operational_space import operational_space_law

    model, ref, ctrls = prepared
    c, k = ctrls["operational_space"], 20
    q, dq = _state(model, ref, k, seed)
    m, d, fid = model.model, model.model.createData(), model.ee_frame_id
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    pin.computeJointJacobiansTimeVariation(m, d, q, dq)
    J6 = pin.getFrameJacobian(m, d, fid, lwa)
    Jdot6 = pin.getFrameJacobianTimeVariation(m, d, fid, lwa)
    W = c._W.copy()  # the law's workspace before the step: the integral as it stands
    operational_space_acceleration(k, J6, Jdot6, d.oMf[fid].homogeneous, q, dq, c._R,
                                   c._constants, W, np.zeros(WORK_SHAPE))  # fmt: skip
    expected = _rnea(model, q, dq, W[2]) + model.viscous_friction * dq
    tau = np.full(4, np.nan)
    assert operational_space_law(k, q, dq, tau, c.law_context()) == 0
    assert rel_err(tau, expected) < 1e-12
