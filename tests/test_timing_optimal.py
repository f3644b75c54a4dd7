"""The time-optimal timing, checked without trusting TOPP-RA: the torques recomputed with
RNEA (friction included) along the result stay within the limits, 3 % faster breaks one,
a vertical stroke of the quill alone takes the closed-form bang-coast-bang time, and the
cycle moves the right way with the payload and the limits."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from scara.apps.cycle.config import CycleSpec, cycle_path
from scara.core.errors import InputError, TimingError
from scara.model.robot import load_robot
from scara.motion.timing_optimal import JointPath, time_optimal
from scara.motion.trajectory import Line

TORQUE_TOL = 5e-3  # of the effort limit: the torque between grid points at the command's grid
# step of 1 mm (measured 0.12 %; it grows with the square of the step: 0.5 % at 2 mm)
STEP = 2e-3  # [m] grid step of the tests that compare times only


def _cycle(robot, step=STEP):
    prims = cycle_path(robot, CycleSpec())
    return time_optimal(robot, JointPath(robot, prims), grid_step=step)


def _fractions(robot, timing, dt=5e-4):
    """Peak |tau| / effort and |dq| / velocity limit per joint, RNEA + friction at dt."""
    t = np.arange(0.0, timing.duration, dt)
    q, dq, ddq = timing.joint_motion(t)
    tau = np.array([pin.rnea(robot.model, robot.data, a, b, c) for a, b, c in zip(q, dq, ddq)])
    moving = np.where(np.abs(dq) > 1e-9, np.sign(dq), 0.0)  # a still joint's dq is round-off
    tau += robot.viscous_friction * dq + robot.coulomb_friction * moving
    return (np.abs(tau).max(0) / robot.effort_limit, np.abs(dq).max(0) / robot.velocity_limit)


@pytest.fixture(scope="module")
def arm():
    return load_robot(payload=2.0)


@pytest.fixture(scope="module")
def standard(arm):
    return _cycle(arm, step=1e-3)


def test_recomputed_torques_and_speeds_stay_within_the_limits(arm, standard) -> None:
    torque, speed = _fractions(arm, standard)
    assert torque.max() <= 1.0 + TORQUE_TOL, torque
    assert speed.max() <= 1.0 + 1e-6, speed
    assert torque.max() >= 0.999  # and some joint is at its limit: the timing is not lazy


def test_three_percent_faster_breaks_a_limit(arm, standard) -> None:
    torque, speed = _fractions(arm, standard.scaled(0.97))
    assert max(torque.max(), speed.max()) > 1.0 + 2 * TORQUE_TOL, (torque, speed)


def test_the_timing_is_a_trajectory_whose_speed_is_the_derivative_of_its_pose(arm, standard):
    traj = standard.trajectory()
    assert traj.duration == pytest.approx(standard.duration, rel=1e-12)
    t = np.linspace(0.01, traj.duration - 0.01, 200)
    h = 1e-6
    fd = (traj.sample(t + h).x - traj.sample(t - h).x) / (2 * h)
    assert np.abs(fd - traj.sample(t).xdot).max() < 1e-5
    ends = traj.sample(np.array([0.0, traj.duration]))
    assert np.abs(ends.xdot).max() < 1e-9  # rest to rest


def _bang_coast_bang(distance, a_up, a_down, v_max):
    """Closed-form minimum time of a rest-to-rest move under |acc| bounds and a speed bound."""
    v_peak = np.sqrt(2 * distance * a_up * a_down / (a_up + a_down))
    if v_peak <= v_max:
        return v_peak / a_up + v_peak / a_down
    coast = distance - v_max**2 / (2 * a_up) - v_max**2 / (2 * a_down)
    return v_max / a_up + v_max / a_down + coast / v_max


@pytest.mark.parametrize("stroke", [0.02, 0.3])  # bang-bang, and bang-coast-bang
@pytest.mark.parametrize("down", [True, False])
def test_a_vertical_stroke_of_the_quill_takes_the_closed_form_time(stroke, down) -> None:
    robot = load_robot(payload=2.0)
    robot.viscous_friction[:] = 0.0  # the closed form has constant accelerations
    top = np.array([0.7, 0.0, 0.4, 0.0])
    bottom = top - np.array([0.0, 0.0, stroke, 0.0])
    a, b = (top, bottom) if down else (bottom, top)
    timing = time_optimal(robot, JointPath(robot, [Line(a, b)]), grid_step=stroke / 500)
    q = np.array([0.0, np.pi / 2, 0.8, 0.0])
    e3 = np.eye(4)[2]
    zero = np.zeros(4)
    mass = (
        pin.rnea(robot.model, robot.data, q, zero, e3)[2]
        - pin.rnea(robot.model, robot.data, q, zero, zero)[2]
    )
    weight = pin.rnea(robot.model, robot.data, q, zero, zero)[2]  # along +d3 (down): < 0
    tau = robot.effort_limit[2]
    sign = 1.0 if down else -1.0  # d3 grows downwards
    a_up = (tau - sign * weight) / mass
    a_down = (tau + sign * weight) / mass
    expected = _bang_coast_bang(stroke, a_up, a_down, robot.velocity_limit[2])
    assert timing.duration == pytest.approx(expected, rel=1e-2)


def test_more_payload_is_not_faster_and_stronger_drives_are(arm, standard) -> None:
    heavy = load_robot(payload=4.0)
    assert _cycle(heavy).duration >= standard.duration * (1 - 1e-6)
    strong = load_robot(payload=2.0)
    strong.effort_limit *= 2.0
    strong.velocity_limit *= 1e3  # unbounded in effect
    assert _cycle(strong).duration < standard.duration * 0.95


def test_viscous_friction_is_bounded_soundly(arm) -> None:
    """With fifty times the URDF's viscous friction the recomputed torques still hold."""
    sticky = load_robot(payload=2.0)
    sticky.viscous_friction *= 50.0
    timing = _cycle(sticky, step=1e-3)
    torque, _ = _fractions(sticky, timing)
    assert torque.max() <= 1.0 + TORQUE_TOL, torque


def test_a_payload_the_quill_cannot_hold_is_refused_in_one_line() -> None:
    robot = load_robot(payload=40.0)  # 49 kg on joint 3's 300 N: more than it can hold
    with pytest.raises(TimingError, match=r"joint3.*to hold the arm at rest.*300 N"):
        _cycle(robot)


@pytest.mark.parametrize("what", ["effort_limit", "velocity_limit"])
def test_unbounded_or_zero_limits_are_refused(what) -> None:
    robot = load_robot(payload=2.0)
    getattr(robot, what)[1] = np.inf
    with pytest.raises(InputError, match=rf"joint2.*{what.split('_')[0]} limit inf"):
        _cycle(robot)
    getattr(robot, what)[1] = 0.0
    with pytest.raises(InputError, match=rf"joint2.*{what.split('_')[0]} limit 0"):
        _cycle(robot)


def test_the_timing_written_as_a_scenario_reads_back_as_the_same_trajectory(standard, tmp_path):
    from scara.motion.trajectory import load, scenario_text

    path = standard.path
    text = scenario_text("optimal", path.primitives, standard.profile(), path.elbow,
                         path.orientation_length)  # fmt: skip
    (tmp_path / "optimal.toml").write_text(text)
    back = load(tmp_path / "optimal.toml")
    here = standard.trajectory()
    assert back.duration == pytest.approx(standard.duration, rel=1e-12)
    t = np.linspace(0.0, standard.duration, 301)
    a, b = back.sample(t), here.sample(t)
    assert np.abs(a.x - b.x).max() < 1e-12 and np.abs(a.xddot - b.xddot).max() < 1e-9


def test_acceleration_limits_where_given_hold(arm) -> None:
    limit = np.array([5.0, 8.0, 6.0, 20.0])  # [rad/s^2, rad/s^2, m/s^2, rad/s^2]
    prims = cycle_path(arm, CycleSpec())
    timing = time_optimal(arm, JointPath(arm, prims), grid_step=STEP, acceleration_limit=limit)
    t = np.arange(0.0, timing.duration, 5e-4)
    _, _, ddq = timing.joint_motion(t)
    assert (np.abs(ddq).max(0) / limit).max() <= 1.0 + 1e-2  # between grid points, as torque
    assert (np.abs(ddq).max(0) / limit).max() >= 0.99  # and some joint is at it
    with pytest.raises(InputError, match="acceleration_limit must be 4 numbers > 0"):
        time_optimal(arm, JointPath(arm, prims), acceleration_limit=np.array([1.0, 0.0, 1, 1]))


def test_coulomb_friction_is_held_too() -> None:
    from scara import data as shipped

    robot = load_robot(shipped.path(shipped.URDF_COULOMB), payload=2.0)
    torque, speed = _fractions(robot, _cycle(robot, step=1e-3))
    assert torque.max() <= 1.0 + TORQUE_TOL and speed.max() <= 1.0 + 1e-6, (torque, speed)
