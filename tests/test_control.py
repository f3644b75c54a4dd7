"""Controllers: Lyapunov solution, limiting cases, integral action, gain validation, protocol."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scara.errors import GainError, ScaraError
from scara.simulation import simulate
from scara.trajectory import build
from scara.urdf import write_variant

import scara
from scara import clik
from scara import dynamics as dyn
from scara import kinematics as kin
from scara.control import (
    AdaptiveController,
    Controller,
    OperationalSpaceController,
    RobustController,
)

SEED = Path(__file__).resolve().parent.parent / "scenarios" / "seed_path.toml"
SEED_ADAPTIVE = {"lam": 1.0, "kd": 1250.0}  # the seed study's (the defaults fit the arm)


@pytest.fixture(scope="module")
def model() -> scara.Robot:
    return scara.load_robot()


@pytest.fixture(scope="module")
def seed_ref(model) -> clik.ClikResult:
    return clik.solve(model, scara.trajectory.load(SEED), "second_order")


@pytest.mark.parametrize("p", [1.0, 20.0])
def test_lyapunov_Q_is_spd_and_solves_its_equation(model, p) -> None:
    c = RobustController(model, p=p)
    np.testing.assert_allclose(c.Q, c.Q.T, atol=1e-12)
    assert np.linalg.eigvalsh(c.Q).min() > 0
    residual = c.H.T @ c.Q + c.Q @ c.H + c.P
    assert np.abs(residual).max() < 1e-10


def test_p_equal_identity_makes_z_a_hundredth_of_the_error(model) -> None:
    c = RobustController(model, p=1.0)
    assert np.diag(c.Q21) == pytest.approx(np.full(4, 0.01), abs=1e-9)  # z = 0.01 e + 0.0034 de


def test_robust_law_with_perfect_model_and_no_rho_is_computed_torque(model, seed_ref) -> None:
    run = simulate(model, RobustController(model, rho=0.0), seed_ref, duration=10.0)
    assert np.abs(run.q_ref - run.q).max() < 1e-6  # [rad], [m]


def test_adaptive_started_at_true_parameters_keeps_them_and_tracks(model, seed_ref) -> None:
    run = simulate(model, AdaptiveController(model), seed_ref, duration=10.0)
    pi = run.logs["pi_hat"]
    assert np.abs(pi - pi[0]).max() < 1e-6 * np.abs(pi[0]).max()
    assert np.abs(run.q_ref - run.q).max() < 1e-6


def test_adaptive_error_shrinks_as_the_estimates_adapt(model, seed_ref) -> None:
    plant = scara.load_robot(payload=3.0)
    run = simulate(plant, AdaptiveController(model), seed_ref, duration=20.0)
    e = np.linalg.norm(run.error()[:, :3], axis=1)
    assert e[15000:].max() < 0.01 * e[:5000].max()
    # gravity on the quill sees the total mass on it: the sum m3 + m4 takes up the 3 kg (the
    # split between the two is not identifiable: see scara.estimates)
    pi = run.logs["pi_hat"]
    i3, i4 = 20, 30  # masses of bodies 3 and 4 in pi
    assert pi[-1, i3] + pi[-1, i4] - (pi[0, i3] + pi[0, i4]) == pytest.approx(3.0, rel=0.02)


def test_integral_action_removes_a_constant_disturbance(model) -> None:
    traj = build({"duration": 1.0, "waypoints": [[0.45, 0.25, 0.2, 0.3], [0.45, 0.27, 0.2, 0.3]]})
    d = np.array([0.0, 0.0, -25.0, 0.0])  # [N] pushes the quill down, unknown to the model
    kw = {"duration": 6.0, "disturbance": d}
    plain = simulate(model, OperationalSpaceController(model, ki=0.0), traj, **kw)
    integral = simulate(model, OperationalSpaceController(model), traj, **kw)
    # plain law: B J^-1 KP e = -d at rest, so e = -J B^-1 d / KP
    q = plain.q[-1]
    B = scara.dynamics.mass_matrix(model, q)
    predicted = -kin.analytic_jacobian(model, q) @ np.linalg.solve(B, d) / 300.0
    np.testing.assert_allclose(plain.error()[-1], predicted, atol=1e-6)
    assert abs(integral.error()[-1, 2]) < 1e-6
    assert abs(plain.error()[-1, 2]) > 5e-3


@pytest.mark.parametrize(
    "factory, message",
    [
        (lambda m: RobustController(m, eps=0.0), "eps .* must be > 0"),
        (lambda m: RobustController(m, rho=-1.0), "rho must be >= 0"),
        (lambda m: RobustController(m, kp=-5.0), "gain KP must be > 0"),
        (lambda m: RobustController(m, kd=[1, 2, 3]), r"gain KD must be a finite scalar or \(4,\)"),
        (lambda m: AdaptiveController(m, lam=0.0), "gain Lambda must be > 0"),
        (lambda m: OperationalSpaceController(m, ki=1e6), "KI must be < KP KD"),
    ],
)
def test_bad_gains_are_refused(model, factory, message) -> None:
    with pytest.raises(GainError, match=message):
        factory(model)


def test_robust_boundary_layer_too_stiff_for_the_sample_rate_is_refused(model, seed_ref) -> None:
    with pytest.raises(
        GainError, match=r"robust controller \(eps = 0.001\): on axis 1 .*largest stable KD"
    ):
        simulate(model, RobustController(model, eps=0.001, p=100.0), seed_ref, duration=0.1)


def test_adaptive_kd_beyond_the_sampled_data_estimate_names_the_joint(model, seed_ref) -> None:
    with pytest.raises(GainError, match=r"KD = 3000 on joint 'joint4'.*largest stable KD is 200\d"):
        simulate(model, AdaptiveController(model, kd=3000.0), seed_ref, duration=0.1)


def test_adaptation_gain_beyond_its_sampled_data_estimate_is_refused(model, seed_ref) -> None:
    # the estimate on the seed path: dt (Y K_pi^-1 Y^T)_ii < KD, about gamma = 6444 on the quill
    # (2 g^2 gamma plus its acceleration), so 5196 with the 1.25x margin
    with pytest.raises(GainError, match=r"gamma\) = 1e\+300 .*joint 'joint3'.*passes is 51\d\d"):
        simulate(
            model, AdaptiveController(model, **SEED_ADAPTIVE, gamma=1e300), seed_ref, duration=5.0
        )
    with pytest.raises(GainError, match=r"gamma\) = 5300 .*joint 'joint3'"):
        simulate(
            model, AdaptiveController(model, **SEED_ADAPTIVE, gamma=5300.0), seed_ref, duration=5.0
        )
    simulate(
        model, AdaptiveController(model, **SEED_ADAPTIVE, gamma=5100.0), seed_ref, duration=0.01
    )


def test_adaptation_gain_estimate_predicts_where_the_loop_oscillates(
    model, seed_ref, monkeypatch
) -> None:
    # the check's bound without its margin, against simulation: 10 % below, the loop on the
    # true model tracks within 1e-7; 10 % above, the quill oscillates from step to step and
    # grows to over 1 mm within 3 s
    import scara.control.adaptive as adaptive

    bound = 1.25 * 5196.0  # the largest gamma that passes, times the margin
    monkeypatch.setattr(adaptive, "check_adaptation_gain", lambda *args: None)
    errors = []
    for factor in (0.9, 1.1):
        # antiwindup off: the adaptation would freeze once the oscillation saturates
        ctrl = AdaptiveController(model, **SEED_ADAPTIVE, gamma=factor * bound, antiwindup=False)
        run = simulate(model, ctrl, seed_ref, duration=3.0)
        errors.append(np.abs(run.q_ref - run.q)[:, 2].max())
    assert errors[0] < 1e-7 and errors[1] > 1e-3, errors


def test_lightened_wrist_is_told_why_the_seed_gain_fails(tmp_path, seed_ref) -> None:
    light = scara.load_robot(
        write_variant(tmp_path / "light.urdf", motors={"joint4": {"rotorInertia": 1e-6}})
    )
    with pytest.raises(GainError, match=r"joint 'joint4'.*B_ii >= 0\.00\d+"):
        simulate(light, AdaptiveController(light, kd=1250.0), seed_ref, duration=0.1)


def test_operational_space_gains_beyond_the_sample_rate_are_refused(model) -> None:
    traj = build({"duration": 1.0, "waypoints": [[0.45, 0.25, 0.2, 0.3], [0.45, 0.27, 0.2, 0.3]]})
    with pytest.raises(GainError, match="operational-space controller: on axis 1"):
        simulate(model, OperationalSpaceController(model, kp=100.0, kd=1800.0, ki=0.0), traj)


def test_controllers_follow_the_protocol(model, seed_ref) -> None:
    traj = scara.trajectory.load(SEED)
    for ctrl, ref in (
        (RobustController(model), seed_ref),
        (AdaptiveController(model), seed_ref),
        (OperationalSpaceController(model), traj),
    ):
        assert isinstance(ctrl, Controller)
        t = np.arange(11) * 1e-3
        ctrl.prepare(ref, t)
        q0, dq0 = ctrl.initial_state()
        tau = ctrl.torque(0, q0, dq0)
        x_ref, q_ref = ctrl.reference(0)
        assert tau.shape == (4,) and np.all(np.isfinite(tau))
        np.testing.assert_allclose(x_ref, traj.sample(0.0).x, atol=1e-9)
        assert q_ref is None or q_ref.shape == (4,)
    with pytest.raises(
        ScaraError, match="joint-space controller: its reference must be a ClikResult"
    ):
        RobustController(model).prepare(traj, np.arange(3) * 1e-3)
    with pytest.raises(ScaraError, match="tracks a Trajectory"):
        OperationalSpaceController(model).prepare(seed_ref, np.arange(3) * 1e-3)


def test_compiled_robust_law_matches_the_textbook_formula(model, seed_ref) -> None:
    """u = B y + n + F_v dq with y = ddq_d + KD de + KP e + w(z), written out in NumPy (1e-9)."""
    robot = model
    ctrl = RobustController(robot, eps=0.005)
    ctrl.prepare(seed_ref, seed_ref.t)
    rng = np.random.default_rng(3)
    for k in (0, 500, 20000):
        q = seed_ref.q[k] + rng.normal(scale=1e-3, size=4)
        dq = seed_ref.dq[k] + rng.normal(scale=1e-2, size=4)
        e, de = seed_ref.q[k] - q, seed_ref.dq[k] - dq
        z = ctrl.Q[4:, :4] @ e + ctrl.Q[4:, 4:] @ de
        nz = np.linalg.norm(z)
        w = ctrl.rho * z / max(nz, ctrl.eps)
        y = seed_ref.ddq[k] + ctrl.kd * de + ctrl.kp * e + w
        expected = dyn.mass_matrix(robot, q) @ y + dyn.inverse_dynamics(robot, q, dq, np.zeros(4))
        assert np.abs(ctrl.torque(k, q, dq) - expected).max() < 1e-9
        assert ctrl.w_norm[k] == pytest.approx(min(ctrl.rho, ctrl.rho * nz / ctrl.eps), rel=1e-12)


def test_compiled_adaptive_law_matches_the_textbook_formula(model, seed_ref) -> None:
    """u = B ddq_r + C dq_r + F_v dq_r + g + KD sigma at the true parameters, and the update
    pi^+ - pi^ = dt gamma Y^T sigma (1e-9)."""
    ctrl = AdaptiveController(model)
    ctrl.prepare(seed_ref, seed_ref.t)
    rng = np.random.default_rng(4)
    k = 0  # pi^ = pi0, the model's parameters
    q = seed_ref.q[k] + rng.normal(scale=1e-3, size=4)
    dq = seed_ref.dq[k] + rng.normal(scale=1e-2, size=4)
    dq_r = seed_ref.dq[k] + ctrl.lam * (seed_ref.q[k] - q)
    ddq_r = seed_ref.ddq[k] + ctrl.lam * (seed_ref.dq[k] - dq)
    sigma = dq_r - dq
    expected = (
        dyn.mass_matrix(model, q) @ ddq_r
        + dyn.coriolis_matrix(model, q, dq) @ dq_r
        + model.viscous_friction * dq_r
        + dyn.gravity(model, q)
        + ctrl.kd * sigma
    )
    pi_before = ctrl.pi_hat.copy()
    assert np.abs(ctrl.torque(k, q, dq) - expected).max() < 1e-9
    step = ctrl.dt * ctrl.gamma * (dyn.regressor(model, q, dq, dq_r, ddq_r).T @ sigma)
    assert np.abs(ctrl.pi_hat - pi_before - step).max() < 1e-12
    assert np.array_equal(ctrl.pi_log[k], pi_before)


def test_compiled_operational_space_law_matches_the_textbook_formula(model) -> None:
    """u = B y + n + F_v dq, y = J_A^-1 (xddot_d + KD edot + KP e + KI int e - dJ_A dq), from
    the kinematics module's J_A, dJ_A/dt and pose (1e-8); the integral advances by dt e."""
    traj = scara.trajectory.load(SEED)
    ctrl = OperationalSpaceController(model)
    t = np.arange(0.0, 2.0, 1e-3)
    ctrl.prepare(traj, t)
    ctrl.integral[:] = [1e-4, -2e-4, 3e-4, 1e-3]
    rng = np.random.default_rng(5)
    k = 700
    q = kin.inverse_kinematics(model, ctrl.x_d[k], traj.elbow) + rng.normal(scale=1e-3, size=4)
    dq = rng.normal(scale=0.1, size=4)
    J, dJ = kin.analytic_jacobian(model, q), kin.analytic_jacobian_dot(model, q, dq)
    e = kin.pose_error(ctrl.x_d[k], kin.pose(model, q))
    edot = ctrl.xdot_d[k] - J @ dq
    integral = ctrl.integral.copy()
    a = ctrl.xddot_d[k] + ctrl.kd * edot + ctrl.kp * e + ctrl.ki * integral - dJ @ dq
    y = np.linalg.solve(J, a)
    expected = dyn.mass_matrix(model, q) @ y + dyn.inverse_dynamics(model, q, dq, np.zeros(4))
    assert np.abs(ctrl.torque(k, q, dq) - expected).max() < 1e-8
    assert np.abs(ctrl.integral - (integral + ctrl.dt * e)).max() < 1e-15


def test_operational_space_run_carries_its_own_joint_reference(model, tmp_path) -> None:
    """q_ref is the closed-form inverse kinematics of x_ref with the trajectory's elbow,
    returned by the controller (no patch after the run), and the run file keeps it."""
    traj = build({"duration": 1.0, "waypoints": [[0.45, 0.25, 0.2, 0.3], [0.45, 0.30, 0.2, 0.3]]})
    run = simulate(model, OperationalSpaceController(model), traj)
    expected = kin.inverse_kinematics_many(model, run.x_ref, traj.elbow)
    np.testing.assert_array_equal(run.q_ref, expected)
    assert np.all(run.q_ref[:, 1] > 0)  # the seed's elbow
    assert np.abs(run.q_ref - run.q).max() < 1e-3  # a perfect model tracks it
    assert "max_joint_error" in run.metrics()
    run.save(tmp_path / "osc.npz")
    np.testing.assert_array_equal(
        scara.simulation.SimResult.load(tmp_path / "osc.npz").q_ref, expected
    )


def _pd_refusal(model, ref, kd) -> str | None:
    """The PD-with-gravity refusal of ``kd`` (N m s/rad, N s/m) on ``ref``, or None."""
    from scara.control import PDGravityController

    ctrl = PDGravityController(model, kp=1000.0, kd=kd)
    try:
        ctrl.prepare(ref, ref.t[:3])
    except GainError as exc:
        return str(exc)
    return None


def test_pd_gravity_refusal_is_in_the_units_of_the_users_kd(model, seed_ref) -> None:
    """The refusal names the joint and its kd in N m s/rad (N s/m on the quill), and the
    largest stable kd it suggests is in those units: that kd passes, 1 % more is refused."""
    import re

    text = _pd_refusal(model, seed_ref, np.array([200.0, 200.0, 200.0, 1e5]))
    assert text is not None and "\n" not in text
    assert "on joint 4 (joint4)" in text and "kd = 100000 N m s/rad" in text, text
    largest = float(re.search(r"largest stable kd is (\S+) N m s/rad$", text).group(1))
    kd = np.array([200.0, 200.0, 200.0, largest * 0.999])  # the value printed, rounded
    assert _pd_refusal(model, seed_ref, kd) is None
    assert "on joint 4" in _pd_refusal(model, seed_ref, kd * [1, 1, 1, 1.01 / 0.999])
    quill = _pd_refusal(model, seed_ref, np.array([200.0, 200.0, 1e6, 200.0]))
    assert "on joint 3 (joint3)" in quill and "kd = 1e+06 N s/m" in quill
    assert quill.endswith(" N s/m")


def test_adaptation_freezes_in_a_run_while_the_plant_saturates(model, seed_ref) -> None:
    """Started 0.5 rad off on the wrist, KD sigma is far beyond its 20 N m: at every step
    whose command exceeds a limit, or after a step the plant did not apply as commanded,
    pi^ holds exactly; without antiwindup it moves at those steps."""
    offset = np.array([0.0, 0.0, 0.0, 0.5])
    held = {}
    for antiwindup in (True, False):
        ctrl = AdaptiveController(model, **SEED_ADAPTIVE, antiwindup=antiwindup)
        run = simulate(model, ctrl, seed_ref, duration=0.5, q0_offset=offset)
        pi, cmd, tau = run.logs["pi_hat"], run.tau_cmd, run.tau
        over = np.any(np.abs(cmd) > model.effort_limit, axis=1)
        not_applied = np.zeros_like(over)
        not_applied[1:] = np.any(tau[:-1] != cmd[:-1], axis=1)
        frozen = np.flatnonzero((over | not_applied)[:-1])
        moved = np.abs(pi[frozen + 1] - pi[frozen]).max(axis=1)
        held[antiwindup] = (len(frozen), float(moved.max()))
    assert held[True][0] > 20 and held[True][1] == 0.0, held
    assert held[False][0] > 20 and held[False][1] > 0.0, held


def test_projected_estimates_stay_physical_where_the_free_ones_do_not(model, seed_ref) -> None:
    """gamma = 3000 against the 3 kg payload: the wrist's pseudo-inertia goes indefinite in
    3 s; with project = true every body's stays >= the projection's floor."""
    from scara.control.adaptive import PROJECTION_FLOOR

    from scara.model.physical import smallest_eigenvalues

    plant = scara.load_robot(payload=3.0)
    low = {}
    for project in (False, True):
        ctrl = AdaptiveController(model, **SEED_ADAPTIVE, gamma=3000.0, project=project)
        run = simulate(plant, ctrl, seed_ref, duration=3.0)
        low[project] = smallest_eigenvalues(run.logs["pi_hat"], 4).min()
        if project:
            assert AdaptiveController.metrics(run)["pi_inconsistent_bodies"] == 0
    assert low[False] < 0 and low[True] >= PROJECTION_FLOOR * (1 - 1e-9), low
