"""Fault injection on the public API: every bad argument is a ScaraError naming it.

Each case calls one public function with one wrong argument (a wrong shape, a wrong type,
a non-finite number, an out-of-range gain, a run too large for memory) and asserts the
exception type, that it is a :class:`~scara.errors.ScaraError` and no bare builtin or
NumPy error, and that the message names the argument. Then the faults that used to pass
silently: NaN through the dynamics, a plant that is not the controller's arm, and
divergence messages that did not say which run failed.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import scara
from scara import clik, simulation
from scara import dynamics as dyn
from scara import kinematics as kin
from scara.control import (
    AdaptiveController,
    ConstantTorque,
    OperationalSpaceController,
    RobustController,
)
from scara.errors import (
    GainError,
    InputError,
    NotScaraError,
    ResourceError,
    ScaraError,
    SimulationError,
    SingularityError,
)
from scara.robot import DEFAULT_URDF
from scara.trajectory import Trajectory, build
from scara.urdf import example_robot_urdf

Q = np.array([0.3, 1.2, 0.7, 0.1])  # a regular configuration of the reference arm
Z = np.zeros(4)
pytestmark = pytest.mark.filterwarnings("ignore:Input .a. has an eigenvalue pair:RuntimeWarning")
BUILTINS = (ValueError, TypeError, IndexError, KeyError, AttributeError, np.linalg.LinAlgError)


@pytest.fixture(scope="module")
def arm() -> scara.Robot:
    return scara.load_robot()


@pytest.fixture(scope="module")
def line() -> Trajectory:
    return build({"duration": 0.3, "waypoints": [[0.45, 0.25, 0.2, 0.3], [0.45, 0.27, 0.2, 0.3]]})


@pytest.fixture(scope="module")
def ref(arm, line) -> clik.ClikResult:
    return clik.solve(arm, line, "second_order")


@pytest.fixture(scope="module")
def ur5() -> scara.Robot:
    return scara.load_robot(
        example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), ee_frame="tool0", strict=False
    )


def _expect(call: Callable[[], object], error: type[ScaraError], names: str) -> ScaraError:
    """Run ``call``; it must raise ``error`` (a ScaraError, no builtin) whose message names
    ``names``."""
    with pytest.raises(ScaraError) as info:
        call()
    exc = info.value
    assert isinstance(exc, error), f"{type(exc).__name__}: {exc}"
    assert not isinstance(exc, BUILTINS), f"{type(exc).__mro__} is a builtin error"
    assert re.search(names, str(exc)), f"message does not name {names!r}: {exc}"
    return exc


# (id, call(arm, line, ref), error, pattern the message must contain)
Case = tuple[str, Callable[..., object], type[ScaraError], str]

KINEMATICS: list[Case] = [
    ("pose q string", lambda a, t, r: kin.pose(a, "0 0 0.5 0"), InputError, r"\bq\b"),
    ("pose q None", lambda a, t, r: kin.pose(a, None), InputError, r"\bq\b"),
    ("pose q dict", lambda a, t, r: kin.pose(a, {"q": Q}), InputError, r"\bq\b"),
    ("pose q ragged", lambda a, t, r: kin.pose(a, [[0.1, 0.2], [0.3]]), InputError, r"\bq\b"),
    ("pose q booleans", lambda a, t, r: kin.pose(a, [True, False, True, True]), InputError, "q"),
    (
        "pose q numeric strings",
        lambda a, t, r: kin.pose(a, ["0", "1", "0.6", "0"]),
        InputError,
        "q",
    ),
    ("pose q complex", lambda a, t, r: kin.pose(a, Q + 1j), InputError, r"\bq\b"),
    ("pose q shape 3", lambda a, t, r: kin.pose(a, Q[:3]), InputError, r"q must have shape \(4,\)"),
    ("pose q column", lambda a, t, r: kin.pose(a, Q[:, None]), InputError, r"q .*\(4, 1\)"),
    ("pose robot swapped", lambda a, t, r: kin.pose(Q, a), InputError, "robot"),
    (
        "transform q inf",
        lambda a, t, r: kin.transform(a, [0, np.inf, 0.6, 0]),
        InputError,
        r"q\[1\]",
    ),
    (
        "jacobian q NaN",
        lambda a, t, r: kin.analytic_jacobian(a, [0, np.nan, 0.6, 0]),
        InputError,
        "q",
    ),
    ("jacobian dot dq", lambda a, t, r: kin.analytic_jacobian_dot(a, Q, "fast"), InputError, "dq"),
    (
        "ik pose shape",
        lambda a, t, r: kin.inverse_kinematics(a, [0.5, 0.2, 0.6]),
        InputError,
        r"\bx\b",
    ),
    (
        "ik pose NaN",
        lambda a, t, r: kin.inverse_kinematics(a, [0.5, np.nan, 0.6, 0]),
        InputError,
        "x",
    ),
    (
        "ik elbow",
        lambda a, t, r: kin.inverse_kinematics(a, [0.5, 0.2, 0.6, 0], 1),
        InputError,
        "elbow",
    ),
    (
        "ik many shape",
        lambda a, t, r: kin.inverse_kinematics_many(a, np.zeros((3, 3))),
        InputError,
        "X",
    ),
    ("wrap angle string", lambda a, t, r: kin.wrap_angle("pi"), InputError, "angle"),
    ("pose error shapes", lambda a, t, r: kin.pose_error(Z, Z[:3]), InputError, r"\bx\b"),
    ("unwrap phi 1-D", lambda a, t, r: kin.unwrap_phi(Z), InputError, r"\bx\b"),
    ("manipulability q", lambda a, t, r: kin.manipulability(a, [0, 0]), InputError, r"\bq\b"),
    ("is_singular tol", lambda a, t, r: kin.is_singular(a, Q, tol="1e-6"), InputError, "tol"),
    ("ellipse q NaN", lambda a, t, r: kin.velocity_ellipsoid(a, Q * np.nan), InputError, r"q\[0\]"),
    ("outline n", lambda a, t, r: kin.force_ellipsoid(a, Q).outline(n=2.5), InputError, r"\bn\b"),
    ("geometry not a robot", lambda a, t, r: kin.geometry("scara.urdf"), InputError, "robot"),
]

DYNAMICS: list[Case] = [
    ("mass matrix q short", lambda a, t, r: dyn.mass_matrix(a, Z[:3]), InputError, r"\bq\b"),
    ("mass matrix robot None", lambda a, t, r: dyn.mass_matrix(None, Q), InputError, "robot"),
    ("coriolis dq string", lambda a, t, r: dyn.coriolis_matrix(a, Q, "0"), InputError, r"\bdq\b"),
    ("gravity q list of None", lambda a, t, r: dyn.gravity(a, [None] * 4), InputError, r"\bq\b"),
    ("gravity q a Robot", lambda a, t, r: dyn.gravity(a, a), InputError, r"\bq\b"),
    ("friction dq NaN", lambda a, t, r: dyn.friction(a, [0, np.nan, 0, 0]), InputError, "dq"),
    ("friction batch width", lambda a, t, r: dyn.friction(a, np.zeros((5, 3))), InputError, "dq"),
    (
        "inverse dynamics ddq",
        lambda a, t, r: dyn.inverse_dynamics(a, Q, Z, Z[:2]),
        InputError,
        "ddq",
    ),
    (
        "forward dynamics tau dict",
        lambda a, t, r: dyn.forward_dynamics(a, Q, Z, {}),
        InputError,
        "tau",
    ),
    (
        "forward dynamics bool",
        lambda a, t, r: dyn.forward_dynamics(a, Q, Z, True),
        InputError,
        "tau",
    ),
    (
        "kinetic energy dq inf",
        lambda a, t, r: dyn.kinetic_energy(a, Q, [np.inf] * 4),
        InputError,
        "dq",
    ),
    ("potential energy q", lambda a, t, r: dyn.potential_energy(a, "up"), InputError, r"\bq\b"),
    ("regressor dq_r", lambda a, t, r: dyn.regressor(a, Q, Z, Z[:3], Z), InputError, "dq_r"),
    (
        "regressor out",
        lambda a, t, r: dyn.regressor(a, Q, Z, Z, Z, out=np.zeros(3)),
        InputError,
        "out",
    ),
    (
        "base parameters n",
        lambda a, t, r: dyn.base_parameters(a, n_samples=0),
        InputError,
        "n_samples",
    ),
    ("base parameters tol", lambda a, t, r: dyn.base_parameters(a, tol=np.nan), InputError, "tol"),
    ("perturbed relative", lambda a, t, r: dyn.perturbed(a, "0.1"), InputError, "relative"),
    ("perturbed range", lambda a, t, r: dyn.perturbed(a, 1.5), InputError, "relative"),
    ("parameters not a robot", lambda a, t, r: dyn.parameters([1.0]), InputError, "robot"),
]

GAINS: list[Case] = [
    ("robust kp string", lambda a, t, r: RobustController(a, kp="50"), GainError, "KP.*'kp'"),
    ("robust kd length", lambda a, t, r: RobustController(a, kd=[1, 2, 3]), GainError, "KD.*'kd'"),
    ("robust kp NaN", lambda a, t, r: RobustController(a, kp=np.nan), GainError, "KP"),
    ("robust kp negative", lambda a, t, r: RobustController(a, kp=-5.0), GainError, "KP"),
    ("robust rho string", lambda a, t, r: RobustController(a, rho="ten"), GainError, "rho"),
    ("robust rho negative", lambda a, t, r: RobustController(a, rho=-1.0), GainError, "rho"),
    ("robust eps None", lambda a, t, r: RobustController(a, eps=None), GainError, "eps"),
    ("robust p bool", lambda a, t, r: RobustController(a, p=True), GainError, r"\bP\b.*'p'"),
    (
        "robust gains underflow",
        lambda a, t, r: RobustController(a, kp=1e-300, kd=1e-300),
        GainError,
        "Lyapunov.*KP",
    ),
    (
        "robust rho overflow",
        lambda a, t, r: simulation.simulate(a, RobustController(a, rho=1e308), r),
        GainError,
        "robust controller",
    ),
    ("adaptive lam zero", lambda a, t, r: AdaptiveController(a, lam=0.0), GainError, "'lam'"),
    (
        "adaptive gamma list",
        lambda a, t, r: AdaptiveController(a, gamma=[1, 2]),
        GainError,
        "gamma",
    ),
    (
        "adaptive pi0 length",
        lambda a, t, r: AdaptiveController(a, pi0=np.ones(3)),
        GainError,
        "pi0",
    ),
    (
        "opspace ki dict",
        lambda a, t, r: OperationalSpaceController(a, ki={"x": 1}),
        GainError,
        "KI",
    ),
    ("opspace kd inf", lambda a, t, r: OperationalSpaceController(a, kd=np.inf), GainError, "KD"),
    (
        "opspace ki nested",
        lambda a, t, r: OperationalSpaceController(a, ki=[[1], [2, 3]]),
        GainError,
        "KI",
    ),
    ("controller model array", lambda a, t, r: RobustController(np.eye(4)), InputError, "model"),
    ("constant torque tau", lambda a, t, r: ConstantTorque(a, tau="zero"), InputError, "tau"),
    (
        "prepare grid string",
        lambda a, t, r: RobustController(a).prepare(r, "0 to 1 s"),
        InputError,
        "control grid",
    ),
    ("clik K string", lambda a, t, r: clik.solve(a, t, "inverse", K="100"), GainError, r"\bK\b"),
    (
        "clik K shape",
        lambda a, t, r: clik.solve(a, t, "inverse", K=np.ones(3)),
        GainError,
        r"\bK\b",
    ),
    (
        "clik KP negative",
        lambda a, t, r: clik.solve(a, t, "second_order", KP=-1.0),
        GainError,
        "KP",
    ),
    ("clik k0 string", lambda a, t, r: clik.solve(a, t, "pseudoinverse", k0="1"), GainError, "k0"),
    (
        "clik damping NaN",
        lambda a, t, r: clik.solve(a, t, "inverse", damping=np.nan),
        GainError,
        "damping",
    ),
]


def _sim(**kw: object) -> Callable[..., object]:
    """A robust-controller run on the reference with one keyword changed."""
    return lambda a, t, r: simulation.simulate(a, RobustController(a), r, **kw)


def _solve(scheme: object = "inverse", **kw: object) -> Callable[..., object]:
    return lambda a, t, r: clik.solve(a, t, scheme, **kw)  # type: ignore[arg-type]


RUNS: list[Case] = [
    ("simulate dt zero", _sim(dt=0.0), InputError, r"\bdt\b"),
    ("simulate dt string", _sim(dt="1ms"), InputError, r"\bdt\b"),
    ("simulate dt inf", _sim(dt=np.inf), InputError, r"\bdt\b"),
    ("simulate duration NaN", _sim(duration=np.nan), InputError, "duration"),
    ("simulate duration < dt", _sim(duration=1e-5), InputError, "duration"),
    ("simulate substeps float", _sim(substeps=2.5), InputError, "substeps"),
    ("simulate substeps bool", _sim(substeps=True), InputError, "substeps"),
    ("simulate q0 shape", _sim(q0=Z[:3]), InputError, "q0"),
    ("simulate dq0 NaN", _sim(dq0=[0, np.nan, 0, 0]), InputError, "dq0"),
    ("simulate disturbance", _sim(disturbance="wind"), InputError, "disturbance"),
    ("simulate name", _sim(name=3), InputError, "name"),
    ("simulate progress", _sim(progress="yes"), InputError, "progress"),
    ("simulate substeps huge", _sim(substeps=10**9), InputError, "substeps"),
    ("simulate dt beyond duration", _sim(dt=10.0), InputError, "duration"),
    (
        "simulate reference NaN",
        lambda a, t, r: simulation.simulate(a, RobustController(a), replace(r, q=r.q * np.nan)),
        InputError,
        "reference q",
    ),
    (
        "simulate plant array",
        lambda a, t, r: simulation.simulate(Q, RobustController(a), r),
        InputError,
        "plant",
    ),
    (
        "simulate controller class",
        lambda a, t, r: simulation.simulate(a, RobustController, r),
        InputError,
        "controller",
    ),
    (
        "simulate reference type",
        lambda a, t, r: simulation.simulate(a, RobustController(a), t),
        InputError,
        "reference must be a ClikResult",
    ),
    (
        "simulate reference None",
        lambda a, t, r: simulation.simulate(a, OperationalSpaceController(a), None, duration=0.1),
        InputError,
        "Trajectory",
    ),
    (
        "simulate memory",
        lambda a, t, r: simulation.simulate(a, ConstantTorque(a, q0=Q), None, duration=1e9),
        ResourceError,
        "run 'constant_torque'.*memory",
    ),
    ("clik scheme", _solve("newton"), InputError, "scheme"),
    ("clik scheme list", _solve(["inverse"]), InputError, "scheme"),
    (
        "clik trajectory",
        lambda a, t, r: clik.solve(a, "seed_path.toml", "inverse"),  # type: ignore[arg-type]
        InputError,
        "trajectory",
    ),
    ("clik robot", lambda a, t, r: clik.solve(None, t, "inverse"), InputError, "robot"),
    ("clik dt negative", _solve(dt=-1e-3), InputError, r"\bdt\b"),
    ("clik duration string", _solve(duration="1"), InputError, "duration"),
    ("clik q0 shape", _solve(q0=[0, 1]), InputError, "q0"),
    ("clik sin_min", _solve(sin_min=2.0), InputError, "sin_min"),
    ("clik memory", _solve(dt=1e-12), ResourceError, "inverse CLIK.*memory"),
]

CASES = KINEMATICS + DYNAMICS + GAINS + RUNS


@pytest.mark.parametrize("call, error, names", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_argument_is_a_scara_error_naming_it(arm, line, ref, call, error, names) -> None:
    _expect(lambda: call(arm, line, ref), error, names)


def test_gravity_with_a_nan_configuration_raises(arm) -> None:
    _expect(lambda: dyn.gravity(arm, np.array([0.0, np.nan, 0.6, 0.0])), InputError, r"q\[1\]")


def test_forward_dynamics_with_an_infinite_torque_raises(arm) -> None:
    tau = np.array([0.0, 0.0, np.inf, 0.0])
    _expect(lambda: dyn.forward_dynamics(arm, Q, Z, tau), InputError, r"tau\[2\]")


def test_dynamics_refuse_finite_inputs_that_overflow_to_nan(arm) -> None:
    _expect(lambda: dyn.inverse_dynamics(arm, Q, np.full(4, 1e200), Z), InputError, "tau is not")


def test_batched_and_plain_inputs_still_work(arm) -> None:
    """The checks keep what the functions accept: (N, 4) where supported, ints, lists."""
    rng = np.random.default_rng(0)
    dQ = rng.normal(size=(5, 4))
    np.testing.assert_allclose(
        dyn.friction(arm, dQ), np.stack([dyn.friction(arm, v) for v in dQ]), rtol=1e-15
    )
    X = np.stack([kin.pose(arm, Q), kin.pose(arm, Q + 0.01)])
    np.testing.assert_allclose(
        kin.pose(arm, kin.inverse_kinematics_many(arm, X)[1]), X[1], atol=1e-12
    )
    assert kin.pose_error(X, X[::-1]).shape == (2, 4)
    assert kin.unwrap_phi(X).shape == (2, 4)
    np.testing.assert_allclose(kin.pose(arm, Q.tolist()), kin.pose(arm, Q), rtol=0, atol=0)
    np.testing.assert_array_equal(
        dyn.gravity(arm, [0, 1, 1, 0]), dyn.gravity(arm, [0.0, 1.0, 1.0, 0.0])
    )


def _variant(tmp_path: Path, name: str, pattern: str, replacement: str) -> scara.Robot:
    text, n = re.subn(pattern, replacement, DEFAULT_URDF.read_text(), count=1, flags=re.S)
    assert n == 1, pattern
    path = tmp_path / name
    path.write_text(text)
    return scara.load_robot(path)


class _NoPrepare(RobustController):
    """Fails the test if the run gets as far as preparing the controller."""

    def prepare(self, reference, t):  # type: ignore[override]
        raise AssertionError("the mismatch was not refused before the run")


def test_plant_with_other_joint_count_is_refused_at_start(arm, ur5, ref) -> None:
    exc = _expect(
        lambda: simulation.simulate(ur5, _NoPrepare(arm), ref, duration=0.1),
        InputError,
        "plant ur5_robot.urdf",
    )
    assert "scara.urdf (4 joints R R P R)" in str(exc) and "6 joints" in str(exc)


def test_plant_with_other_joint_kinds_is_refused_at_start(arm, ref, tmp_path) -> None:
    rrrr = _variant(
        tmp_path,
        "rrrr.urdf",
        r'<joint name="joint3" type="prismatic">',
        '<joint name="joint3" type="revolute">',
    )
    exc = _expect(
        lambda: simulation.simulate(rrrr, _NoPrepare(arm), ref, duration=0.1),
        InputError,
        "rrrr.urdf",
    )
    assert "R R R R" in str(exc) and "scara.urdf" in str(exc)


def test_pose_based_controller_refuses_a_plant_that_is_not_a_scara(arm, line, tmp_path) -> None:
    tilted = _variant(
        tmp_path, "tilted.urdf", r'(<joint name="joint2" type="revolute">.*?)<axis xyz="0 0 1"/>',
        r'\1<axis xyz="1 0 0"/>',
    )  # fmt: skip
    ctrl = OperationalSpaceController(arm)
    ctrl.prepare = _NoPrepare.prepare.__get__(ctrl)  # type: ignore[method-assign]
    exc = _expect(
        lambda: simulation.simulate(tilted, ctrl, line, duration=0.1), NotScaraError, "tilted.urdf"
    )
    assert "scara.urdf" in str(exc) and "joint2" in str(exc)


def test_divergence_names_the_run_the_time_and_the_joint(arm) -> None:
    push = ConstantTorque(arm, np.array([0, 0, 0, 20.0]) + dyn.gravity(arm, Q), q0=Q)
    _expect(
        lambda: simulation.simulate(arm, push, None, duration=5.0, name="wrist_push"),
        SimulationError,
        r"run 'wrist_push': t = \d+\.\d+ s: joint 'joint4' .* far beyond its limits",
    )


def test_bad_torque_from_a_controller_names_the_run(arm) -> None:
    class Talks(ConstantTorque):
        def torque(self, k, q, dq):
            return "zero" if k == 3 else self.tau

    _expect(
        lambda: simulation.simulate(arm, Talks(arm, q0=Q), None, duration=0.01, name="chatty"),
        SimulationError,
        "run 'chatty': constant_torque returned a torque of str",
    )


def test_singularity_inside_a_run_names_the_run(arm) -> None:
    """The operational-space law meets th2 -> 0 on a radial line out to full stretch."""
    radial = build({"duration": 1.0, "waypoints": [[0.95, 0.0, 0.2, 0.0], [1.0, 0.0, 0.2, 0.0]]})
    _expect(
        lambda: simulation.simulate(arm, OperationalSpaceController(arm), radial, name="reach"),
        SingularityError,
        r"run 'reach': operational-space controller: J_A singular at t = ",
    )


def test_clik_singularity_names_the_scheme(arm) -> None:
    radial = build({"duration": 2.0, "waypoints": [[0.8, 0.0, 0.2, 0.0], [1.0, 0.0, 0.2, 0.0]]})
    _expect(lambda: clik.solve(arm, radial, "inverse"), SingularityError, "inverse CLIK")
