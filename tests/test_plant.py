"""The plant's limits (scara.plant): actuator saturation, torque rate limit, hard stops.

Each against a case worked out by hand: a saturated constant torque is the same run as the
limit applied directly (bit for bit); a step in the command reaches the plant as a ramp of
rate dt per step; a joint pushed into its stop with a constant torque settles at the static
penetration F / K of the spring (to 2 %, the damper idle at rest) and never beyond a few
times it.
"""

from __future__ import annotations

import numpy as np
import pytest
from scara.control import ConstantTorque, Controller
from scara.errors import InputError
from scara.plant import PlantOptions
from scara.simulation import SimResult

import scara
from scara import dynamics as dyn
from scara import simulation

Q0 = np.array([0.0, 0.5, 0.8, 0.0])


@pytest.fixture(scope="module")
def arm() -> scara.Robot:
    return scara.load_robot()


class StepCommand(Controller):
    """Holds gravity, and from step ``k0`` adds ``extra`` to the command."""

    name = "step_command"

    def __init__(self, model, k0: int, extra: np.ndarray) -> None:
        super().__init__(model)
        self.k0, self.extra = k0, extra
        self.g = dyn.gravity(model, Q0)

    def prepare(self, reference, t) -> None:
        self._set_grid(t)

    def initial_state(self):
        return Q0.copy(), np.zeros(4)

    def torque(self, k, q, dq):
        return self.g + (self.extra if k >= self.k0 else 0.0)

    def reference(self, k):
        return np.full(4, np.nan), None


def test_saturation_clips_at_the_effort_limit_and_equals_the_limit_applied(arm) -> None:
    """Joint 2 commanded 150 N m (limit 100): the plant applies exactly 100, every step is
    counted as saturated, and the run is the run of a command of 100 N m, bit for bit."""
    g = dyn.gravity(arm, Q0)
    over = g + np.array([0.0, 150.0, 0.0, 0.0])
    at = g + np.array([0.0, 100.0, 0.0, 0.0])
    run = simulation.simulate(arm, ConstantTorque(arm, over, q0=Q0), None, duration=0.2)
    same = simulation.simulate(arm, ConstantTorque(arm, at, q0=Q0), None, duration=0.2)
    assert np.abs(run.tau).max(axis=0).tolist() <= arm.effort_limit.tolist()
    assert np.all(np.abs(run.tau) <= arm.effort_limit)
    assert np.all(run.tau[:, 1] == 100.0) and np.all(run.tau_cmd[:, 1] == 150.0)
    m = run.metrics()
    assert m["saturated_steps"] == [0, len(run.t), 0, 0]
    assert m["saturated_fraction"] == [0.0, 1.0, 0.0, 0.0]
    assert m["peak_commanded_torque"][1] == 150.0 and m["peak_torque"][1] == 100.0
    for key in ("q", "dq", "tau"):
        assert np.array_equal(getattr(run, key), getattr(same, key)), key


def test_without_saturation_the_command_reaches_the_plant(arm) -> None:
    over = dyn.gravity(arm, Q0) + np.array([0.0, 150.0, 0.0, 0.0])
    run = simulation.simulate(
        arm, ConstantTorque(arm, over, q0=Q0), None, duration=0.05,
        plant_options=PlantOptions(saturation=False),
    )  # fmt: skip
    assert np.all(run.tau[:, 1] == 150.0) and run.metrics()["saturated_steps"] == [0, 0, 0, 0]
    assert run.torque_limit_steps.tolist() == [0, len(run.t), 0, 0]  # commanded above


def test_rate_limit_turns_a_step_into_a_ramp(arm) -> None:
    """A 40 N m step at step 10 on joint 1 under a 2000 N m/s bound at dt = 1 ms reaches the
    plant as +2 N m per step: 20 steps from gravity to the full command."""
    extra = np.array([40.0, 0.0, 0.0, 0.0])
    ctrl = StepCommand(arm, 10, extra)
    run = simulation.simulate(
        arm, ctrl, None, duration=0.05, plant_options=PlantOptions(torque_rate_limit=2000.0)
    )
    g = dyn.gravity(arm, Q0)[0]
    expected = g + np.clip(2.0 * (np.arange(len(run.t)) - 9), 0.0, 40.0)
    np.testing.assert_allclose(run.tau[:, 0], expected, rtol=0, atol=1e-12)
    assert np.all(run.tau_cmd[10:, 0] == g + 40.0)
    assert run.metrics()["saturated_steps"][0] == 19  # steps 10..28 lag the command


@pytest.mark.parametrize("joint, push", [(0, 150.0), (2, 250.0)])
def test_a_hard_stop_holds_a_joint_pushed_into_it(arm, joint: int, push: float) -> None:
    """A joint 1 mrad (or 1 mm) inside its upper limit, pushed outward with a constant torque
    (gravity held), settles at the spring's static penetration F / K, K = B_ii omega^2 at the
    start, to 2 %; its largest penetration stays below 3 F / K. Without the stop the same
    push carries the joint far beyond the limit."""
    q0 = Q0.copy()
    q0[joint] = arm.q_upper[joint] - 1e-3
    tau = dyn.gravity(arm, q0)
    tau[joint] += push
    opts = PlantOptions(hard_stops=True)
    run = simulation.simulate(
        arm, ConstantTorque(arm, tau, q0=q0), None, duration=1.0, plant_options=opts
    )
    B = np.diag(scara.dynamics.mass_matrix(arm, q0))
    static = push / (B[joint] * opts.stop_frequency**2)
    pen = run.q[:, joint] - arm.q_upper[joint]
    assert pen[-1] == pytest.approx(static, rel=0.02)
    assert pen.max() < 3 * static
    free = simulation.simulate(arm, ConstantTorque(arm, tau, q0=q0), None, duration=0.1)
    assert free.q[-1, joint] - arm.q_upper[joint] > 100 * static


def test_a_stop_too_stiff_for_the_step_is_refused(arm) -> None:
    ctrl = ConstantTorque(arm, dyn.gravity(arm, Q0), q0=Q0)
    with pytest.raises(InputError, match=r"stop_frequency = 1000 rad/s is too stiff .* 2 substeps"):
        simulation.simulate(
            arm, ctrl, None, duration=0.01,
            plant_options=PlantOptions(hard_stops=True, stop_frequency=1000.0),
        )  # fmt: skip
    run = simulation.simulate(
        arm, ctrl, None, duration=0.01, substeps=2,
        plant_options=PlantOptions(hard_stops=True, stop_frequency=1000.0),
    )  # fmt: skip
    assert np.isfinite(run.q).all()


@pytest.mark.parametrize(
    "options, message",
    [
        ({"torque_rate_limit": -1.0}, "torque_rate_limit must be one number or one per joint, "
                                      "each > 0"),
        ({"torque_rate_limit": (1.0, 2.0)}, r"torque_rate_limit must be one number or 4 \(one"),
        ({"torque_rate_limit": "abc"}, "torque_rate_limit must be numbers, got str"),
        ({"torque_rate_limit": 5j}, "torque_rate_limit must be real numbers, got complex"),
        ({"hard_stops": True, "stop_damping_ratio": 0.0}, "stop_damping_ratio"),
        ({"hard_stops": True, "stop_frequency": float("nan")}, "stop_frequency"),
        ({"saturation": "yes"}, "saturation must be true or false"),
    ],
)  # fmt: skip
def test_bad_plant_options_are_one_line_errors(arm, options, message) -> None:
    """Refused when built (each option alone) or when the run starts (against the arm)."""
    ctrl = ConstantTorque(arm, dyn.gravity(arm, Q0), q0=Q0)
    with pytest.raises(InputError, match=message) as info:
        opts = PlantOptions(**options)
        simulation.simulate(arm, ctrl, None, duration=0.01, plant_options=opts)
    assert "\n" not in str(info.value)


def test_commanded_and_applied_torque_round_trip_through_the_run_file(arm, tmp_path) -> None:
    over = dyn.gravity(arm, Q0) + np.array([0.0, 150.0, 0.0, 0.0])
    run = simulation.simulate(arm, ConstantTorque(arm, over, q0=Q0), None, duration=0.05)
    run.save(tmp_path / "r.npz")
    back = SimResult.load(tmp_path / "r.npz")
    assert np.array_equal(back.tau_cmd, run.tau_cmd) and np.array_equal(back.tau, run.tau)
    assert back.plant_options == PlantOptions().describe()
    assert back.metrics()["saturated_steps"] == run.metrics()["saturated_steps"]


def _weak_quill_run(antiwindup: bool):
    """The operational-space controller with integral action on the 3 s short path, on a
    quill whose motor (100 N, model and plant alike) cannot hold the arm with a 6 kg
    payload (117.7 N of weight): the plant saturates from the first tenth of a second on
    and the quill rests on its hard stop."""
    import tomllib
    from scara.control import OperationalSpaceController
    from scara.trajectory import build

    from tests.conftest import SHORT_PATH

    model, plant = scara.load_robot(), scara.load_robot(payload=6.0)
    for robot in (model, plant):
        robot.effort_limit[2] = 100.0
    traj = build(tomllib.loads(SHORT_PATH))
    ctrl = OperationalSpaceController(model, antiwindup=antiwindup)
    return simulation.simulate(plant, ctrl, traj, plant_options=PlantOptions(hard_stops=True))


def test_anti_windup_holds_the_integral_while_the_quill_is_saturated() -> None:
    """Without anti-windup the z integral grows for as long as the saturation lasts (about
    dt * sum of the error: centimetre-seconds); with it, it holds at its value when the
    saturation began. The applied torque never exceeds the 100 N limit in either run."""
    wound, held = _weak_quill_run(False), _weak_quill_run(True)
    for run in (wound, held):
        assert np.abs(run.tau[:, 2]).max() <= 100.0
        assert run.metrics()["saturated_fraction"][2] > 0.9
    i_wound = wound.logs["error_integral"][:, 2]
    i_held = held.logs["error_integral"][:, 2]
    assert abs(i_wound[-1]) > 20 * abs(i_held[-1])
    first = int(np.argmax(held.tau_cmd[:, 2] != held.tau[:, 2]))  # saturation begins
    assert np.all(i_held[first + 1 :] == i_held[first + 1])  # held from there on


def test_anti_windup_sees_a_plant_weaker_than_its_model() -> None:
    """The model believes the quill's motor gives 10 kN; the plant's gives 100 N, too little
    for the arm with a 6 kg payload: the command stays within the model's limit, so only the
    plant's applied torque (its log, bound by the simulator) tells the controller that it
    saturates, and the integral holds from the step after the saturation begins."""
    import tomllib
    from scara.control import OperationalSpaceController
    from scara.trajectory import build

    from tests.conftest import SHORT_PATH

    model, plant = scara.load_robot(), scara.load_robot(payload=6.0)
    model.effort_limit[2], plant.effort_limit[2] = 10_000.0, 100.0
    traj = build(tomllib.loads(SHORT_PATH))
    run = simulation.simulate(plant, OperationalSpaceController(model), traj,
                              plant_options=PlantOptions(hard_stops=True))  # fmt: skip
    assert np.abs(run.tau_cmd).max(axis=0)[2] < 10_000.0  # never beyond the model's limit
    sat = run.tau_cmd[:, 2] != run.tau[:, 2]
    assert sat.mean() > 0.5
    i_z = run.logs["error_integral"][:, 2]
    first = int(np.argmax(sat))
    k = np.flatnonzero(sat[:-1] & sat[1:])[:50] + 1  # steps after a saturated one
    np.testing.assert_array_equal(i_z[k + 1], i_z[k])  # held there
    assert i_z[first + 1] == i_z[first + 2]


def test_the_shipped_coulomb_variant_is_what_write_coulomb_variant_writes(tmp_path) -> None:
    """robots/scara/scara_coulomb.urdf is generated: the reference SCARA with Coulomb friction
    (scara.data.COULOMB_VARIANT); regenerated, it is the same file byte for byte, and it
    differs from the reference only there."""
    from scara.urdf import write_coulomb_variant

    from scara import data

    shipped = data.path(data.URDF_COULOMB)
    assert write_coulomb_variant(tmp_path / "c.urdf").read_bytes() == shipped.read_bytes()
    variant, reference = scara.load_robot(shipped), scara.load_robot()
    assert variant.coulomb_friction.tolist() == list(data.COULOMB_VARIANT.values())
    assert np.array_equal(dyn.parameters(variant), dyn.parameters(reference))
    for key in ("q_lower", "q_upper", "effort_limit", "gear_ratio", "viscous_friction"):
        assert np.array_equal(getattr(variant, key), getattr(reference, key)), key


def test_coulomb_friction_is_the_plants_alone(arm) -> None:
    """Every registered controller compensates the model's viscous friction and no Coulomb
    friction, even when its model's URDF has some."""
    from scara.control import CONTROLLERS

    from scara import data

    model = scara.load_robot(data.path(data.URDF_COULOMB))
    for cls in CONTROLLERS.values():
        F = cls(model).friction_model()
        assert F[0].tolist() == model.viscous_friction.tolist() and not F[1].any(), cls.name
