"""The compiled helpers of the hot loops against NumPy (their callers are tested elsewhere)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import scara
from scara import _kernels
from scara import dynamics as dyn
from scara import kinematics as kin


@pytest.mark.parametrize("n", [3, 4])
def test_solve_matches_lapack_with_pivoting_and_several_right_hand_sides(n, rng) -> None:
    """1e-12 relative to the solution, on random systems and on ones whose leading entry is 0."""
    for trial in range(50):
        A = rng.normal(size=(n, n))
        if trial % 2:
            A[0, 0] = 0.0  # elimination without row exchanges would divide by zero
        B = rng.normal(size=(n, 3))
        X = np.linalg.solve(A, B)
        scale = max(1.0, np.abs(X).max())
        assert np.abs(_kernels.solve(A, B) - X).max() < 1e-12 * scale * np.linalg.cond(A)
        x = _kernels.solve_vector(A, B[:, 0].copy())
        assert np.abs(x - X[:, 0]).max() < 1e-12 * scale * np.linalg.cond(A)


def test_wrap_and_sign_follow_their_numpy_twins() -> None:
    for a in (-7.5, -math.pi, -1e-17, 0.0, 1e-17, 3.2, math.pi, 10.0, 123.456):
        assert _kernels.wrap(a) == kin.wrap_float(a)
        assert _kernels.sign(a) == np.sign(a)


def test_kinetic_energy_from_the_upper_triangle_matches_the_model(rng) -> None:
    import pinocchio as pin

    robot = scara.load_robot()
    for _ in range(10):
        q = rng.uniform(robot.q_lower, robot.q_upper)
        dq = rng.normal(size=4)
        B = pin.crba(robot.model, robot.model.createData(), q)  # upper triangle only
        expected = dyn.kinetic_energy(robot, q, dq)
        assert _kernels.kinetic_energy(B, dq) == pytest.approx(expected, rel=1e-13)
