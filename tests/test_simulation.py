"""Closed-loop simulator: energy balance, step convergence, failure reports, result files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scara.control import ConstantTorque, RobustController
from scara.errors import RunFileError, ScaraError, SimulationError
from scara.urdf import write_variant

import scara
from scara import clik, simulation
from scara import dynamics as dyn

SEED = Path(__file__).resolve().parent.parent / "scenarios" / "seed_path.toml"
Q0 = np.array([0.3, 1.2, 0.7, 0.1])


def energy_balance(robot, run, tau) -> np.ndarray:
    """T + V - tau . (q - q0): constant in free motion under a constant torque."""
    return np.array(
        [
            dyn.kinetic_energy(robot, q, dq) + dyn.potential_energy(robot, q) - tau @ (q - run.q[0])
            for q, dq in zip(run.q, run.dq)
        ]
    )


@pytest.fixture(scope="module")
def frictionless(tmp_path_factory) -> scara.Robot:
    path = tmp_path_factory.mktemp("urdf") / "frictionless.urdf"
    zero = {"viscousFriction": 0.0}
    write_variant(path, motors={j: zero for j in ("joint1", "joint2", "joint3", "joint4")})
    return scara.load_robot(path)


def test_free_motion_without_friction_conserves_energy(frictionless) -> None:
    hold = dyn.gravity(frictionless, Q0)  # holds the quill against gravity; does work tau . dq
    ctrl = ConstantTorque(frictionless, hold, q0=Q0, dq0=np.array([1.0, -1.5, 0.1, 2.0]))
    run = simulation.simulate(frictionless, ctrl, None, dt=1e-3, duration=2.0)
    E = energy_balance(frictionless, run, hold)
    assert np.abs(E - E[0]).max() < 1e-8 * max(1.0, abs(E[0]))  # RK4 at 1 ms: O(dt^4)


def test_with_friction_energy_decreases_monotonically(robot) -> None:
    hold = dyn.gravity(robot, Q0)
    ctrl = ConstantTorque(robot, hold, q0=Q0, dq0=np.array([1.0, -1.5, 0.1, 2.0]))
    run = simulation.simulate(robot, ctrl, None, dt=1e-3, duration=2.0)
    E = energy_balance(robot, run, hold)
    assert np.all(np.diff(E) < 0.0)
    assert E[-1] < E[0] - 0.05


def test_one_ms_run_agrees_with_a_ten_times_finer_plant_step() -> None:
    model, plant = scara.load_robot(), scara.load_robot(payload=3.0)
    ref = clik.solve(model, scara.trajectory.load(SEED), "second_order")
    kw = {"dt": 1e-3, "duration": 15.0}
    coarse = simulation.simulate(plant, RobustController(model, eps=0.001), ref, **kw)
    fine = simulation.simulate(plant, RobustController(model, eps=0.001), ref, substeps=10, **kw)
    assert np.abs(coarse.q - fine.q).max() < 1e-4  # [rad] and [m]
    assert np.abs(coarse.x - fine.x)[:, :3].max() < 1e-4  # [m]


class _Nan(ConstantTorque):
    def torque(self, k, q, dq):
        return np.full(4, np.nan) if k == 5 else self.tau


def test_non_finite_torque_stops_the_run_naming_time_and_state(robot) -> None:
    ctrl = _Nan(robot, dyn.gravity(robot, Q0), q0=Q0)
    with pytest.raises(
        SimulationError, match=r"t = 0.005 s: constant_torque returned torque .*state q = \["
    ):
        simulation.simulate(robot, ctrl, None, duration=1.0)


def test_joint_far_beyond_its_limit_stops_the_run(robot) -> None:
    ctrl = ConstantTorque(robot, np.array([0, 0, 0, 20.0]) + dyn.gravity(robot, Q0), q0=Q0)
    with pytest.raises(
        SimulationError, match=r"joint 'joint4' .* far beyond its limits.*likely cause"
    ):
        simulation.simulate(robot, ctrl, None, duration=5.0)


def test_growing_energy_stops_the_run(robot, monkeypatch) -> None:
    monkeypatch.setattr(simulation, "ENERGY_FACTOR", 1e-4)
    ctrl = ConstantTorque(robot, np.array([50.0, 0, 0, 0]) + dyn.gravity(robot, Q0), q0=Q0)
    with pytest.raises(SimulationError, match=r"kinetic energy .* exceeds .*unstable loop"):
        simulation.simulate(robot, ctrl, None, duration=2.0)


def test_limit_violations_are_counted(robot) -> None:
    q0 = Q0.copy()
    q0[2] = 1.08  # 3 cm below the quill's lower stop, inside the hard bound
    hold = dyn.gravity(robot, q0) + np.array([0, 150.0, 0, 0])  # joint 2 above its 100 N m
    run = simulation.simulate(robot, ConstantTorque(robot, hold, q0=q0), None, duration=0.05)
    assert run.torque_limit_steps.tolist() == [0, 51, 0, 0]
    assert run.joint_limit_steps[2] == 51


def test_result_round_trips_through_npz(robot, tmp_path) -> None:
    run = simulation.simulate(
        robot, ConstantTorque(robot, dyn.gravity(robot, Q0), q0=Q0), None, duration=0.1
    )
    run.save(tmp_path / "r.npz")
    back = simulation.SimResult.load(tmp_path / "r.npz")
    for k in simulation.RUN_KEYS:
        np.testing.assert_array_equal(getattr(back, k), getattr(run, k))
    assert back.controller == "constant_torque"
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(RunFileError, match="not a .npz run file"):
        simulation.SimResult.load(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(RunFileError, match="not a run of this package, missing arrays"):
        simulation.SimResult.load(tmp_path / "other.npz")


def _derivative(robot, x, tau, fc, c=None):
    """d[q, dq]/dt = [dq, ABA(q, dq, tau - F_v dq - F_c c)], c the Coulomb direction
    (default sign(dq))."""
    import pinocchio as pin

    q, v = x[:4], x[4:]
    t = tau - robot.viscous_friction * v - fc * (np.sign(v) if c is None else c)
    return np.concatenate([v, pin.aba(robot.model, robot.model.createData(), q, v, t)])


def _textbook_rk4(robot, q, dq, tau, h, fc, c=None):
    """One classical RK4 step, written out in NumPy."""
    x = np.concatenate([q, dq])
    k1 = _derivative(robot, x, tau, fc, c)
    k2 = _derivative(robot, x + h / 2 * k1, tau, fc, c)
    k3 = _derivative(robot, x + h / 2 * k2, tau, fc, c)
    k4 = _derivative(robot, x + h * k3, tau, fc, c)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _direction(robot, q, dq, tau, fc):
    """The Coulomb direction over a step (scara.motion.stiction): sign(dq) of a moving
    joint; a joint at rest pushed above its friction breaks away the way it accelerates
    without its own Coulomb term."""
    c = np.sign(dq)
    free = _derivative(robot, np.concatenate([q, dq]), tau, fc, c)[4:]
    return np.where(dq == 0.0, np.sign(free), c)


def test_plant_steps_match_a_textbook_rk4_with_coulomb_friction_and_a_disturbance(robot) -> None:
    """The compiled stage kernels against RK4 written out in NumPy: 1e-13 on q and dq.

    Covers what the seed study does not: Coulomb friction (its direction held over each RK4
    step: that of the velocity at its start; th4 starts at rest, pushed at 2.5 F_c, and breaks
    away), a constant external torque and two RK4 substeps per control step.
    """
    plant = robot.copy()
    plant.coulomb_friction = np.array([0.5, 0.3, 2.0, 0.1])
    tau = np.array([3.0, -1.0, 40.0, 0.2])
    d_ext = np.array([0.4, 0.0, -5.0, 0.05])
    dq0 = np.array([0.2, -0.3, 0.05, 0.0])  # th4 at rest
    dt, substeps, steps = 2e-3, 2, 6
    run = simulation.simulate(
        plant, ConstantTorque(plant, tau, Q0, dq0), None, dt=dt, duration=steps * dt,
        substeps=substeps, disturbance=d_ext,
    )  # fmt: skip
    q, dq = Q0.copy(), dq0.copy()
    fc = plant.coulomb_friction
    c0 = _direction(plant, q, dq, tau + d_ext, fc)
    assert c0[3] != 0.0
    for k in range(steps):
        for _ in range(substeps):
            c = _direction(plant, q, dq, tau + d_ext, fc)
            x = _textbook_rk4(plant, q, dq, tau + d_ext, dt / substeps, fc, c)
            q, dq = x[:4], x[4:]
            assert np.all(dq * c > 0)  # no joint stops within the step: none is caught
        assert np.abs(run.q[k + 1] - q).max() < 1e-13, k
        assert np.abs(run.dq[k + 1] - dq).max() < 1e-13, k
    assert np.array_equal(run.tau, np.tile(tau, (steps + 1, 1)))
    a0 = _derivative(plant, np.concatenate([Q0, dq0]), tau + d_ext, fc, c0)[4:]
    assert np.abs(run.ddq[0] - a0).max() < 1e-13
    # the logged poses, taken from the plant step's own ABA pass, are those of the states
    assert np.abs(run.x - simulation.poses(plant, run.q)).max() < 1e-14


def test_controller_returning_a_wrong_shape_is_refused(robot) -> None:
    class Bad(ConstantTorque):
        def torque(self, k, q, dq):
            return np.zeros(3) if k == 2 else self.tau

    with pytest.raises(SimulationError, match=r"shape \(3,\)"):
        simulation.simulate(robot, Bad(robot, q0=Q0), None, dt=1e-3, duration=0.01)


def test_bad_initial_state_is_refused(robot) -> None:
    with pytest.raises(ScaraError, match="initial state"):
        simulation.simulate(robot, ConstantTorque(robot), None, duration=0.01, q0=np.zeros(3))
    with pytest.raises(ScaraError, match="initial state"):
        simulation.simulate(
            robot, ConstantTorque(robot), None, duration=0.01, dq0=np.array([0, np.nan, 0, 0])
        )


def test_torque_effort_is_per_joint_and_normalised_by_the_effort_limits() -> None:
    """tau_i(t) = c_i sin(w t) over whole periods: int tau_i^2 dt = c_i^2 T / 2 (to the
    step's rectangle rule, exact for whole periods of a sampled sine), per joint, and the
    normalised sum sum_i c_i^2 T / (2 tau_max,i^2) [s]; no sum over joints of mixed units."""
    from scara.motion.run_result import SimResult

    T, n = 2.0, 4000
    t = np.linspace(0.0, T, n + 1)
    c = np.array([30.0, 12.0, 150.0, 2.0])
    limit = np.array([200.0, 100.0, 300.0, 10.0])
    tau = np.sin(2 * np.pi * 3.0 * t)[:, None] * c
    z = np.zeros((n + 1, 4))
    run = SimResult(t=t, q=z, dq=z, ddq=z, tau=tau, x=z, x_ref=z, q_ref=z,
                    effort_limit=limit, joint_limit_steps=np.zeros(4, int),
                    torque_limit_steps=np.zeros(4, int))  # fmt: skip
    m = run.metrics()
    assert "torque_squared_integral" not in m
    np.testing.assert_allclose(m["torque_squared_integral_per_joint"], c**2 * T / 2, rtol=1e-9)
    assert m["normalized_effort_s"] == pytest.approx(
        float(np.sum(c**2 / limit**2)) * T / 2, rel=1e-9
    )
    run.effort_limit = np.array([200.0, np.inf, 300.0, 10.0])
    assert run.metrics()["normalized_effort_s"] is None  # no limit: no normalised effort
