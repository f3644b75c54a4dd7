"""Kinematics against the seed's closed forms (Siciliano et al., ch. 2-3) and differences."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scara.errors import NotScaraError, ScaraError, SingularityError, UnreachablePoseError
from scara.urdf import example_robot_urdf, write_variant

import scara
from scara import kinematics as kin
from tests.utils import assert_close, random_q


def closed_form_pose(
    q: np.ndarray, a1: float = 0.5, a2: float = 0.5, d0: float = 1.0
) -> np.ndarray:
    th1, th2, d3, th4 = q
    return np.array(
        [
            a1 * np.cos(th1) + a2 * np.cos(th1 + th2),
            a1 * np.sin(th1) + a2 * np.sin(th1 + th2),
            d0 - d3,
            th1 + th2 - th4,
        ]
    )


def closed_form_jacobian(q: np.ndarray, a1: float = 0.5, a2: float = 0.5) -> np.ndarray:
    th1, th2 = q[0], q[1]
    s1, c1, s12, c12 = np.sin(th1), np.cos(th1), np.sin(th1 + th2), np.cos(th1 + th2)
    return np.array(
        [
            [-a1 * s1 - a2 * s12, -a2 * s12, 0, 0],
            [a1 * c1 + a2 * c12, a2 * c12, 0, 0],
            [0, 0, -1, 0],
            [1, 1, 0, -1],
        ]
    )


def fd_jacobian(robot: scara.Robot, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = [(kin.pose(robot, q + h * e) - kin.pose(robot, q - h * e)) / (2 * h) for e in np.eye(4)]
    return np.stack(cols, axis=1)


def test_pose_matches_closed_form_at_random_configurations(robot, rng) -> None:
    for q in random_q(robot, rng, 200):
        assert_close(kin.pose(robot, q), closed_form_pose(q), 1e-12, f"pose at q={q}")


def test_transform_has_the_seed_rotation(robot, rng) -> None:
    q = random_q(robot, rng)
    a = q[0] + q[1] - q[3]
    expected = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, -1]])
    # seed T_4^b: [[C, S, 0], [S, -C, 0], [0, 0, -1]] up to the sign convention of th4;
    # with z down the y axis is the reflection of a proper heading rotation
    R = kin.transform(robot, q)[:3, :3]
    assert_close(R[:, 0], expected[:, 0], 1e-12, "x axis of the flange")
    assert_close(R[:, 2], [0, 0, -1], 1e-12, "quill axis points down")


def test_analytic_jacobian_matches_finite_differences_and_closed_form(robot, rng) -> None:
    for q in random_q(robot, rng, 50):
        J = kin.analytic_jacobian(robot, q)
        assert_close(J, fd_jacobian(robot, q), 1e-7, "J_A vs central differences (h=1e-6)")
        assert_close(J, closed_form_jacobian(q), 1e-12, "J_A vs closed form")


def test_jacobian_derivative_matches_finite_differences_along_dq(robot, rng) -> None:
    h = 1e-6
    for q in random_q(robot, rng, 30):
        dq = rng.uniform(-2, 2, 4)
        fd = (
            kin.analytic_jacobian(robot, q + h * dq) - kin.analytic_jacobian(robot, q - h * dq)
        ) / (2 * h)
        assert_close(kin.analytic_jacobian_dot(robot, q, dq), fd, 1e-7, "dJ_A/dt vs differences")


def test_jacobian_determinant_is_a1_a2_sin_th2_with_sign(robot, rng) -> None:
    for q in random_q(robot, rng, 50):
        assert kin.jacobian_determinant(robot, q) == pytest.approx(0.25 * np.sin(q[1]), abs=1e-12)


def test_singularity_test_and_distance(robot) -> None:
    q = np.array([0.4, 0.0, 0.7, 0.0])
    assert kin.is_singular(robot, q)
    assert kin.singularity_distance(robot, q) < 1e-12
    q[1] = np.pi / 2
    assert not kin.is_singular(robot, q)
    # at th2 = 90 deg, J_p^T J_p = [[0.5, 0.25], [0.25, 0.25]]: sigma_min^2 = (3 - sqrt 5)/8
    assert kin.singularity_distance(robot, q) == pytest.approx(
        np.sqrt((3 - np.sqrt(5)) / 8), abs=1e-12
    )


def test_batched_jacobians_and_distances_equal_the_single_ones(robot, rng) -> None:
    """The path checks' batch (analytic_jacobians, singularity_distances) against the
    single-configuration functions at 200 random states (to 1e-12), a singular state in the
    batch (0 there), and the closed-form sigma_min of J_p (to 1e-7: its subtraction loses
    digits near th2 = 0)."""
    Q = random_q(robot, rng, 200)
    Q[7, 1] = 0.0  # th2 = 0: singular
    J = kin.analytic_jacobians(robot, Q)
    d = kin.singularity_distances(robot, Q)
    assert J.shape == (200, 4, 4) and d.shape == (200,)
    for k in range(len(Q)):
        np.testing.assert_allclose(J[k], kin.analytic_jacobian(robot, Q[k]), rtol=0, atol=1e-12)
        assert d[k] == pytest.approx(kin.singularity_distance(robot, Q[k]), abs=1e-12)
    assert d[7] < 1e-12
    # sigma_min of J_p: J_p^T J_p has trace a1^2 + 2 a2^2 + 2 a1 a2 c2, det (a1 a2 s2)^2
    c2, s2 = np.cos(Q[:, 1]), np.sin(Q[:, 1])
    tr, det = 0.25 + 2 * 0.25 + 0.5 * c2, (0.25 * s2) ** 2  # a1 = a2 = 0.5 m
    closed = np.sqrt(np.maximum(tr / 2 - np.sqrt(np.maximum(tr**2 / 4 - det, 0)), 0))
    np.testing.assert_allclose(d, closed, rtol=0, atol=1e-7)
    with pytest.raises(ScaraError, match=r"Q must be \(N, 4\)"):
        kin.analytic_jacobians(robot, Q[:, :3])


@pytest.mark.parametrize("elbow", ["positive", "negative"])
def test_inverse_then_direct_kinematics_round_trip(robot, rng, elbow) -> None:
    n = 0
    for q in random_q(robot, rng, 200):
        x = kin.pose(robot, q)
        try:
            q_ik = kin.inverse_kinematics(robot, x, elbow)
        except UnreachablePoseError:
            continue  # the other elbow may leave the joint limits
        n += 1
        assert np.sign(q_ik[1]) == (1 if elbow == "positive" else -1)
        assert_close(kin.pose(robot, q_ik), x, 1e-12, "pose of the IK solution")
        assert np.all(q_ik >= robot.q_lower) and np.all(q_ik <= robot.q_upper)
    assert n > 100


def test_inverse_kinematics_rejects_unreachable_poses(robot) -> None:
    with pytest.raises(UnreachablePoseError, match=r"outside the annulus \[0, 1\] m"):
        kin.inverse_kinematics(robot, np.array([1.2, 0.0, 0.2, 0.0]))
    with pytest.raises(UnreachablePoseError, match="joint 'joint3'.*outside its limits"):
        kin.inverse_kinematics(robot, np.array([0.5, 0.2, 0.9, 0.0]))
    with pytest.raises(
        UnreachablePoseError, match="joint 'joint2'"
    ):  # r = 0.05 needs |th2| > 165 deg
        kin.inverse_kinematics(robot, np.array([0.05, 0.0, 0.2, 0.0]))


def test_force_semi_axes_are_reciprocal_of_velocity_ones(robot, rng) -> None:
    for q in random_q(robot, rng, 30):
        v, f = kin.velocity_ellipsoid(robot, q), kin.force_ellipsoid(robot, q)
        assert_close(f.semi_axes * v.semi_axes, np.ones(2), 1e-12, "force x velocity semi-axes")
        assert_close(
            np.abs(np.sum(f.directions * v.directions, axis=0)),
            np.ones(2),
            1e-12,
            "same directions",
        )
        # w = product of the velocity semi-axes = |det J_p|
        assert np.prod(v.semi_axes) == pytest.approx(kin.manipulability(robot, q), abs=1e-12)


def test_ellipsoids_degenerate_as_th2_goes_to_zero(robot) -> None:
    minor, major_force = [], []
    for th2 in np.radians([90, 45, 20, 5, 1, 0.1]):
        q = np.array([0.3, th2, 0.7, 0.0])
        minor.append(kin.velocity_ellipsoid(robot, q).semi_axes.min())
        major_force.append(kin.force_ellipsoid(robot, q).semi_axes.max())
    assert np.all(np.diff(minor) < 0) and minor[-1] < 1e-3
    assert np.all(np.diff(major_force) > 0) and major_force[-1] > 1e3
    # at th2 = 0 the force ellipse is unbounded along the singular direction: refused, not inf
    with pytest.raises(SingularityError, match="th2"):
        kin.force_ellipsoid(robot, np.array([0.3, 0.0, 0.7, 0.0]))


def test_manipulability_is_abs_a1_a2_sin_th2(robot, rng) -> None:
    for q in random_q(robot, rng, 50):
        assert kin.manipulability(robot, q) == pytest.approx(0.25 * abs(np.sin(q[1])), abs=1e-12)


def test_edited_urdf_flows_through_pose_and_jacobian(tmp_path: Path, rng) -> None:
    path = write_variant(tmp_path / "short.urdf", a1=0.4, a2=0.3, d0=0.8)
    short = scara.load_robot(path)
    geo = kin.geometry(short)
    assert (geo.a1, geo.a2, geo.d0) == pytest.approx((0.4, 0.3, 0.8), abs=1e-12)
    for q in random_q(short, rng, 50):
        assert_close(kin.pose(short, q), closed_form_pose(q, 0.4, 0.3, 0.8), 1e-12, "edited pose")
        assert_close(
            kin.analytic_jacobian(short, q), closed_form_jacobian(q, 0.4, 0.3), 1e-12, "edited J_A"
        )
        assert kin.jacobian_determinant(short, q) == pytest.approx(0.12 * np.sin(q[1]), abs=1e-12)


def test_unwrap_phi_removes_jumps() -> None:
    phi = np.linspace(0, 4 * np.pi, 50)
    x = np.zeros((50, 4))
    x[:, 3] = kin.wrap_angle(phi)
    assert_close(kin.unwrap_phi(x)[:, 3], phi, 1e-12, "unwrapped phi")


def test_scara_only_functions_refuse_other_arms() -> None:
    ur5 = scara.load_robot(
        example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), ee_frame="tool0", strict=False
    )
    with pytest.raises(NotScaraError, match="expected joints R R P R"):
        kin.pose(ur5, np.zeros(6))


def test_bad_configuration_shape_is_reported(robot) -> None:
    with pytest.raises(ScaraError, match=r"q must have shape \(4,\), got \(3,\)"):
        kin.pose(robot, np.zeros(3))
    with pytest.raises(ScaraError, match="non-finite"):
        kin.analytic_jacobian(robot, np.array([0, np.nan, 0.6, 0]))
