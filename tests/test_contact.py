"""Hard-stop contact resolved within the plant step (scara.motion.loop: a step in which a
joint enters or leaves a stop is split): peak penetration and rebound energy whatever the
phase of the entry within the 1 ms step, and free motion untouched."""

from __future__ import annotations

import numpy as np
import pytest
from scara.control import ConstantTorque, RobustController
from scara.plant import PlantOptions

import scara
from scara import clik, simulation
from scara.model.dynamics import gravity

V0 = 0.3  # [m/s] the quill's speed towards its upper stop
GAP = 0.005  # [m] from the stop at the start
T = 0.06  # [s]: the entry after about 17 ms, the contact about 20 ms long


def _bounce(robot: scara.Robot, q3: float, dt: float) -> tuple[float, float]:
    """The quill (gravity held) thrown at its upper stop from q3: (peak penetration over
    the logged samples [m], its kinetic energy per unit mass at T [J/kg], after the rebound)."""
    q0 = np.array([0.3, 1.0, q3, 0.0])
    dq0 = np.array([0.0, 0.0, V0, 0.0])
    ctrl = ConstantTorque(robot, tau=gravity(robot, q0), q0=q0, dq0=dq0)
    run = simulation.simulate(robot, ctrl, None, dt=dt, duration=T,
                              plant_options=PlantOptions(hard_stops=True))  # fmt: skip
    assert run.dq[-1, 2] < 0.0 and run.q[-1, 2] < robot.q_upper[2]  # back out, rebounding
    return run.q[:, 2].max() - robot.q_upper[2], 0.5 * run.dq[-1, 2] ** 2


@pytest.mark.slow
def test_peak_penetration_and_rebound_energy_within_1_percent_at_every_entry_phase() -> None:
    """20 starts, each a twentieth of a step (V0 dt / 20) further: the entry falls at 20
    phases within the 1 ms step. Each is held against the same start simulated at
    dt = 10 us (the reference, its own events split as well: h / 256 = 40 ns across them):
    the peak penetration (1 ms samples against 10 us ones) and the rebound energy within 1 %."""
    robot = scara.load_robot()
    hi = robot.q_upper[2]
    worst_peak = worst_energy = 0.0
    for j in range(20):
        q3 = hi - GAP + j / 20 * V0 * 1e-3
        peak, energy = _bounce(robot, q3, 1e-3)
        peak_ref, energy_ref = _bounce(robot, q3, 1e-5)
        assert 0.5e-3 < peak_ref < 1e-3  # about 0.68 mm: V0 over the contact's frequency
        worst_peak = max(worst_peak, abs(peak / peak_ref - 1.0))
        worst_energy = max(worst_energy, abs(energy / energy_ref - 1.0))
    assert worst_peak < 0.01 and worst_energy < 0.01, (worst_peak, worst_energy)


def test_a_run_that_never_touches_a_stop_is_the_same_with_or_without_stops() -> None:
    """The robust law on the seed path (0.5 s, inside every limit): the same arrays, bit for
    bit, with hard stops on and off (the event check changes nothing when nothing happens)."""
    robot = scara.load_robot()
    traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    ref = clik.solve(robot, traj, "second_order", dt=1e-3, duration=0.5)
    runs = [
        simulation.simulate(robot, RobustController(robot, eps=0.005), ref, dt=1e-3,
                            duration=0.5, plant_options=PlantOptions(hard_stops=stops))
        for stops in (False, True)
    ]  # fmt: skip
    assert np.all(runs[0].joint_limit_steps == 0)
    for key in ("q", "dq", "ddq", "tau"):
        np.testing.assert_array_equal(getattr(runs[0], key), getattr(runs[1], key))
