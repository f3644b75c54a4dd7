"""The rotors' inertial coupling (scara.model.rotors, scara.motion.rotor_coupling): B_c against a
hand derivation from the URDF's numbers, the plant's acceleration against NumPy, energy
conservation with the coupling on, the option off unchanged, stiction with the coupling on,
and an arm that is refused."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scara.control import ConstantTorque
from scara.plant import PlantOptions

import scara
from scara import simulation
from scara.core.errors import InputError
from scara.model.dynamics import gravity
from scara.model.native import NativeModel, calls
from scara.model.rotors import coupling_matrix
from scara.motion.rotor_coupling import accel, workspace

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "robots" / "scara" / "scara.urdf"
Q0 = np.array([0.3, 1.0, 0.7, 0.2])


def _full(B: np.ndarray) -> np.ndarray:
    """The symmetric matrix from CRBA's upper triangle."""
    return np.triu(B) + np.triu(B, 1).T


def _urdf_motors() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(k_r, I_m, axis sign along world z) per joint, read from the URDF's text here: the
    transmissions, and each joint's axis turned by the rolls of the joint origins above it
    (all axes along z, rolls of 0 or pi: the sign is the product of cos(roll))."""
    root = ET.parse(URDF).getroot()
    kr, im = {}, {}
    for tr in root.iter("transmission"):
        name = tr.find("joint").get("name")
        kr[name] = float(tr.find("actuator/mechanicalReduction").text)
        im[name] = float(tr.find("actuator/rotorInertia").text)
    joints = {j.get("name"): j for j in root.findall("joint")}
    parent_of = {j.find("child").get("link"): j for j in joints.values()}
    names = ["joint1", "joint2", "joint3", "joint4"]
    signs = []
    for name in names:
        assert [float(x) for x in joints[name].find("axis").get("xyz").split()] == [0, 0, 1]
        s, j = 1.0, joints[name]
        while j is not None:
            origin = j.find("origin")
            rpy = (
                [float(x) for x in origin.get("rpy", "0 0 0").split()]
                if origin is not None
                else [0, 0, 0]
            )
            assert rpy[1] == 0.0 and rpy[0] in (0.0, math.pi)
            s *= math.cos(rpy[0])
            j = parent_of.get(j.find("parent").get("link"))
        signs.append(round(s))
    return (np.array([kr[n] for n in names]), np.array([im[n] for n in names]),
            np.array(signs, dtype=float))  # fmt: skip


def coupled_run(plant, tau, duration: float):
    """``plant`` under the constant torque ``tau`` from Q0 at rest, with the rotors' coupling."""
    coupled = PlantOptions(rotor_coupling=True)
    return simulation.simulate(
        plant, ConstantTorque(plant, tau, Q0), None, dt=1e-3, duration=duration,
        plant_options=coupled,
    )  # fmt: skip


def test_the_coupling_matrix_is_the_hand_derivation_from_the_urdf() -> None:
    """Rotor 2 rides on link 1, rotors 3 and 4 on link 2 (turned by joints 1 and 2); about
    world z rotor i turns at sum_{revolute j < i} s_j dq_j + k_i s_i dq_i, so B_c =
    sum_i I_i (v_i v_i^T - k_i^2 e_i e_i^T). Written out: B11 = I2 + I3 + I4, B12 = s1 s2 k2
    I2 + I3 + I4, B22 = I3 + I4, B_j3 = s_j s3 k3 I3, B_j4 = s_j s4 k4 I4 (j = 1, 2), B33 =
    B44 = B34 = 0; to 1e-12. On the reference arm s = (1, 1, -1, -1): B14 = B24 = -k4 I4 =
    -0.025 kg m^2."""
    k, i, s = _urdf_motors()
    assert s.tolist() == [1.0, 1.0, -1.0, -1.0]
    e = np.zeros((4, 4))
    e[0, 0] = i[1] + i[2] + i[3]
    e[0, 1] = e[1, 0] = s[0] * s[1] * k[1] * i[1] + i[2] + i[3]
    e[1, 1] = i[2] + i[3]
    for j in (0, 1):
        e[j, 2] = e[2, j] = s[j] * s[2] * k[2] * i[2]
        e[j, 3] = e[3, j] = s[j] * s[3] * k[3] * i[3]
    Bc = coupling_matrix(scara.load_robot(URDF))
    np.testing.assert_allclose(Bc, e, rtol=1e-12, atol=1e-15)
    assert Bc[0, 3] == Bc[1, 3] == pytest.approx(-0.025, rel=1e-12)
    assert Bc[0, 1] == pytest.approx(0.04052, rel=1e-12)


def test_the_coupling_is_the_same_at_every_configuration(robot, rng) -> None:
    """The rotors' kinetic energy sum_i 1/2 I_i (z_i . w_carrier + k_i dq_i)^2, the carrier's
    angular velocity from Pinocchio at random states, is 1/2 dq^T (armature + B_c) dq to
    1e-12: B_c (computed at one configuration) holds at every one."""
    m, d = robot.model, robot.model.createData()
    Bc = coupling_matrix(robot)
    kinds = robot.joint_kind_array()
    for _ in range(5):
        q, dq = rng.uniform(robot.q_lower, robot.q_upper), rng.normal(size=4)
        pin.forwardKinematics(m, d, q, dq)
        J = pin.computeJointJacobians(m, d, q)
        energy = 0.0
        for i in range(4):
            z = J[3:, i] if kinds[i] == "R" else J[:3, i]
            parent = m.parents[i + 1]
            w = d.oMi[parent].rotation @ d.v[parent].angular if parent else np.zeros(3)
            energy += 0.5 * robot.rotor_inertia[i] * (z @ w + robot.gear_ratio[i] * dq[i]) ** 2
        model = 0.5 * dq @ (np.diag(robot.armature) + Bc) @ dq
        assert model == pytest.approx(energy, rel=1e-12)


def test_the_plant_acceleration_is_the_coupled_inverse_dynamics(robot, rng) -> None:
    """The compiled acceleration with the coupling against NumPy's (B + B_c)^-1 (tau - n) at
    random states and torques, 1e-12 relative; off (R without rows) it is ABA's, bit for bit."""
    plant = scara.load_robot(payload=3.0)
    m, d = plant.model, plant.model.createData()
    native = NativeModel(plant)
    on, off = workspace(plant, True), workspace(plant, False)
    Bc = coupling_matrix(plant)
    a, a_off, a_aba = np.empty(4), np.empty(4), np.empty(4)
    for _ in range(20):
        q = rng.uniform(plant.q_lower, plant.q_upper)
        dq, tau = rng.normal(size=4), rng.normal(size=4) * plant.effort_limit * 0.3
        accel(native.nat, native.h, on, q, dq, tau, a)
        expected = np.linalg.solve(_full(pin.crba(m, d, q)) + Bc,
                                   tau - pin.nonLinearEffects(m, d, q, dq))  # fmt: skip
        assert np.abs(a - expected).max() <= 1e-12 * np.abs(expected).max()
        accel(native.nat, native.h, off, q, dq, tau, a_off)
        calls.aba(native.nat, native.h, q, dq, tau, a_aba)
        assert np.array_equal(a_off, a_aba)
        assert np.abs(a - a_off).max() > 1e-6 * np.abs(a_off).max()  # the coupling shows


def test_a_run_with_the_coupling_logs_the_coupled_accelerations() -> None:
    """A run with the option on: each logged acceleration is (B + B_c)^-1 (tau - F_v dq - n)
    at the logged state (1e-12 relative), and each pose that of the logged q (1e-14)."""
    plant = scara.load_robot(payload=3.0)
    m, d = plant.model, plant.model.createData()
    tau = np.array([30.0, -12.0, 60.0, 1.5])
    run = coupled_run(plant, tau, 0.2)
    assert run.plant_options["rotor_coupling"] is True
    Bc = coupling_matrix(plant)
    for k in range(0, 200, 20):
        q, dq = run.q[k], run.dq[k]
        rhs = run.tau[k] - plant.viscous_friction * dq - pin.nonLinearEffects(m, d, q, dq)
        expected = np.linalg.solve(_full(pin.crba(m, d, q)) + Bc, rhs)
        assert np.abs(run.ddq[k] - expected).max() <= 1e-12 * np.abs(expected).max()
    assert np.abs(run.x - simulation.poses(plant, run.q)).max() < 1e-14


def _free_energy(plant, q, dq, Bc) -> float:
    d = plant.model.createData()
    B = _full(pin.crba(plant.model, d, q)) + Bc
    return 0.5 * dq @ B @ dq + pin.computePotentialEnergy(plant.model, d, q)


def test_the_coupled_plant_conserves_its_energy() -> None:
    """No friction, no torque, no stops: the arm swings and the quill rises and falls for 0.5 s
    (dt = 1 ms, 4 RK4 substeps). 1/2 dq^T (B + B_c) dq + potential stays within 1e-12 of the
    initial kinetic energy at every step; without B_c in the energy it drifts by more than
    1e-4 of it (the coupling changes the motion, and the energy that is conserved)."""
    plant = scara.load_robot().copy()
    plant.viscous_friction = np.zeros(4)
    dq0 = np.array([1.0, -1.5, -1.6, 2.0])  # the quill thrown up, falls back
    run = simulation.simulate(plant, ConstantTorque(plant, np.zeros(4), Q0, dq0), None,
                              dt=1e-3, duration=0.5, substeps=4,
                              plant_options=PlantOptions(saturation=False,
                                                         rotor_coupling=True))  # fmt: skip
    assert np.all((run.q[:, 2] > plant.q_lower[2]) & (run.q[:, 2] < plant.q_upper[2]))
    Bc = coupling_matrix(plant)
    e = np.array([_free_energy(plant, q, dq, Bc) for q, dq in zip(run.q, run.dq)])
    ke0 = 0.5 * dq0 @ (_full(pin.crba(plant.model, plant.model.createData(), Q0)) + Bc) @ dq0
    assert np.abs(e - e[0]).max() < 1e-12 * ke0  # measured 5e-15
    zero = np.zeros((4, 4))
    e_rigid = np.array([_free_energy(plant, q, dq, zero) for q, dq in zip(run.q, run.dq)])
    assert np.abs(e_rigid - e_rigid[0]).max() > 1e-4 * ke0


def _textbook_steps(plant, tau, q, dq, dt, steps):
    """Today's plant step with viscous friction only, written out in NumPy around the shim's
    ABA in the order of scara.core.kernels (net_torque, plant_stage, plant_update)."""
    native = NativeModel(plant)
    fv = plant.viscous_friction
    a = np.empty(4)

    def f(q, v):
        tn = (tau - (fv * v + 0.0 * np.sign(v))) + 0.0
        calls.aba(native.nat, native.h, q, v, tn, a)
        return a.copy()

    h6, hh = dt / 6.0, 0.5 * dt
    out = [q.copy()]
    for _ in range(steps):
        a1 = f(q, dq)
        q2, v2 = q + hh * dq, dq + hh * a1
        a2 = f(q2, v2)
        q3, v3 = q + hh * v2, dq + hh * a2
        a3 = f(q3, v3)
        q4, v4 = q + dt * v3, dq + dt * a3
        a4 = f(q4, v4)
        q = q + h6 * (dq + (v2 + v2) + (v3 + v3) + v4)
        dq = dq + h6 * (a1 + (a2 + a2) + (a3 + a3) + a4)
        out.append(q.copy())
    return np.array(out)


def test_with_the_option_off_the_plant_step_is_todays_bit_for_bit() -> None:
    """Option off (the default, and said explicitly): 50 steps equal, bit for bit, the plant
    step written out in NumPy around the shim's ABA (no coupling anywhere); the coupled run
    departs from it."""
    plant = scara.load_robot(payload=3.0)
    tau = np.array([30.0, -12.0, 60.0, 1.5])
    dq0 = np.array([0.2, -0.1, 0.0, 0.3])
    runs = [simulation.simulate(plant, ConstantTorque(plant, tau, Q0, dq0), None, dt=1e-3,
                                duration=0.05, plant_options=opts)
            for opts in (None, PlantOptions(rotor_coupling=False),
                         PlantOptions(rotor_coupling=True))]  # fmt: skip
    today = _textbook_steps(plant, tau, Q0.copy(), dq0.copy(), 1e-3, 50)
    assert np.array_equal(runs[0].q, today)
    assert np.array_equal(runs[1].q, today)
    assert "rotor_coupling" not in runs[0].plant_options  # run files as they were
    assert np.abs(runs[2].q - today).max() > 1e-7


def test_stiction_holds_a_stuck_joint_with_the_coupling_on() -> None:
    """The wrist pushed below its static friction on a plant with Coulomb friction and the
    coupling: the wrist does not move (1e-12), and the free joints accelerate as the coupled
    model with the wrist's acceleration held at zero: (B + B_c)_ff a_f = (tau - F_v dq - n)_f,
    to 1e-12 relative."""
    plant = scara.load_robot().copy()
    plant.coulomb_friction = np.array([0.0, 0.0, 0.0, 0.6])
    plant.static_friction = np.array([0.0, 0.0, 0.0, 0.9])
    tau = gravity(plant, Q0) + np.array([20.0, -8.0, 0.0, 0.5])
    run = coupled_run(plant, tau, 0.1)
    assert np.abs(run.q[:, 3] - Q0[3]).max() < 1e-12
    m, d = plant.model, plant.model.createData()
    Bc, free = coupling_matrix(plant), [0, 1, 2]
    for k in (0, 50, 99):
        q, dq = run.q[k], run.dq[k]
        M = _full(pin.crba(m, d, q)) + Bc
        rhs = run.tau[k] - plant.viscous_friction * dq - pin.nonLinearEffects(m, d, q, dq)
        a = np.linalg.solve(M[np.ix_(free, free)], rhs[free])
        assert np.abs(run.ddq[k, free] - a).max() <= 1e-12 * np.abs(a).max()
        assert run.ddq[k, 3] == 0.0


def test_the_energy_balance_closes_over_a_stick_slip_run_with_the_coupling() -> None:
    """Coulomb friction on every joint, a sine torque around gravity above F_s at its peaks
    (stuck and slipping in turn), the coupling on: kinetic (with B_c) + potential energy +
    losses = initial energy + work in, to 1e-6 of the work in (the catches' losses use B_c)."""
    plant = scara.load_robot().copy()
    plant.coulomb_friction = np.array([6.0, 4.0, 9.0, 0.6])
    plant.static_friction = 1.4 * plant.coulomb_friction
    base, amp = gravity(plant, Q0), np.array([12.0, 7.0, 16.0, 1.2])
    omega = np.array([2.0, 3.1, 2.5, 4.3])

    class Wave(ConstantTorque):
        def torque(self, k, q, dq):
            return base + amp * np.sin(omega * self.t[k])

    run = simulation.simulate(
        plant,
        Wave(plant, base, Q0),
        None,
        dt=1e-3,
        duration=6.0,
        plant_options=PlantOptions(rotor_coupling=True),
    )
    stuck = np.mean(run.dq == 0.0, axis=0)
    assert np.all((stuck > 0.05) & (stuck < 0.95)), stuck
    Bc = coupling_matrix(plant)
    e0 = _free_energy(plant, run.q[0], run.dq[0], Bc)
    e1 = _free_energy(plant, run.q[-1], run.dq[-1], Bc)
    work, losses = sum(run.energy["work_in"]), sum(run.energy["losses"])
    assert abs(work) > 1.0 and losses > 1.0
    assert e1 - e0 + losses == pytest.approx(work, rel=1e-6)


def test_an_arm_with_a_rotor_on_a_carrier_turning_about_another_axis_is_refused(tmp_path) -> None:
    """Joint 2's axis along x: its rotor rides on link 1, which joint 1 turns about z, so its
    coupling would vary with q (gyroscopic terms). The option is refused in one line naming
    the joints; without the option the arm runs."""
    text = URDF.read_text()
    i = text.index('<joint name="joint2"')
    j = text.index('<axis xyz="0 0 1"/>', i)
    bent = text[:j] + '<axis xyz="1 0 0"/>' + text[j + len('<axis xyz="0 0 1"/>') :]
    path = tmp_path / "bent.urdf"
    path.write_text(bent.replace('filename="', f'filename="{URDF.parent}/'))
    arm = scara.load_robot(path)
    with pytest.raises(
        InputError, match=r"rotor of joint 'joint2' turns with joint 'joint1'.*not parallel"
    ):
        coupling_matrix(arm)
    ctrl = ConstantTorque(arm, np.zeros(4), Q0)
    with pytest.raises(InputError, match="^rotor coupling: .*\n?$") as info:
        simulation.simulate(
            arm, ctrl, None, duration=0.01, plant_options=PlantOptions(rotor_coupling=True)
        )
    assert "\n" not in str(info.value)
    run = simulation.simulate(arm, ConstantTorque(arm, np.zeros(4), Q0), None, duration=0.01)
    assert run.q.shape == (11, 4)


def test_the_option_is_a_boolean() -> None:
    with pytest.raises(InputError, match="rotor_coupling must be true or false"):
        PlantOptions(rotor_coupling=1)


def test_the_study_row_is_off_by_default_and_a_boolean(tmp_path) -> None:
    """The seed study runs no twin (its numbers as before); study.rotor_coupling_row must be a
    boolean; with it, each run has a twin whose plant has the coupling."""
    from scara.study_config import load_study

    from scara.core.errors import ScenarioError

    seed = load_study()
    assert not seed.rotor_coupling_row and seed.coupling_runs() == {}
    assert len(seed.all_runs(sweep=False)) == len(seed.runs)
    study = tmp_path / "s.toml"
    study.write_text("[study]\nrotor_coupling_row = 1\n")
    with pytest.raises(ScenarioError, match="study.rotor_coupling_row must be true or false"):
        load_study(study)
    study.write_text("[study]\nrotor_coupling_row = true\n")
    cfg = load_study(study)
    twins = cfg.coupling_runs()
    assert list(twins) == [r.name for r in cfg.runs]
    for run in cfg.runs:
        assert twins[run.name].plant_options().rotor_coupling
        assert twins[run.name].name == f"{run.name}: rotor coupling"
        assert not run.plant_options().rotor_coupling
