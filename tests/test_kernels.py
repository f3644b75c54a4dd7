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
        assert _kernels.wrap(a) == kin._wrap(a)  # the array form of the same rule
        assert abs(math.remainder(_kernels.wrap(a) - a, 2 * math.pi)) < 1e-13  # whole turns
        assert -math.pi < _kernels.wrap(a) <= math.pi
        assert _kernels.sign(a) == np.sign(a)
    assert kin.wrap_float is _kernels.wrap  # one helper


def test_friction_is_viscous_plus_coulomb(rng) -> None:
    """F_v v + F_c sign(v), and a controller's compensation tau += friction(dq)."""
    F = rng.uniform(0.1, 2.0, size=(2, 4))
    dq = np.array([-0.3, 0.0, 0.7, -2.0])
    tau0 = rng.normal(size=4)
    expected = F[0] * dq + F[1] * np.sign(dq)
    for i in range(4):
        assert _kernels.friction(F[0, i], F[1, i], dq[i]) == pytest.approx(expected[i], rel=1e-15)
    tau = tau0.copy()
    _kernels.add_friction(tau, dq, F)
    np.testing.assert_allclose(tau, tau0 + expected, rtol=1e-15, atol=1e-15)


def test_small_dense_helpers_match_numpy(rng) -> None:
    """A x, A^T x, J J^T, det of 3 x 3, and the damped least-squares solve (1e-12)."""
    for _ in range(20):
        A, J = rng.normal(size=(4, 4)), rng.normal(size=(3, 4))
        x = rng.normal(size=4)
        out = np.empty(4)
        _kernels.matvec(A, x, out)
        np.testing.assert_allclose(out, A @ x, rtol=0, atol=1e-12)
        _kernels.transpose_matvec(A, x, out)
        np.testing.assert_allclose(out, A.T @ x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(_kernels.gram(J), J @ J.T, rtol=0, atol=1e-12)
        assert _kernels.det3(J @ J.T) == pytest.approx(np.linalg.det(J @ J.T), rel=1e-12)
        _kernels.damped_solve(A, 0.0, x, out)
        np.testing.assert_allclose(out, np.linalg.solve(A, x), rtol=0, atol=1e-10)
        _kernels.damped_solve(A, 0.04, x, out)
        expected = A.T @ np.linalg.solve(A @ A.T + 0.04 * np.eye(4), x)
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-10)


def test_kinetic_energy_from_the_upper_triangle_matches_the_model(rng) -> None:
    import pinocchio as pin

    robot = scara.load_robot()
    for _ in range(10):
        q = rng.uniform(robot.q_lower, robot.q_upper)
        dq = rng.normal(size=4)
        B = pin.crba(robot.model, robot.model.createData(), q)  # upper triangle only
        expected = dyn.kinetic_energy(robot, q, dq)
        assert _kernels.kinetic_energy(B, dq) == pytest.approx(expected, rel=1e-13)


def test_every_module_with_compiled_code_is_listed_for_the_cache_check() -> None:
    """_kernels.cached() looks at COMPILED_MODULES: it must name every module that compiles."""
    from pathlib import Path

    root = Path(_kernels.__file__).resolve().parents[1]  # the package folder
    compiling = {
        str(p.relative_to(root).with_suffix(""))
        for p in root.rglob("*.py")
        if "@njit(cache=True)" in p.read_text()
    }
    assert compiling == set(_kernels.COMPILED_MODULES)
