"""The adaptive run's metrics computed fast against the straightforward computations they
replace: the path regressor in one compiled loop over the shim against a stack of
scara.dynamics.regressor calls, the pseudo-inertia test by Cholesky factorisations against
the eigenvalues, the largest deviations from a column's extremes against |P - ref|."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scara.errors import InputError

from scara import dynamics as dyn
from scara.model.estimate_path import PATH_SAMPLES, path_regressor
from scara.model.estimates import deviation_within
from scara.model.physical import (
    PHYSICAL_TOLERANCE,
    below_tolerance,
    consistency_metrics,
    pseudo_inertias,
    smallest_eigenvalues,
)


def _run(robot, rng, n):
    """A run-like record of n random states within the joint limits."""
    lo = np.where(np.isfinite(robot.q_lower), robot.q_lower, -np.pi)
    hi = np.where(np.isfinite(robot.q_upper), robot.q_upper, np.pi)
    nv = robot.model.nv
    return SimpleNamespace(
        t=np.arange(n) * 1e-3,
        q=rng.uniform(lo, hi, size=(n, nv)),
        dq=rng.normal(size=(n, nv)) * 2.0,
        ddq=rng.normal(size=(n, nv)) * 10.0,
    )


@pytest.mark.parametrize("n", [1, 7, PATH_SAMPLES + 1234])
def test_path_regressor_is_the_stack_of_the_regressors_to_1e_12(robot, rng, n) -> None:
    run = _run(robot, rng, n)
    lead = dyn.base_parameters(robot).independent
    idx = np.unique(np.linspace(0, n - 1, min(n, PATH_SAMPLES)).round().astype(int))
    straight = np.stack(
        [dyn.regressor(robot, run.q[k], run.dq[k], run.dq[k], run.ddq[k]) for k in idx]
    )[:, :, lead]
    got = path_regressor(run, robot, lead)
    assert got.shape == straight.shape == (len(idx), robot.model.nv, len(lead))
    scale = np.abs(straight).max()
    assert scale > 0.0
    np.testing.assert_allclose(got, straight, rtol=1e-12, atol=1e-12 * scale)


def test_path_regressor_that_overflows_is_refused_as_the_regressor_refuses_it(robot, rng):
    run = _run(robot, rng, 50)
    run.dq[20] = 1e160  # Y is quadratic in dq: it overflows
    lead = dyn.base_parameters(robot).independent
    with pytest.raises(InputError) as straight:
        dyn.regressor(robot, run.q[20], run.dq[20], run.dq[20], run.ddq[20])
    with pytest.raises(InputError) as got:
        path_regressor(run, robot, lead)
    assert str(got.value) == str(straight.value)


def _estimates(rng, n, offsets, n_bodies=4):
    """(n, 12 n_bodies) parameter vectors whose bodies' smallest pseudo-inertia eigenvalue is
    -tol + one of ``offsets`` (times 1 or 3), the others positive at a random scale, the
    motor terms random: the pseudo-inertia J = Q diag(lam) Q^T, and as J = [[tr(I)/2 1 - I,
    h], [h^T, m]], I = tr(S) 1 - S of its block S."""
    Q = np.linalg.qr(rng.normal(size=(n, n_bodies, 4, 4)))[0]
    scale = 10.0 ** rng.uniform(-3, 1, size=(n, n_bodies, 1))
    lam = rng.uniform(0.01, 5.0, size=(n, n_bodies, 4)) * scale
    lam[..., 0] = -PHYSICAL_TOLERANCE + rng.choice(offsets, size=(n, n_bodies)) * rng.choice(
        [1.0, 3.0], size=(n, n_bodies)
    )
    J = (Q * lam[..., None, :]) @ np.swapaxes(Q, -1, -2)
    S = J[..., :3, :3]
    i = np.trace(S, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - S
    body = np.stack(
        [J[..., 3, 3], J[..., 0, 3], J[..., 1, 3], J[..., 2, 3], i[..., 0, 0], i[..., 0, 1],
         i[..., 1, 1], i[..., 0, 2], i[..., 1, 2], i[..., 2, 2]],
        axis=-1,
    )  # fmt: skip
    return np.concatenate([body.reshape(n, 10 * n_bodies), rng.normal(size=(n, 2 * n_bodies))], 1)


NEAR = [0.0, 1e-18, -1e-18, 1e-16, -1e-16, 1e-14, -1e-14, 1e-12, -1e-12, 1e-10, -1e-10]
FAR = [1e-3, -1e-3, 1.0, -1.0, 1e-8, -1e-8]


def test_below_tolerance_is_the_eigenvalue_test_also_at_the_threshold(rng) -> None:
    pi = _estimates(rng, 20000, NEAR + FAR)
    straight = smallest_eigenvalues(pi, 4) < -PHYSICAL_TOLERANCE
    got = below_tolerance(pi, 4)
    assert 0.2 < straight.mean() < 0.8  # both sides of the threshold, many within rounding
    np.testing.assert_array_equal(got, straight)


def test_below_tolerance_of_zero_and_point_mass_bodies_and_nan(rng) -> None:
    pi = _estimates(rng, 8, FAR)
    pi[0, :10] = 0.0  # a massless body: eigenvalues 0, not below
    pi[2, 20:30] = [2.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.02, 0.0, 0.0, 0.02]  # a point mass at x = 0.1
    straight = smallest_eigenvalues(pi, 4) < -PHYSICAL_TOLERANCE
    got = below_tolerance(pi, 4)
    np.testing.assert_array_equal(got, straight)
    assert not got[0, 0] and not got[2, 2]
    pi[5, 13] = np.nan  # left to the eigenvalues, which refuse it as before
    with pytest.raises(np.linalg.LinAlgError):
        smallest_eigenvalues(pi, 4)
    with pytest.raises(np.linalg.LinAlgError):
        below_tolerance(pi, 4)


def _consistency_straight(pi_hat, joints):
    """consistency_metrics as the eigenvalues of every sample give it."""
    nv = len(joints)
    lam = np.linalg.eigvalsh(pseudo_inertias(pi_hat, nv))[..., 0]
    out, bad = {}, 0
    for b, j in enumerate(joints):
        out[f"pi_body:{j}:kg m^2:min_eigenvalue"] = float(lam[-1, b])
        out[f"pi_body:{j}:kg m^2:inconsistent_fraction"] = float(
            np.mean(lam[:, b] < -PHYSICAL_TOLERANCE)
        )
        bad += int(lam[-1, b] < -PHYSICAL_TOLERANCE)
    motor = pi_hat[-1, 10 * nv :].reshape(2, nv)
    for i, j in enumerate(joints):
        out[f"pi_motor:{j}:-:negative"] = int(bool(np.any(motor[:, i] < 0.0)))
        bad += out[f"pi_motor:{j}:-:negative"]
    out["pi_inconsistent_bodies"] = bad
    return out


@pytest.mark.parametrize("offsets", [NEAR, FAR, NEAR + FAR])
def test_consistency_metrics_are_those_of_the_eigenvalues_to_1e_12(rng, offsets) -> None:
    joints = ["j1", "j2", "j3", "j4"]
    pi = _estimates(rng, 500, offsets)
    got, straight = consistency_metrics(pi, joints), _consistency_straight(pi, joints)
    assert got.keys() == straight.keys()
    for key, value in straight.items():
        assert got[key] == pytest.approx(value, rel=1e-12, abs=0.0), key
    fractions = [v for k, v in straight.items() if k.endswith("inconsistent_fraction")]
    assert 0.0 < min(fractions) and max(fractions) < 1.0


def test_deviation_within_the_extremes_is_the_largest_absolute_difference(rng) -> None:
    P = rng.normal(size=(2000, 9)) * 10.0 ** rng.uniform(-12, 3, size=9)
    P[:, 0] = 0.0
    P[:, 1] = -0.0
    P[:, 2] = P[0, 2]  # constant: deviations from its start are zeros
    for ref in (P[0], P[-1] * (1 + 1e-9), 0.0, rng.normal(size=9)):
        straight = np.abs(P - ref).max(axis=0)
        got = deviation_within(P.max(axis=0), P.min(axis=0), ref)
        np.testing.assert_array_equal(got, straight)
        assert not np.signbit(got).any()
