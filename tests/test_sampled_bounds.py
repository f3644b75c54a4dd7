"""The sampled-data bounds with the sensors' delay and filtered velocity, against simulation.

Each controller is held at rest on the true model (no saturation), started 0.1 mm or mrad
off, with one period of delay and the 100 Hz velocity filter of the demanding cycle. The
bound each check computes without its margin (the discrete loop of
:func:`scara.gains.sampled_loop_matrix`) is checked by simulating at 0.9x and 1.1x of it:
the first converges, the second oscillates from step to step and grows.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scara.clik import ClikResult
from scara.control import (
    AdaptiveController,
    ComputedTorqueController,
    OperationalSpaceController,
    PDGravityController,
    RobustController,
    adaptive,
    base,
    computed_torque,
    operational_space,
    pd_gravity,
    robust,
)
from scara.errors import GainError, SimulationError
from scara.gains import sampled_loop_matrix, second_order_spectral_radius
from scara.plant import PlantOptions
from scara.sensors import SensorOptions
from scara.simulation import simulate
from scara.trajectory import Trajectory

import scara
from scara.model.dynamics import regressor, smallest_diagonal_inertia
from scara.motion.trajectory.primitives import Line
from scara.motion.trajectory.timing import RestToRest

DT = 1e-3  # [s]
SENSORS = SensorOptions(velocity_cutoff=100.0, delay=1)
LOOP = base.SampledLoop(1, math.exp(-2 * math.pi * 100.0 * DT))
OFFSET = np.full(4, 1e-4)  # [rad, rad, m, rad]
DURATION = 3.0  # [s]


@pytest.fixture(scope="module")
def model() -> scara.Robot:
    return scara.load_robot()


@pytest.fixture(scope="module")
def rest(model) -> ClikResult:
    """A joint reference at rest (elbow at 90 degrees, the quill half out) for DURATION."""
    t = np.arange(int(round(DURATION / DT)) + 1) * DT
    q = np.tile([0.3, math.pi / 2, 0.7, 0.2], (len(t), 1))
    zero = np.zeros_like(q)
    x = np.tile(scara.kinematics.pose(model, q[0]), (len(t), 1))
    return ClikResult("second_order", t, q, zero, zero, x, x, np.ones(len(t)), np.ones(len(t)))


def growth(run, joint: int) -> float:
    """The step-to-step oscillation of one joint's error (its second difference) over the
    last 0.3 s against the first 0.3 s: < 1 it dies out, > 1 it grows (inf: the run
    diverged, stopped by the simulator)."""
    if run is None:
        return math.inf
    e = run.q[:, joint] - run.q_ref[:, joint]
    d2 = np.abs(np.diff(e, 2))
    w = int(0.3 / DT)
    return float(d2[-w:].max() / d2[:w].max())


def run_at(model, rest, ctrl, check_only: bool = False) -> object:
    """The run, or None when it diverged (SimulationError)."""
    ctrl.expect_sensors(SENSORS)
    try:
        return simulate(model, ctrl, rest, dt=DT, plant_options=PlantOptions(saturation=False),
                        sensors=SENSORS, q0_offset=OFFSET)  # fmt: skip
    except SimulationError:
        return None


def test_loop_matrix_without_sensors_is_the_delay_free_map() -> None:
    for kp, kd in ((50.0, 150.0), (2500.0, 100.0), (1e4, 1900.0)):
        A = sampled_loop_matrix(kp, kd, DT)
        rho = float(np.max(np.abs(np.linalg.eigvals(A))))
        assert rho == pytest.approx(second_order_spectral_radius(kp, kd, DT), abs=1e-12)


def test_one_period_of_delay_halves_the_velocity_gain_bound() -> None:
    """Closed form: v+ = v - kd dt v_(k-1) is stable iff kd dt < 1 (no delay: < 2)."""
    free = base.acceleration_gains_edge(1e-9, 1.0, DT)[0]
    delayed = base.acceleration_gains_edge(1e-9, 1.0, DT, base.SampledLoop(1))[0]
    assert free == pytest.approx(2.0 / DT, rel=1e-4)
    assert delayed == pytest.approx(1.0 / DT, rel=1e-4)


@pytest.mark.slow
def test_computed_torque_bound_with_delay_holds_in_simulation(model, rest, monkeypatch) -> None:
    kp, kd = 2500.0, 100.0  # 8 Hz, damping 1
    edge = base.acceleration_gains_edge(kp, kd, DT, LOOP)[0]
    free = base.acceleration_gains_edge(kp, kd, DT)[0]
    assert edge < 0.5 * free  # the delay and the filter cost more than half
    with pytest.raises(GainError, match="1 period of delay and the filtered velocity"):
        run_at(model, rest, ComputedTorqueController(model, kp=kp * edge, kd=kd * edge))
    monkeypatch.setattr(computed_torque, "check_acceleration_gains", lambda *a: None)
    g = [growth(run_at(model, rest, ComputedTorqueController(model, kp=kp * s * edge,
                                                             kd=kd * s * edge)), 0)
         for s in (0.9, 1.1)]  # fmt: skip
    assert g[0] < 0.5 and g[1] > 2.0, g


@pytest.mark.slow
def test_pd_gravity_bound_with_delay_holds_on_the_quill(model, rest, monkeypatch) -> None:
    """The quill's inertia is constant (B_33 = its smallest value), so its bound is exact."""
    b = smallest_diagonal_inertia(model)
    kp = np.array([500.0, 200.0, 2500.0, 20.0])
    kd = np.array([100.0, 50.0, 100.0, 5.0])
    edge = base.acceleration_gains_edge(kp / b, kd / b, DT, LOOP)[2]
    monkeypatch.setattr(pd_gravity, "check_acceleration_gains", lambda *a: None)
    g = []
    for s in (0.9, 1.1):
        scale = np.array([1.0, 1.0, s * edge, 1.0])
        g.append(growth(run_at(model, rest, PDGravityController(model, kp=kp * scale,
                                                                kd=kd * scale)), 2))  # fmt: skip
    assert g[0] < 0.5 and g[1] > 2.0, g


@pytest.mark.slow
def test_robust_layer_bound_with_delay_holds_in_simulation(model, rest, monkeypatch) -> None:
    """The bound on rho (inside the boundary layer w adds (rho / eps) Q to KP and KD)."""
    eps = 0.005

    def edge_of(rho: float) -> float:
        ctrl = RobustController(model, rho=rho, eps=eps)
        return float(base.acceleration_gains_edge(*ctrl.effective_gains(), DT, LOOP).min())

    lo, hi = 0.0, 1e4  # the rho at which the effective gains reach the edge (edge == 1)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if edge_of(mid) > 1.0 else (lo, mid)
    with pytest.raises(GainError, match="robust controller"):
        run_at(model, rest, RobustController(model, rho=lo / 1.2, eps=eps))
    monkeypatch.setattr(robust, "check_acceleration_gains", lambda *a: None)
    g = [growth(run_at(model, rest, RobustController(model, rho=s * lo, eps=eps)), 0)
         for s in (0.9, 1.1)]  # fmt: skip
    assert g[0] < 0.5 and g[1] > 2.0, g


@pytest.mark.slow
def test_adaptation_gain_bound_with_delay_holds_on_the_quill(model, rest, monkeypatch) -> None:
    """gamma's bound with the delay and filter, well below the delay-free dt a < KD."""
    b = smallest_diagonal_inertia(model)
    kd, lam = 100.0 * b, np.ones(4)
    Y = regressor(model, rest.q[0], rest.dq[0], rest.dq[0], rest.ddq[0])
    a = (Y * Y).sum(axis=1)  # (Y K_pi^-1 Y^T)_ii at gamma = 1
    edge = adaptive.adaptation_edges(a, kd, lam, b, DT, LOOP)[2]
    assert edge < 0.7 * kd[2] / (DT * a[2])  # the delay-free bound
    with pytest.raises(GainError, match="1 period of delay.*joint 'joint3'"):
        run_at(model, rest, AdaptiveController(model, lam=1.0, kd=kd, gamma=edge / 1.2))
    monkeypatch.setattr(adaptive, "check_adaptation_gain", lambda *a: None)
    g = [growth(run_at(model, rest, AdaptiveController(model, lam=1.0, kd=kd,
                                                       gamma=s * edge)), 2)
         for s in (0.9, 1.1)]  # fmt: skip
    assert g[0] < 0.5 and g[1] > 2.0, g


@pytest.mark.slow
def test_operational_space_bound_with_delay_holds_in_simulation(model, rest, monkeypatch) -> None:
    """The inverse dynamics decouples the task axes (true model, no saturation), so the
    x axis's error follows the sampled loop of its KP and KD, with the delay and filter."""
    pose = rest.x[0]
    hold = Trajectory([Line(pose, pose)], [RestToRest(0.0, DURATION)], np.array([0.0, DURATION]))
    kp, kd = 2500.0, 100.0  # 8 Hz, damping 1
    edge = base.acceleration_gains_edge(kp, kd, DT, LOOP)[0]
    with pytest.raises(GainError, match="1 period of delay and the filtered velocity"):
        run_at(model, hold, OperationalSpaceController(model, kp=kp * edge, kd=kd * edge, ki=0.0))
    monkeypatch.setattr(operational_space, "check_acceleration_gains", lambda *a: None)
    g = []
    for s in (0.9, 1.1):
        run = run_at(model, hold, OperationalSpaceController(model, kp=kp * s * edge,
                                                             kd=kd * s * edge, ki=0.0))  # fmt: skip
        if run is None:
            g.append(math.inf)
            continue
        e = run.x[:, 0] - run.x_ref[:, 0]
        d2 = np.abs(np.diff(e, 2))
        w = int(0.3 / DT)
        g.append(float(d2[-w:].max() / d2[:w].max()))
    assert g[0] < 0.5 and g[1] > 2.0, g
