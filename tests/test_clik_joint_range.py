"""The pseudoinverse scheme's second null-space objective: the joint-range distance.

Siciliano eq. 3.58, ``w_r(q) = -1/(2n) sum_i ((q_i - qbar_i) / (q_iM - q_im))^2`` with the
URDF limits, weighted by ``k_range`` next to the manipulability's ``k0``:
``dq_0 = k0 (dw_m/dq)^T + k_range (dw_r/dq)^T``.

Measured on the full seed path (60 001 samples, dt = 1 ms, K = 1), th2's limit 165 deg:

======================  ====================  =========  =================  ============
null space              samples outside        th2 margin  mean w_r (y,z,phi)  th2 range
======================  ====================  =========  =================  ============
k0 = 1 (today)          th2: 24 567            -9.3 deg    0.6750            [137.6, 174.3]
k_range = 6             0                      23.9 deg    0.8548            [36.5, 141.1]
k0 = 1, k_range = 6     0                      27.0 deg    1.1405            [-8.1, 138.0]
======================  ====================  =========  =================  ============

The tracked components track alike in all three (max |(e_y, e_z)| 1.83e-5 m, max |e_phi|
1.82e-4 rad). The manipulability objective alone has the lowest mean w_r: on this arm
``w_r = sqrt((c1^2 + c1 c12 + c12^2) / 2)``, whose global maximum sqrt(3/2) is at th2 = 0
(the arm stretched) and a local one, 1/sqrt(2), at th2 = 180 deg (folded). From the elbow-up
start (th2 = 137.7 deg) the gradient climb heads for the local maximum, beyond the 165 deg
limit; the joint-range objective pulls th2 towards the middle of its range, 0, into the
global maximum's basin, and the weighted sum climbs on to it (the elbow then passes th2 = 0,
the stretched-arm singularity of J_A, which the reduced Jacobian does not see).

The study's value k_range = 6 (:data:`K_RANGE`) is the smallest round value that keeps the
seed path inside the limits with a margin of 20 deg or more both alone and with k0 = 1: alone,
4.5 still leaves th2 outside on 2421 samples, 4.75 passes by 0.3 deg, 5.75 by 19 deg, 6 by
24 deg; with k0 = 1 the run leaves the folded-arm basin from about k_range = 3.3 on.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scara.clik.base import constants
from scara.clik.pseudoinverse import (
    joint_range_distance,
    joint_range_distance_gradient,
    joint_range_gradient,
    joint_range_objective,
    pseudoinverse_range_step,
    pseudoinverse_step,
)
from scara.errors import GainError

import scara
from scara import clik
from scara import kinematics as kin

K_RANGE = 6.0  # the study's joint-range weight (see the module docstring)
TH2 = 1  # the elbow joint, the one the manipulability objective drives past its limit
# Tracking of the tracked components (y, z, phi) on the full seed path: measured 1.83e-5 m and
# 1.82e-4 rad in every run here, the bound leaves a factor of about 1.6.
MAX_POSITION_ERROR = 3e-5  # [m] max |(e_y, e_z)|
MAX_PHI_ERROR = 3e-4  # [rad]
MARGIN = np.radians(20.0)  # [rad] th2's distance from its limits with the joint-range objective
# Central differences of a quadratic are exact but for rounding: about eps |w| / h = 1e-11
# for |w| <= 0.5 and h = 1e-6; the gradient's entries are up to about 0.1.
FD_STEP, FD_TOL = 1e-6, 1e-9


@pytest.fixture(scope="module")
def seed_path():
    return scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))


@pytest.fixture(scope="module")
def seed_runs(seed_path) -> dict[str, clik.ClikResult]:
    """The full seed path with each null space: manipulability, joint range, both."""
    robot = scara.load_robot()
    weights = {"manip": (1.0, 0.0), "range": (0.0, K_RANGE), "both": (1.0, K_RANGE)}
    return {
        name: clik.solve(robot, seed_path, "pseudoinverse", k0=k0, k_range=kr)
        for name, (k0, kr) in weights.items()
    }


def limit_margin(res: clik.ClikResult) -> np.ndarray:
    """(4,) the smallest distance of each joint from its limits along the run (< 0 outside)."""
    return np.minimum(res.q - res.q_lower, res.q_upper - res.q).min(axis=0)


# ------------------------------------------------------------------------------------------
# The objective and its gradient
# ------------------------------------------------------------------------------------------


def central_differences(w, q: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    g = np.empty(q.size)
    for i in range(q.size):
        dq = np.zeros(q.size)
        dq[i] = h
        g[i] = (w(q + dq) - w(q - dq)) / (2 * h)
    return g


def test_gradient_matches_central_differences_of_the_objective(robot, rng) -> None:
    """The analytic gradient against central differences of w_r(q), with the robot's URDF
    limits, at configurations inside and up to half a range beyond the limits."""
    lo, hi = robot.q_lower, robot.q_upper
    span = hi - lo
    for q in rng.uniform(lo - span / 2, hi + span / 2, size=(20, 4)):
        fd = central_differences(lambda v: joint_range_distance(robot, v), q)
        g = joint_range_distance_gradient(robot, q)
        np.testing.assert_allclose(g, fd, rtol=0, atol=FD_TOL)
        assert np.abs(g).max() > 1e-4  # not trivially zero


def test_gradient_with_unbounded_joints_matches_central_differences(rng) -> None:
    """A joint with an infinite range (inf, the largest float, or an empty range) adds nothing
    to w_r nor to its gradient; the others keep their terms, with n = 4 still."""
    big = np.finfo(float).max
    limits = np.array([[-1.0, -np.inf, 0.2, -big], [2.0, np.inf, 0.2, big]])
    g = np.empty(4)
    for q in rng.uniform(-3, 3, size=(10, 4)):
        joint_range_gradient(q, limits, g)
        fd = central_differences(lambda v: joint_range_objective(v, limits), q)
        np.testing.assert_allclose(g, fd, rtol=0, atol=FD_TOL)
        assert g[1] == g[2] == g[3] == 0.0
        u = (q[0] - 0.5) / 3.0  # joint 0 alone: -1/(2n) u^2, n = 4
        assert joint_range_objective(q, limits) == pytest.approx(-(u**2) / 8, rel=1e-14)
        assert g[0] == pytest.approx(-(q[0] - 0.5) / (4 * 9.0), rel=1e-14)


def test_infinite_urdf_limits_contribute_nothing(robot, rng) -> None:
    """The robot-level functions read the robot's limits: with th4 unbounded, th4 leaves w_r
    and its gradient alone, and a run with the joint-range objective still runs."""
    free = robot.copy()
    free.q_lower[3], free.q_upper[3] = -np.inf, np.inf
    q = rng.uniform(robot.q_lower, robot.q_upper)
    assert joint_range_distance_gradient(free, q)[3] == 0.0
    np.testing.assert_array_equal(
        joint_range_distance_gradient(free, q)[:3], joint_range_distance_gradient(robot, q)[:3]
    )
    q2 = q.copy()
    q2[3] += 5.0
    assert joint_range_distance(free, q2) == joint_range_distance(free, q)
    traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    res = clik.solve(free, traj, "pseudoinverse", k0=0.0, k_range=K_RANGE, duration=2.0)
    assert np.isfinite(res.q).all()


def test_objective_is_zero_mid_range_and_minus_one_eighth_at_the_limits(robot) -> None:
    """w_r = 0 with every joint in the middle of its range (gradient 0 there), -1/8 with all
    four at a limit; the gradient points towards the middle."""
    lo, hi = robot.q_lower, robot.q_upper
    mid = (lo + hi) / 2
    assert joint_range_distance(robot, mid) == 0.0
    np.testing.assert_array_equal(joint_range_distance_gradient(robot, mid), np.zeros(4))
    assert joint_range_distance(robot, hi) == pytest.approx(-1 / 8, rel=1e-14)
    assert joint_range_distance(robot, lo) == pytest.approx(-1 / 8, rel=1e-14)
    assert (joint_range_distance_gradient(robot, hi) < 0).all()
    assert (joint_range_distance_gradient(robot, lo) > 0).all()


# ------------------------------------------------------------------------------------------
# The law and its selection
# ------------------------------------------------------------------------------------------

#: Gains of pseudoinverse runs on the seed path with k_range left at its default.
WITHOUT_K_RANGE = [
    {"duration": 10.0},
    {"k0": 0.0, "duration": 5.0},
    {"K": [1.0, 2.0, 3.0], "k0": 2.5, "duration": 3.0, "damping": 0.01},
]


@pytest.mark.parametrize("gains", WITHOUT_K_RANGE)
def test_k_range_zero_is_the_scheme_without_it(robot, seed_path, rng, gains):
    """k_range = 0, given or not, is the same run to the bit (both made here, in this run),
    and each logged step is the null-space law without the joint-range term, written in
    NumPy: dq = J^+ (xdot_d + K e) + (I - J^+ J) k0 grad w_m (relative tolerance 1e-10;
    damping only acts within its singular band, which these runs stay out of)."""
    res = clik.solve(robot, seed_path, "pseudoinverse", **gains)
    zero = clik.solve(robot, seed_path, "pseudoinverse", **gains, k_range=0.0)
    for key in ("q", "dq", "x"):
        np.testing.assert_array_equal(getattr(res, key), getattr(zero, key), err_msg=key)
    K = np.diag(np.broadcast_to(np.asarray(gains.get("K", 1.0), dtype=float), (3,)))
    k0 = gains.get("k0", 1.0)
    ref, e = seed_path.sample(res.t), res.error()
    for k in rng.integers(0, len(res.t) - 1, size=8):
        q = res.q[k]
        Jr = kin.analytic_jacobian(robot, q)[1:]
        P = np.linalg.pinv(Jr)
        g = k0 * clik.reduced_manipulability_gradient(robot, q)
        dq = P @ (ref.xdot[k, 1:] + K @ e[k, 1:]) + (np.eye(4) - P @ Jr) @ g
        np.testing.assert_allclose(res.dq[k], dq, rtol=0, atol=1e-10 * np.abs(dq).max())


def test_default_is_the_manipulability_scheme_on_the_full_path(seed_path, seed_runs) -> None:
    """The seed study's run (K = 1, k0 = 1, no k_range) is bit-identical to k_range = 0, and
    still drives th2 past its limit on 24 567 of 60 001 samples (the issue's count)."""
    robot = scara.load_robot()
    res = clik.solve(robot, seed_path, "pseudoinverse", K=1.0, k0=1.0)
    manip = seed_runs["manip"]
    for key in ("q", "dq", "ddq", "x", "manipulability", "manipulability_reduced"):
        np.testing.assert_array_equal(getattr(res, key), getattr(manip, key), err_msg=key)
    m = manip.metrics()
    assert m["joint_limit_samples"] == [0, 24567, 0, 0] and m["n_samples"] == 60001
    assert res.gains == {"K": 1.0, "k0": 1.0, "k_range": 0.0}
    assert clik.DEFAULT_GAINS["pseudoinverse"] == {"K": 1.0, "k0": 1.0, "k_range": 0.0}


@pytest.mark.parametrize("k0, k_range", [(1.0, K_RANGE), (0.0, K_RANGE), (2.0, 30.0)])
def test_each_step_is_the_weighted_null_space_law(robot, seed_path, rng, k0, k_range) -> None:
    """At logged steps: dq = J^+ (xdot_d + K e) + (I - J^+ J) (k0 grad w_m + k_range grad w_r),
    J = rows (y, z, phi) of the logged J_A, J^+ from np.linalg.pinv, both gradients from the
    public functions at the logged q; relative tolerance 1e-10."""
    K = np.diag([1.0, 2.0, 3.0])
    res = clik.solve(robot, seed_path, "pseudoinverse", K=np.diag(K), k0=k0, k_range=k_range,
                     duration=5.0)  # fmt: skip
    ref = seed_path.sample(res.t)
    e = res.error()
    for k in rng.integers(0, len(res.t) - 1, size=8):
        q = res.q[k]
        Jr = kin.analytic_jacobian(robot, q)[1:]
        P = np.linalg.pinv(Jr)
        g = k0 * clik.reduced_manipulability_gradient(robot, q)
        g = g + k_range * joint_range_distance_gradient(robot, q)
        dq = P @ (ref.xdot[k, 1:] + K @ e[k, 1:]) + (np.eye(4) - P @ Jr) @ g
        np.testing.assert_allclose(res.dq[k], dq, rtol=0, atol=1e-10 * np.abs(dq).max())


def test_the_compiled_step_skips_a_zero_weight(robot) -> None:
    """With both weights 0 the null-space velocity is 0: dq = J^+ (xdot_d + K e) exactly as
    the manipulability step with k0 = 0 (the limits are then not read: NaN limits pass)."""
    q = np.array([0.3, 1.2, 0.7, 0.1])
    geo = kin.geometry(robot)
    c = constants(1e-3, 1e-3, -1.0, geo.a1 * geo.a2, geo.a1 + geo.a2, 0.0,
                  np.array(kin.heading_coefficients(robot)))  # fmt: skip
    m, d = robot.model, robot.model.createData()
    J6 = pin.computeFrameJacobian(m, d, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    H = d.oMf[robot.ee_frame_id].homogeneous.copy()
    R = np.tile(np.r_[kin.pose(robot, q) + 0.01, 0.1, 0.2, 0.3, 0.4, np.zeros(4)], (3, 1))
    out = []
    for call in ("old", "new"):
        S = np.zeros((2, 4))
        S[0] = q
        logs = [np.zeros((3, 4)) for _ in range(4)] + [np.zeros((3, 4, 4))]
        args = (1, J6, H, np.zeros((6, 4)), np.zeros((6, 4)), np.zeros(0, np.int64), S, R,
                np.eye(3), c, *logs)  # fmt: skip
        if call == "old":
            assert pseudoinverse_step(*args) == -1.0
        else:
            assert pseudoinverse_range_step(*args, 0.0, np.full((2, 4), np.nan)) == -1.0
        out.append(logs[1][1].copy())
    np.testing.assert_array_equal(out[0], out[1])
    assert np.isfinite(out[0]).all()


@pytest.mark.parametrize(
    "value, match",
    [(-1.0, "k_range must be >= 0"), (np.inf, "k_range"), (np.nan, "k_range"),
     ("1", "k_range"), ([1.0, 2.0], "k_range")],
)  # fmt: skip
def test_k_range_is_checked_like_k0(robot, seed_path, value, match) -> None:
    with pytest.raises(GainError, match=match):
        clik.solve(robot, seed_path, "pseudoinverse", k_range=value, duration=0.01)


def test_k_range_is_a_gain_of_the_pseudoinverse_scheme_alone(robot, seed_path) -> None:
    with pytest.raises(GainError, match="not \\['k_range'\\]"):
        clik.solve(robot, seed_path, "inverse", k_range=1.0, duration=0.01)


# ------------------------------------------------------------------------------------------
# On the seed path
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["manip", "range", "both"])
def test_tracked_components_track_with_either_null_space(seed_runs, name) -> None:
    """(y, z, phi) track to 3e-5 m and 3e-4 rad whatever the null space does (x relaxed)."""
    res = seed_runs[name]
    m = res.metrics()
    assert res.tracked == (1, 2, 3)
    assert m["max_position_error_m"] < MAX_POSITION_ERROR
    assert m["max_orientation_error_rad"] < MAX_PHI_ERROR


def test_joint_range_objective_keeps_every_joint_inside_its_limits(seed_runs) -> None:
    """k_range = 6 alone: no sample outside the URDF limits, th2 at least 20 deg from them
    (measured 23.9 deg), and the elbow stays up (th2 >= 30 deg, measured 36.5 deg) instead
    of the 24 567 samples past 165 deg of the manipulability objective."""
    res = seed_runs["range"]
    assert res.metrics()["joint_limit_samples"] == [0, 0, 0, 0]
    assert (limit_margin(res) > 0).all() and limit_margin(res)[TH2] > MARGIN
    assert res.q[:, TH2].min() > np.radians(30.0)


def test_weighting_both_lies_between(seed_runs) -> None:
    """k0 = 1 with k_range = 6: inside the limits with the joint-range objective's margin
    (none outside, against 24 567 with k0 alone), and a higher mean w_r than the joint-range
    objective alone (1.14 against 0.85). The manipulability objective alone has the lowest
    mean w_r of the three (0.675: a local maximum, see the module docstring)."""
    manip, rng_, both = (seed_runs[k] for k in ("manip", "range", "both"))
    out = {k: sum(r.metrics()["joint_limit_samples"]) for k, r in seed_runs.items()}
    w = {k: r.metrics()["mean_manipulability_reduced"] for k, r in seed_runs.items()}
    assert out["both"] < out["manip"] and out["both"] == 0
    assert limit_margin(both)[TH2] > MARGIN
    assert w["both"] > w["range"] + 0.2
    assert w["manip"] < w["range"]
    assert w["manip"] == pytest.approx(0.6750, abs=1e-4)
    assert (manip.q[:, TH2] > manip.q_upper[TH2]).any()
    assert rng_.q_upper[TH2] == pytest.approx(np.radians(165.0))


def test_a_smaller_k_range_leaves_the_limits(robot, seed_path) -> None:
    """Why 6: at 4.5 (alone) th2 still leaves its range; 6 is the smallest round value with a
    20 deg margin."""
    res = clik.solve(robot, seed_path, "pseudoinverse", k0=0.0, k_range=4.5)
    assert res.metrics()["joint_limit_samples"][TH2] > 1000
