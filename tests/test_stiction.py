"""Stiction in the plant step (scara.motion.stiction): a joint held below its static friction
does not creep, above it breaks away at the kinetic level, and the energy ledger closes."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scara.control import ConstantTorque
from scara.plant import PlantOptions
from scipy.integrate import solve_ivp

import scara
from scara import simulation
from scara.core.errors import MotorDataError
from scara.model.dynamics import gravity
from scara.model.urdf import write_variant

Q0 = np.array([0.3, 1.0, 0.7, 0.2])
FC = np.array([6.0, 4.0, 9.0, 0.6])  # Coulomb [N m, N m, N, N m], about 3 % of the limits


def _plant(fs_factor: float = 1.0) -> scara.Robot:
    plant = scara.load_robot().copy()
    plant.coulomb_friction = FC.copy()
    plant.static_friction = fs_factor * FC
    return plant


class _Wave(ConstantTorque):
    """Gravity held, plus a sine on each joint: a stick-slip run."""

    def __init__(self, model, base, amp, omega, q0) -> None:
        super().__init__(model, tau=base, q0=q0)
        self.base, self.amp, self.omega = base, amp, omega

    def torque(self, k, q, dq):
        return self.base + self.amp * np.sin(self.omega * self.t[k])


@pytest.mark.parametrize("substeps", [1, 2, 10])
def test_a_joint_held_at_half_its_static_friction_does_not_creep(substeps: int) -> None:
    """Every joint pushed at 0.5 F_s (F_s = 1.5 F_c, gravity held) for 10 s at dt = 1 ms:
    no joint moves more than 1e-9 rad or m, whatever the substeps."""
    plant = _plant(1.5)
    fs = plant.static_friction
    tau = gravity(plant, Q0) + 0.5 * fs * np.array([1.0, -1.0, 1.0, -1.0])
    ctrl = ConstantTorque(scara.load_robot(), tau=tau, q0=Q0)
    run = simulation.simulate(plant, ctrl, None, dt=1e-3, duration=10.0, substeps=substeps)
    creep = np.abs(run.q - Q0).max(axis=0)
    assert np.all(creep < 1e-9), creep
    assert np.all(np.abs(run.dq).max(axis=0) < 1e-9)


def test_the_quill_breaks_away_above_its_static_friction_and_slides_at_the_kinetic_level() -> None:
    """The quill (a mass m on a vertical slide, decoupled from the other joints) pushed at
    1.05 F_s with F_s = 1.5 F_c breaks away at once, then slides under F = 1.05 F_s - F_c
    against viscous friction: v(t) = F / F_v (1 - exp(-F_v t / m)), to 1e-6 relative; at
    0.95 F_s it holds."""
    plant = _plant(1.5)
    fs, fv = plant.static_friction[2], plant.viscous_friction[2]
    m = pin.crba(plant.model, plant.model.createData(), Q0)[2, 2]
    model = scara.load_robot()
    for frac, moves in ((1.05, True), (0.95, False)):
        tau = gravity(plant, Q0)
        tau[2] += frac * fs
        run = simulation.simulate(plant, ConstantTorque(model, tau=tau, q0=Q0), None,
                                  dt=1e-3, duration=0.2)  # fmt: skip
        if not moves:
            assert np.abs(run.q[:, 2] - Q0[2]).max() < 1e-12
            continue
        force = frac * fs - plant.coulomb_friction[2]
        v = force / fv * (1.0 - np.exp(-fv * run.t / m))
        assert run.dq[1:, 2] == pytest.approx(v[1:], rel=1e-6)
        others = [0, 1, 3]
        assert np.abs(run.q[:, others] - Q0[others]).max() < 1e-9  # held by their friction


def test_the_default_static_level_is_the_coulomb_level() -> None:
    """Without static_friction (None), F_s = F_c: 0.98 F_c holds, 1.02 F_c moves."""
    plant = _plant()
    plant.static_friction = None
    model = scara.load_robot()
    moved = []
    for frac in (0.98, 1.02):
        tau = gravity(plant, Q0)
        tau[0] += frac * FC[0]
        run = simulation.simulate(plant, ConstantTorque(model, tau=tau, q0=Q0), None,
                                  dt=1e-3, duration=0.2)  # fmt: skip
        moved.append(abs(run.q[-1, 0] - Q0[0]))
    assert moved[0] < 1e-12 < 1e-6 < moved[1]


def _energy(plant: scara.Robot, q: np.ndarray, dq: np.ndarray) -> float:
    data = plant.model.createData()
    B = pin.crba(plant.model, data, q)
    B = np.triu(B) + np.triu(B, 1).T
    return 0.5 * dq @ B @ dq + pin.computePotentialEnergy(plant.model, data, q)


@pytest.mark.parametrize("substeps", [1, 4])
def test_the_energy_balance_closes_over_a_stick_slip_run(substeps: int) -> None:
    """Every joint driven by a sine around its gravity torque, above F_s at its peaks: it
    sticks and slips in turn (checked); kinetic + potential energy + losses (friction's work
    and the kinetic energy of the catches) = initial energy + work in, to 1e-6 of the work
    in, both sides computed here: the energy from the logged state with Pinocchio, the work
    from the plant's ledger."""
    plant = _plant(1.4)
    base = gravity(plant, Q0)
    amp = np.array([12.0, 7.0, 16.0, 1.2])  # about 1.4-2 F_s
    omega = np.array([2.0, 3.1, 2.5, 4.3])  # [rad/s]
    ctrl = _Wave(scara.load_robot(), base, amp, omega, Q0)
    run = simulation.simulate(plant, ctrl, None, dt=1e-3, duration=6.0, substeps=substeps)
    stuck = np.mean(run.dq == 0.0, axis=0)
    assert np.all((stuck > 0.05) & (stuck < 0.95)), stuck  # sticks and slips, every joint
    e0, e1 = _energy(plant, run.q[0], run.dq[0]), _energy(plant, run.q[-1], run.dq[-1])
    work, losses = sum(run.energy["work_in"]), sum(run.energy["losses"])
    assert work > 1.0 and losses > 0.5 * work
    assert e1 - e0 + losses == pytest.approx(work, rel=1e-6)


def test_the_urdf_static_friction_is_read_and_checked(tmp_path) -> None:
    """<dynamics static_friction> gives Robot.static_friction; absent, F_c; below F_c or
    not a number, a one-line MotorDataError naming the joint."""
    path = write_variant(tmp_path / "c.urdf", coulomb={"joint1": 5.0, "joint3": 8.0})
    robot = scara.load_robot(path)
    assert robot.static_friction == pytest.approx([5.0, 0.0, 8.0, 0.0], abs=0)
    text = path.read_text()
    marked = text.replace('friction="8.0"', 'friction="8.0" static_friction="11.5"', 1)
    assert marked != text
    (tmp_path / "s.urdf").write_text(marked)
    assert scara.load_robot(tmp_path / "s.urdf").static_friction[2] == 11.5
    for bad in ("7.0", "x"):
        (tmp_path / "b.urdf").write_text(text.replace('friction="8.0"',
                                         f'friction="8.0" static_friction="{bad}"', 1))  # fmt: skip
        with pytest.raises(MotorDataError, match="joint3.*static_friction"):
            scara.load_robot(tmp_path / "b.urdf")


def test_a_stribeck_curve_holds_at_rest_and_slides_as_its_ode() -> None:
    """With stribeck_velocity v_s, the quill at 0.5 F_s still holds; at 1.05 F_s its speed
    follows m v' = F - F_v v - (F_c + (F_s - F_c) exp(-(v / v_s)^2)) (F = 1.05 F_s, the
    friction at rest F_s) integrated by SciPy to 1e-12, within 1e-6 relative; the energy
    ledger still closes."""
    plant = _plant(1.5)
    fs, fc, fv = plant.static_friction[2], plant.coulomb_friction[2], plant.viscous_friction[2]
    m = pin.crba(plant.model, plant.model.createData(), Q0)[2, 2]
    vs = 0.01  # [m/s]
    opts = PlantOptions(stribeck_velocity=vs)
    model = scara.load_robot()
    for frac in (0.5, 1.05):
        tau = gravity(plant, Q0)
        tau[2] += frac * fs
        run = simulation.simulate(plant, ConstantTorque(model, tau=tau, q0=Q0), None,
                                  dt=1e-3, duration=0.3, plant_options=opts)  # fmt: skip
        if frac < 1.0:
            assert np.abs(run.q - Q0).max() < 1e-12
            continue
        force = frac * fs

        def rhs(t, v, force=force):
            return [(force - fv * v[0] - (fc + (fs - fc) * np.exp(-((v[0] / vs) ** 2)))) / m]

        ode = solve_ivp(rhs, (0.0, run.t[-1]), [0.0], t_eval=run.t, rtol=1e-12, atol=1e-14)
        assert run.dq[20:, 2] == pytest.approx(ode.y[0, 20:], rel=1e-6)
        e = _energy(plant, run.q[-1], run.dq[-1]) - _energy(plant, run.q[0], run.dq[0])
        work, losses = sum(run.energy["work_in"]), sum(run.energy["losses"])
        assert e + losses == pytest.approx(work, rel=1e-8)
    assert opts.describe()["stribeck_velocity"] == vs
    assert "stribeck_velocity" not in PlantOptions().describe()
