"""Gains from a bandwidth and a damping (scara.control.tuning), and defaults that fit the arm.

The closed loops are checked against their closed forms in simulation (the true model, no
sensors): the computed-torque error at damping 1 is e0 (1 + omega t) exp(-omega t); the PD
loop on the quill, whose inertia is constant, is B_33 e'' + (KD + F_v3) e' + KP e = 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scara.clik import ClikResult
from scara.control import (
    CONTROLLERS,
    AdaptiveController,
    ComputedTorqueController,
    OperationalSpaceController,
    PDGravityController,
    RobustController,
)
from scara.control.tuning import Bandwidth
from scara.errors import GainError
from scara.plant import PlantOptions
from scara.sensors import SensorOptions
from scara.simulation import simulate
from scara.urdf import write_variant
from scipy.linalg import expm

import scara
from scara import clik
from scara.model.dynamics import mass_matrix

DT = 1e-3  # [s]
SEED = scara.data_path("scenarios/seed_path.toml")
FAST_SENSORS = SensorOptions(counts=4096, noise_std=5e-6, seed=1, velocity_cutoff=100.0, delay=1)


@pytest.fixture(scope="module")
def model() -> scara.Robot:
    return scara.load_robot()


def rest_reference(model, q, duration: float) -> ClikResult:
    t = np.arange(int(round(duration / DT)) + 1) * DT
    Q = np.tile(q, (len(t), 1))
    zero = np.zeros_like(Q)
    x = np.tile(scara.kinematics.pose(model, Q[0]), (len(t), 1))
    return ClikResult("second_order", t, Q, zero, zero, x, x, np.ones(len(t)), np.ones(len(t)))


def test_acceleration_gains_place_the_poles_asked_for() -> None:
    """The roots of s^2 + KD s + KP: product omega^2, sum -2 zeta omega."""
    for f, zeta in ((8.0, 1.0), (2.0, 0.7), (5.0, 2.0)):
        kp, kd = Bandwidth(f, zeta).acceleration_gains()
        roots = np.roots([1.0, kd, kp])
        w = 2 * math.pi * f
        assert np.prod(roots).real == pytest.approx(w * w, rel=1e-9)
        assert -np.sum(roots).real == pytest.approx(2 * zeta * w, rel=1e-9)


def test_integral_gains_add_a_pole_at_minus_omega() -> None:
    """s^3 + KD s^2 + KP s + KI = (s^2 + 2 zeta w s + w^2)(s + w); zeta = 1: the seed's triple
    pole (KD = 3 w, KP = 3 w^2, KI = w^3)."""
    w = 10.0
    b = Bandwidth(w / (2 * math.pi), 1.0)
    assert b.integral_gains() == pytest.approx((3 * w**2, 3 * w, w**3), rel=1e-12)
    kp, kd, ki = Bandwidth(2.0, 0.5).integral_gains()
    w = 4 * math.pi
    expected = np.sort_complex(np.roots(np.polymul([1, w, w * w], [1, w])))
    np.testing.assert_allclose(np.sort_complex(np.roots([1, kd, kp, ki])), expected, atol=1e-8)


def test_slotine_li_poles_are_lambda_and_kd_over_b(model) -> None:
    ref = rest_reference(model, [0.3, 1.2, 0.7, 0.2], 0.01)
    b = np.diag(mass_matrix(model, ref.q[0]))
    for zeta in (1.0, 2.0):
        ctrl = AdaptiveController(model, bandwidth_hz=3.0, damping=zeta)
        ctrl.prepare(ref, ref.t)
        w = 6 * math.pi
        poles = np.sort(
            np.roots([1.0, ctrl.kd[0] / b[0] + ctrl.lam[0], ctrl.kd[0] * ctrl.lam[0] / b[0]])
        )
        np.testing.assert_allclose(-poles, np.sort(w * np.array([zeta + math.sqrt(zeta**2 - 1),
                                                                 zeta - math.sqrt(zeta**2 - 1)]))[::-1],
                                   rtol=1e-9)  # fmt: skip
    with pytest.raises(GainError, match="damping = 0.7 is not reachable"):
        AdaptiveController(model, bandwidth_hz=3.0, damping=0.7)


@pytest.mark.parametrize(
    "factory, message",
    [
        (lambda m: ComputedTorqueController(m, kp=10.0, bandwidth_hz=2.0), "either kp or"),
        (lambda m: RobustController(m, damping=1.0), "damping needs a bandwidth_hz"),
        (lambda m: PDGravityController(m, kp=10.0), "both kp and kd, or neither"),
        (lambda m: OperationalSpaceController(m, bandwidth_hz=-1.0), "bandwidth_hz must be > 0"),
        (lambda m: AdaptiveController(m, lam=1.0, bandwidth_hz=2.0), "either lam or"),
    ],
)
def test_bandwidth_and_explicit_gains_do_not_mix(model, factory, message) -> None:
    with pytest.raises(GainError, match=message):
        factory(model)


def test_computed_torque_at_a_bandwidth_settles_as_its_closed_form(model) -> None:
    ref = rest_reference(model, [0.3, 1.2, 0.7, 0.2], 0.5)
    ctrl = ComputedTorqueController(model, bandwidth_hz=4.0, damping=1.0)
    e0 = 1e-3
    run = simulate(model, ctrl, ref, dt=DT, q0_offset=np.full(4, e0),
                   plant_options=PlantOptions(saturation=False))  # fmt: skip
    w = 8 * math.pi
    closed = e0 * (1 + w * run.t) * np.exp(-w * run.t)
    err = run.q - run.q_ref
    assert np.abs(err - closed[:, None]).max() < 0.02 * e0  # the torque held over 1 ms


def test_pd_at_a_bandwidth_on_the_quill_settles_as_its_closed_form(model) -> None:
    ref = rest_reference(model, [0.3, 1.2, 0.7, 0.2], 0.5)
    ctrl = PDGravityController(model, bandwidth_hz=4.0, damping=1.0)
    e0 = 1e-3
    run = simulate(model, ctrl, ref, dt=DT, q0_offset=np.array([0.0, 0.0, e0, 0.0]),
                   plant_options=PlantOptions(saturation=False))  # fmt: skip
    b33 = mass_matrix(model, ref.q[0])[2, 2]
    w = 8 * math.pi
    assert ctrl.kp[2] == pytest.approx(b33 * w * w, rel=1e-12)
    assert ctrl.kd[2] == pytest.approx(2 * w * b33, rel=1e-12)
    A = np.array([[0.0, 1.0], [-ctrl.kp[2] / b33, -(ctrl.kd[2] + model.viscous_friction[2]) / b33]])
    closed = np.array([(expm(A * t) @ [e0, 0.0])[0] for t in run.t])
    assert np.abs(run.q[:, 2] - run.q_ref[:, 2] - closed).max() < 0.02 * e0


def _arms(tmp_path) -> dict[str, scara.Robot]:
    light = write_variant(tmp_path / "light.urdf", motors={"joint4": {"rotorInertia": 5e-4 / 25}})
    return {
        "reference": scara.load_robot(),
        "a2 = 0.6 m": scara.load_robot(write_variant(tmp_path / "a2.urdf", a2=0.6)),
        "light wrist": scara.load_robot(light),
    }


@pytest.mark.slow
@pytest.mark.parametrize("sensors", [None, FAST_SENSORS], ids=["true state", "fast cycle"])
def test_every_controller_runs_with_its_defaults_on_three_arms(tmp_path, sensors) -> None:
    """Default gains on the reference arm, a2 = 0.6 m and a wrist rotor 25 times lighter: no
    refusal, and the first second of the seed path tracked within 5 mm."""
    traj = scara.trajectory.load(SEED)
    for arm, robot in _arms(tmp_path).items():
        ref = clik.solve(robot, traj, "second_order", dt=DT, duration=1.0)
        for name, cls in CONTROLLERS.items():
            ctrl = cls(robot)
            ctrl.expect_sensors(sensors)
            run = simulate(robot, ctrl, ref if cls.reference_kind == "joint" else traj, dt=DT,
                           duration=1.0, sensors=sensors)  # fmt: skip
            err = np.linalg.norm(run.error()[:, :3], axis=1).max()
            assert err < 5e-3, (arm, name, err)


def test_the_seed_adaptive_kd_is_refused_on_the_light_wrist_and_the_default_is_not(
    tmp_path,
) -> None:
    light = _arms(tmp_path)["light wrist"]
    ref = rest_reference(light, [0.3, 1.2, 0.7, 0.2], 0.05)
    with pytest.raises(GainError, match="joint 'joint4'"):
        simulate(light, AdaptiveController(light, lam=1.0, kd=1250.0), ref, dt=DT)
    simulate(light, AdaptiveController(light), ref, dt=DT)
    simulate(light, PDGravityController(light), ref, dt=DT)
