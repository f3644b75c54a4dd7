"""Dynamic model against the textbook closed form, skew symmetry, regressor and energy."""

from __future__ import annotations

import numpy as np
import pytest

import scara
from scara import dynamics as dyn
from tests.utils import assert_close, random_q

A1 = A2 = 0.5  # [m]
G = 9.81  # [m/s^2]


def textbook_B_g(q: np.ndarray, payload: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form B(q) and g(q) of the reference SCARA (Siciliano et al., sec. 7.3.2 style).

    Link 1 and motor-2 stator about joint 1; link 2 with motor-3 and motor-4 stators about
    joint 2; quill, flange and payload as masses on the quill axis at a2; armature on the
    diagonal; the flange spins with th1 + th2 - th4.
    """
    c2 = np.cos(q[1])
    I1 = 0.5508333333 + 25 * 0.25**2 + 0.0072 + 4 * 0.5**2  # about the joint-1 axis
    I2 = 0.325 + 15 * 0.25**2 + 0.0016 + 0.0006125 + (2 + 1) * 0.5**2  # about the joint-2 axis
    m2, m2c2 = 18.0, 15 * 0.25 + 3 * 0.5  # mass and first moment of body 2
    m34 = 5.0 + 1.0 + payload  # quill + flange + payload on the quill axis
    Iz3, Iz4 = 0.001, 0.0008
    arm = np.array([10.0, 3.2, (2 * np.pi / 0.02) ** 2 * 2e-5, 1.25])
    b22 = I2 + m34 * A2**2 + Iz3 + Iz4
    b12 = b22 + A1 * (m2c2 + m34 * A2) * c2
    b11 = I1 + m2 * A1**2 + m34 * A1**2 + b22 + 2 * A1 * (m2c2 + m34 * A2) * c2
    B = np.array(
        [
            [b11 + arm[0], b12, 0.0, -Iz4],
            [b12, b22 + arm[1], 0.0, -Iz4],
            [0.0, 0.0, m34 + arm[2], 0.0],
            [-Iz4, -Iz4, 0.0, Iz4 + arm[3]],
        ]
    )
    g = np.array([0.0, 0.0, -m34 * G, 0.0])
    return B, g


def random_state(robot, rng):
    return random_q(robot, rng), rng.normal(size=4), rng.normal(size=4)


def test_mass_matrix_and_gravity_match_the_textbook_closed_form(robot, rng) -> None:
    for q in random_q(robot, rng, 50):
        B, g = textbook_B_g(q)
        assert_close(
            dyn.mass_matrix(robot, q), B, 1e-8, "B(q) vs closed form"
        )  # URDF has 10 digits
        assert_close(dyn.gravity(robot, q), g, 1e-10, "g(q) vs closed form")


def test_payload_changes_only_what_its_inertia_implies(robot, rng) -> None:
    loaded = scara.load_robot(payload=3.0)
    for q in random_q(robot, rng, 20):
        dg = dyn.gravity(loaded, q) - dyn.gravity(robot, q)
        assert_close(dg, [0, 0, -G * 3.0, 0], 1e-10, "payload gravity change")
        dB = dyn.mass_matrix(loaded, q) - dyn.mass_matrix(robot, q)
        c2 = np.cos(q[1])
        expected = 3.0 * np.array(
            [
                [A1**2 + A2**2 + 2 * A1 * A2 * c2, A2**2 + A1 * A2 * c2, 0, 0],
                [A2**2 + A1 * A2 * c2, A2**2, 0, 0],
                [0, 0, 1, 0],
                [0, 0, 0, 0],
            ]
        )
        assert_close(dB, expected, 1e-10, "payload inertia change (point mass at the flange)")


def test_dB_dt_minus_2C_is_skew_symmetric(robot, rng) -> None:
    h = 1e-6
    for _ in range(30):
        q, dq, _ = random_state(robot, rng)
        dB = (dyn.mass_matrix(robot, q + h * dq) - dyn.mass_matrix(robot, q - h * dq)) / (2 * h)
        N = dB - 2 * dyn.coriolis_matrix(robot, q, dq)
        assert_close(N + N.T, np.zeros((4, 4)), 1e-7, "N + N^T (dB/dt by central differences)")


def test_inverse_dynamics_is_the_model_equation(robot, rng) -> None:
    for _ in range(30):
        q, dq, ddq = random_state(robot, rng)
        tau = dyn.mass_matrix(robot, q) @ ddq + dyn.coriolis_matrix(robot, q, dq) @ dq
        tau += robot.viscous_friction * dq + dyn.gravity(robot, q)
        assert_close(
            dyn.inverse_dynamics(robot, q, dq, ddq), tau, 1e-10, "RNEA vs B ddq + C dq + F dq + g"
        )


def test_forward_dynamics_inverts_inverse_dynamics(robot, rng) -> None:
    for _ in range(30):
        q, dq, ddq = random_state(robot, rng)
        tau = dyn.inverse_dynamics(robot, q, dq, ddq)
        assert_close(dyn.forward_dynamics(robot, q, dq, tau), ddq, 1e-10, "ABA(RNEA(ddq))")


def test_regressor_reproduces_the_model_for_four_independent_vectors(robot, rng) -> None:
    pi = dyn.parameters(robot)
    assert pi.shape == (4 * 10 + 4 + 4,)
    for _ in range(30):
        q = random_q(robot, rng)
        dq, dq_r, ddq_r = rng.normal(size=(3, 4))
        expected = (
            dyn.mass_matrix(robot, q) @ ddq_r
            + dyn.coriolis_matrix(robot, q, dq) @ dq_r
            + robot.viscous_friction * dq_r
            + dyn.gravity(robot, q)
        )
        assert_close(dyn.regressor(robot, q, dq, dq_r, ddq_r) @ pi, expected, 1e-10, "Y pi")


def test_base_parameters_reproduce_the_regressor(robot, rng) -> None:
    base = dyn.base_parameters(robot)
    assert 0 < base.rank < 48
    pi = dyn.parameters(robot)
    pib = base.reduce(pi)
    for _ in range(10):
        q = random_q(robot, rng)
        Y = dyn.regressor(robot, q, *rng.normal(size=(3, 4)))
        assert_close(Y[:, base.independent] @ pib, Y @ pi, 1e-9, "Y_base pi_base")


def test_perturbed_model_is_seeded_and_bounded(robot) -> None:
    a, b = dyn.perturbed(robot, 0.2, seed=3), dyn.perturbed(robot, 0.2, seed=3)
    ma = [a.model.inertias[j].mass for j in range(1, 5)]
    assert ma == [b.model.inertias[j].mass for j in range(1, 5)]
    m0 = np.array([robot.model.inertias[j].mass for j in range(1, 5)])
    assert np.all(np.abs(np.array(ma) / m0 - 1) <= 0.2) and not np.allclose(ma, m0)
    with pytest.raises(scara.errors.ScaraError, match=r"in \[0, 1\)"):
        dyn.perturbed(robot, 1.5)
