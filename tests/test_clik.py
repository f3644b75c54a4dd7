"""CLIK schemes: convergence, accuracy on the seed path, null-space properties, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scara.errors import GainError, SingularityError
from scara.trajectory import build, load

import scara
from scara import clik
from scara import kinematics as kin
from tests.utils import assert_close, random_q

SEED = Path(__file__).resolve().parent.parent / "scenarios" / "seed_path.toml"


def short_line(dx: float = 0.0, duration: float = 2.0) -> scara.trajectory.Trajectory:
    return build(
        {
            "duration": duration,
            "waypoints": [[0.45 + dx, 0.25, 0.2, 0.3], [0.45 + dx, 0.30, 0.25, 0.5]],
        }
    )


GAINS = {  # fast enough for a 2 s path; transpose K within 2 / (dt ||J||^2)
    "inverse": {"K": 100.0},
    "transpose": {"K": 200.0},
    "pseudoinverse": {"K": 100.0, "k0": 1.0},
    "second_order": {"KP": 400.0, "KD": 40.0},
}


@pytest.mark.parametrize("scheme", clik.SCHEMES)
def test_scheme_converges_with_strictly_decreasing_error_from_perturbed_start(
    robot, scheme
) -> None:
    traj = short_line()
    q_exact = kin.inverse_kinematics(robot, traj.sample(0.0).x)
    q0 = q_exact + np.array([0.05, -0.05, 0.02, 0.05])
    res = clik.solve(robot, traj, scheme, dt=1e-3, q0=q0, **GAINS[scheme])
    tracked = list(res.tracked)
    err = np.linalg.norm(res.error()[:, tracked], axis=1)
    floor = err[-500:].max()
    # transpose has no feedforward: it keeps a lag of about (J J^T K)^-1 xdot_d
    assert floor < (0.05 if scheme == "transpose" else 2e-3) * err[0]
    k_end = int(np.argmax(err < 10 * floor))  # the transient: until within 10x the floor
    assert k_end > 10
    # second order: KD = 2 sqrt(KP), critically damped, so the error decays monotonically too
    assert np.all(np.diff(err[:k_end]) < 0.0)
    assert res.t[k_end] < 1.0  # converges within 1000 steps of 1 ms


@pytest.fixture(scope="module")
def seed_runs(robot_module) -> dict[str, clik.ClikResult]:
    traj = load(SEED)
    return {s: clik.solve(robot_module, traj, s, dt=1e-3) for s in clik.SCHEMES}


@pytest.fixture(scope="module")
def robot_module() -> scara.Robot:
    return scara.load_robot()


def test_seed_path_accuracy_bars(seed_runs) -> None:
    for scheme in ("inverse", "second_order"):
        m = seed_runs[scheme].metrics()
        assert m["max_position_error_m"] <= 1e-5, scheme
        assert m["max_orientation_error_rad"] <= 5e-5, scheme
    pseudo = seed_runs["pseudoinverse"]
    assert np.abs(pseudo.error()[:, [1, 2, 3]]).max() <= 1e-3
    assert (
        pseudo.metrics()["mean_manipulability_reduced"]
        > seed_runs["inverse"].metrics()["mean_manipulability_reduced"]
    )
    # the transpose scheme has no feedforward: it lags by about (J J^T K)^-1 xdot_d
    assert (
        seed_runs["transpose"].metrics()["max_position_error_m"]
        > 100 * seed_runs["inverse"].metrics()["max_position_error_m"]
    )


def test_inverse_error_halves_with_the_step(robot) -> None:
    traj = build({"duration": 3.0, "waypoints": [[0.45, 0.25, 0.2, 0.3], [0.35, 0.40, 0.3, 1.0]]})
    e1 = clik.solve(robot, traj, "inverse", dt=1e-3).metrics()["max_position_error_m"]
    e2 = clik.solve(robot, traj, "inverse", dt=5e-4).metrics()["max_position_error_m"]
    assert 0.4 < e2 / e1 < 0.6  # explicit Euler: error O(dt)


def test_relaxed_x_component_is_free(robot) -> None:
    a, b = short_line(0.0), short_line(0.05)
    q0 = kin.inverse_kinematics(robot, a.sample(0.0).x)
    ra = clik.solve(robot, a, "pseudoinverse", q0=q0)
    rb = clik.solve(robot, b, "pseudoinverse", q0=q0)
    assert_close(ra.q, rb.q, 1e-12, "joint paths with different x references")


def test_null_space_velocity_leaves_the_tracked_task_unchanged(robot, rng) -> None:
    for q in random_q(robot, rng, 30):
        J = kin.analytic_jacobian(robot, q)[1:]
        Jp = np.linalg.pinv(J)
        dq0 = clik.reduced_manipulability_gradient(robot, q)
        assert_close(J @ (np.eye(4) - Jp @ J) @ dq0, np.zeros(3), 1e-12, "J (I - J+ J) dq0")


def test_manipulability_gradient_matches_central_differences(robot, rng) -> None:
    h = 1e-6
    for q in random_q(robot, rng, 30):
        fd = [
            (
                clik.reduced_manipulability(robot, q + h * e)
                - clik.reduced_manipulability(robot, q - h * e)
            )
            / (2 * h)
            for e in np.eye(4)
        ]
        assert_close(clik.reduced_manipulability_gradient(robot, q), fd, 1e-8, "dw/dq")


def test_result_round_trips_through_npz(robot, tmp_path) -> None:
    res = clik.solve(robot, short_line(duration=0.5), "second_order")
    res.save(tmp_path / "run.npz")
    back = clik.ClikResult.load(tmp_path / "run.npz")
    for k in clik.RUN_KEYS:
        assert_close(getattr(back, k), getattr(res, k), 0.0, k)
    assert back.scheme == "second_order" and back.gains == {"KP": 50.0, "KD": 150.0}
    assert back.metrics() == res.metrics()


@pytest.mark.parametrize(
    "scheme, gains, message",
    [
        ("inverse", {"K": -1.0}, "gain K must be positive definite"),
        ("inverse", {"K": [1.0, 2.0, 0.0, 1.0]}, "smallest eigenvalue is 0"),
        (
            "inverse",
            {"K": 2500.0},
            r"K = 2500 is beyond the discrete stability bound.*largest stable K = 2000",
        ),
        ("transpose", {"K": 500.0}, r"K = 500 is beyond the discrete stability bound"),
        (
            "second_order",
            {"KP": 50.0, "KD": 2100.0},
            "KD = 2100 are beyond the discrete stability bound",
        ),
        ("pseudoinverse", {"k0": -1.0}, "k0 must be >= 0"),
        ("inverse", {"KP": 1.0}, r"inverse takes gains \['K'\]"),
    ],
)
def test_bad_gains_are_refused(robot, scheme, gains, message) -> None:
    with pytest.raises(GainError, match=message):
        clik.solve(robot, short_line(duration=0.5), scheme, **gains)


def test_singularity_stops_the_run_or_is_damped(robot) -> None:
    # radial line out to full stretch r = a1 + a2 = 1 m: th2 -> 0
    traj = build({"duration": 2.0, "waypoints": [[0.8, 0.0, 0.2, 0.0], [1.0, 0.0, 0.2, 0.0]]})
    with pytest.raises(
        SingularityError, match=r"inverse CLIK: J_A is singular at t = \d\.\d+ s, q = \["
    ):
        clik.solve(robot, traj, "inverse")
    res = clik.solve(robot, traj, "inverse", damping=0.05)
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.dq))
    assert res.metrics()["max_position_error_m"] < 0.01
