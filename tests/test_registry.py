"""Every registered controller and every registered CLIK scheme through the same properties.

The registries :data:`scara.control.CONTROLLERS` and :data:`scara.clik.SCHEMES` drive the
parametrisation: a class added to either runs through every test here without editing it.

Controllers (each with its DEFAULT gains, plant = the model without payload), on the 3 s
``SHORT_PATH`` of ``tests/conftest.py``, simulated for :data:`RUN_S` = 12 s (the reference
holds its end pose after 3 s) from a start :data:`OFFSET` off the reference, at rest:

1. converges: the position error over the last second stays below :data:`SETTLED` = 5 % of its
   value at t = 0;
2. finite: every array of the result, logs included;
3. deterministic: a second run gives bit-identical arrays;
4. logs exactly the keys it declares (``log_keys``), with ``log_columns(nv)`` columns per step;
5. the registry maps each name to its class, ``controller_class`` resolves it, and an unknown
   name is refused with a one-line message listing every registered name;
6. ``metrics`` gives finite numbers and ``report`` a list of strings without "nan".

CLIK schemes, on the same waypoints re-timed to 12 s (``solve`` never runs past the path, so
the path itself is longer), from q0 = the inverse kinematics of the start plus :data:`OFFSET`:
converge (the tracked error at the end below :data:`SETTLED` of its start), finite,
deterministic, the name mapping and the unknown-scheme error.

The compiled laws themselves are checked against independent formulas in
tests/test_control_laws.py and tests/test_clik_schemes.py; nothing here repeats that.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import re

import numpy as np
import pytest
from scara.control import CONTROLLERS, JointSpaceController, controller_class
from scara.errors import InputError
from scara.simulation import SimResult, simulate
from scara.study import control_metrics

import scara
from scara import clik
from scara import kinematics as kin
from tests.conftest import SHORT_PATH

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10 (requires-python >= 3.10)
    import tomli as tomllib

#: The start's offset from the reference [rad, rad, m, rad]: 11.2 mm of position error and
#: 0.02 rad of heading at t = 0 on SHORT_PATH's first pose.
OFFSET = np.array([0.02, -0.02, 0.005, 0.02])
DT = 1e-3  # [s] the control and CLIK step
RUN_S = 12.0  # [s] every controller run: the 3 s path, then 9 s holding its end pose
CLIK_PATH_S = 12.0  # [s] the CLIK path: SHORT_PATH's waypoints re-timed
#: Settled error as a fraction of the error at t = 0, for controllers and schemes alike.
#:
#: Why a ratio, and why 5 %: without feedback (the exact feedforward on the exact model) a
#: joint offset is kept, ratio ~ 1; the ratio falls only through the feedback. The slowest
#: default loop is e'' + KD e' + KP e = 0 with KP = 50, KD = 150 (computed torque, and the
#: second-order CLIK): a pole at -0.334 rad/s, so exp(-0.334 t). Over the last second of a
#: 12 s run that is <= exp(-0.334 * 11) = 0.025 (measured 0.0254 for computed torque, 0.0182
#: at 12 s for second-order CLIK): 5 % leaves a 2x margin. On the 3 s path alone it would be
#: 0.37, which is why the runs are 12 s long rather than the bound looser.
SETTLED = 0.05
MIN_START_ERROR = 0.005  # [m] the start must really be off the reference (11.2 mm measured)
#: Gains other than the defaults, per CLIK scheme, and why. The transpose scheme's default
#: K = I (the seed's) lags 0.12 m behind this 12 s path even from the exact start (measured),
#: so no start converges; K = 200 is within its bound 2 / (dt ||J||^2) ~ 465 and brings the
#: end error to 1.3 % of the start (measured).
CLIK_GAINS: dict[str, dict[str, float]] = {"transpose": {"K": 200.0}}
#: A standalone "nan" or "inf" (any case) in a report line: a number that failed to format.
NOT_A_NUMBER = re.compile(r"\b(nan|inf)\b", re.IGNORECASE)

CONTROLLER_NAMES = sorted(CONTROLLERS)
SCHEME_NAMES = sorted(clik.SCHEMES)


# ------------------------------------------------------------------------------------------
# Shared runs: each controller / scheme is run twice (the second for determinism), once each
# ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def model() -> scara.Robot:
    return scara.load_robot()


@pytest.fixture(scope="module")
def short_path() -> scara.trajectory.Trajectory:
    return scara.trajectory.build(tomllib.loads(SHORT_PATH))


@pytest.fixture(scope="module")
def joint_reference(model, short_path) -> clik.ClikResult:
    """The joint-space controllers' reference: second-order CLIK along the short path (the
    study's reference scheme), from the exact start."""
    return clik.solve(model, short_path, "second_order", dt=DT)


@pytest.fixture(scope="module")
def controller_run(model, short_path, joint_reference):
    """``get(name, copy=0)``: the perturbed run of controller ``name`` (copy 1: a second,
    independent run with a fresh controller), computed once per module."""
    cache: dict[tuple[str, int], SimResult] = {}
    references = {"joint": joint_reference, "pose": short_path}

    def get(name: str, copy: int = 0) -> SimResult:
        if (name, copy) not in cache:
            cls = CONTROLLERS[name]
            reference = references[cls.reference_kind]
            # the reference's start as the controller itself sees it (its initial_state)
            probe = cls(model)
            probe.prepare(reference, np.arange(2) * DT)
            q_start, _ = probe.initial_state()
            cache[name, copy] = simulate(
                model,
                cls(model),
                reference,
                dt=DT,
                duration=RUN_S,
                q0=q_start + OFFSET,
                dq0=np.zeros(model.model.nv),
                progress=False,
            )
        return cache[name, copy]

    return get


@pytest.fixture(scope="module")
def clik_path() -> scara.trajectory.Trajectory:
    data = tomllib.loads(SHORT_PATH)
    data["duration"] = CLIK_PATH_S
    return scara.trajectory.build(data)


@pytest.fixture(scope="module")
def clik_run(model, clik_path):
    """``get(scheme, copy=0)``: the scheme's run from the perturbed q0, computed once."""
    cache: dict[tuple[str, int], clik.ClikResult] = {}
    q0 = kin.inverse_kinematics(model, clik_path.sample(0.0).x, clik_path.elbow) + OFFSET

    def get(scheme: str, copy: int = 0) -> clik.ClikResult:
        if (scheme, copy) not in cache:
            cache[scheme, copy] = clik.solve(
                model, clik_path, scheme, dt=DT, q0=q0.copy(), **CLIK_GAINS.get(scheme, {})
            )
        return cache[scheme, copy]

    return get


def arrays(result: object) -> dict[str, np.ndarray]:
    """Every array of a SimResult or ClikResult by name, a SimResult's logs as ``log_<key>``."""
    out = {
        f.name: getattr(result, f.name)
        for f in dataclasses.fields(result)
        if isinstance(getattr(result, f.name), np.ndarray)
    }
    for key, value in getattr(result, "logs", {}).items():
        out[f"log_{key}"] = np.asarray(value)
    return out


def position_error(run: SimResult) -> np.ndarray:
    """(N,) norm of the pose's position error [m]."""
    return np.linalg.norm(run.error()[:, :3], axis=1)


# ------------------------------------------------------------------------------------------
# Controllers
# ------------------------------------------------------------------------------------------


def test_the_registry_holds_the_package_controllers() -> None:
    """None of the five has dropped out of the registry (and so out of this module)."""
    expected = {"robust", "adaptive", "operational_space", "computed_torque", "pd_gravity"}
    assert expected <= set(CONTROLLERS)


@pytest.mark.parametrize("name", CONTROLLER_NAMES, ids=CONTROLLER_NAMES)
def test_controller_converges_from_a_perturbed_start(controller_run, name) -> None:
    """Started OFFSET off the reference at rest, the position error over the last second of
    the 12 s run stays below SETTLED (5 %) of its value at t = 0, which must be at least
    MIN_START_ERROR (5 mm). Measured (max over the last second / start): adaptive 5.0e-4,
    computed_torque 0.025, operational_space 8e-15, pd_gravity 2.1e-4, robust 2.3e-4."""
    run = controller_run(name)
    e = position_error(run)
    assert e[0] > MIN_START_ERROR
    settled = e[run.t >= run.t[-1] - 1.0].max()
    assert settled < SETTLED * e[0], f"{name}: {settled / e[0]:.3g} of the start error"


@pytest.mark.parametrize("name", CONTROLLER_NAMES, ids=CONTROLLER_NAMES)
def test_controller_run_is_finite(controller_run, name) -> None:
    """Every array of the result (state, torque, poses, references, limits, counts, logs) is
    finite: no NaN, no inf."""
    for key, value in arrays(controller_run(name)).items():
        assert np.isfinite(value).all(), f"{name}: {key} is not finite"


@pytest.mark.parametrize("name", CONTROLLER_NAMES, ids=CONTROLLER_NAMES)
def test_controller_run_is_deterministic(controller_run, name) -> None:
    """Two runs with fresh controllers give bit-identical arrays (np.array_equal, no
    tolerance), the same log keys and the same gains."""
    first, second = controller_run(name, 0), controller_run(name, 1)
    a, b = arrays(first), arrays(second)
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), f"{name}: {key} differs between two runs"
    assert first.gains == second.gains


@pytest.mark.parametrize("name", CONTROLLER_NAMES, ids=CONTROLLER_NAMES)
def test_controller_logs_the_keys_it_declares(model, controller_run, name) -> None:
    """``set(run.logs) == set(log_keys)`` (no key twice), one row per step each, and the
    columns per step in total (a 1-D log counts 1) equal ``log_columns(nv)`` exactly."""
    cls, run = CONTROLLERS[name], controller_run(name)
    assert len(set(cls.log_keys)) == len(cls.log_keys)
    assert set(run.logs) == set(cls.log_keys)
    columns = 0
    for key, value in run.logs.items():
        value = np.asarray(value)
        assert value.ndim >= 1 and value.shape[0] == len(run.t), f"{key}: {value.shape}"
        columns += int(np.prod(value.shape[1:], dtype=int))
    assert columns == cls.log_columns(model.model.nv)


@pytest.mark.parametrize("name", CONTROLLER_NAMES, ids=CONTROLLER_NAMES)
def test_the_registry_maps_the_name_to_its_class(model, name) -> None:
    """``CONTROLLERS[name].name == name``, ``controller_class(name)`` is that very class, its
    reference kind is "joint" exactly for the JointSpaceController subclasses (else "pose"),
    it has a title, and it builds from the model alone (default gains)."""
    cls = CONTROLLERS[name]
    assert cls.name == name
    assert controller_class(name) is cls
    assert cls.reference_kind == ("joint" if issubclass(cls, JointSpaceController) else "pose")
    assert isinstance(cls.title, str) and cls.title.strip()
    assert isinstance(cls(model), cls)


def test_an_unknown_controller_is_refused_with_every_name() -> None:
    """InputError, on one line, naming every registered controller."""
    with pytest.raises(InputError) as info:
        controller_class("no_such_controller")
    message = str(info.value)
    assert "\n" not in message
    missing = [name for name in CONTROLLERS if name not in message]
    assert not missing, f"{message!r} does not list {missing}"


@pytest.mark.parametrize("name", CONTROLLER_NAMES, ids=CONTROLLER_NAMES)
def test_controller_metrics_are_finite_and_its_report_has_no_nan(controller_run, name) -> None:
    """``cls.metrics(run)`` is a dict of finite real numbers (booleans refused). ``cls.report``
    on the run's study entry (``scara.study.control_metrics`` plus its gains and controller
    name), with a summary holding every controller's entry (so that comparisons between
    controllers run too), is a list of strings with no standalone "nan" or "inf"."""
    cls = CONTROLLERS[name]
    metrics = cls.metrics(controller_run(name))
    assert isinstance(metrics, dict)
    for key, value in metrics.items():
        assert isinstance(value, numbers.Real) and not isinstance(value, bool), (key, value)
        assert math.isfinite(value), (key, value)

    def entry(n: str) -> dict:
        run = controller_run(n)
        return {**control_metrics(run, CONTROLLERS[n]), "gains": run.gains, "controller": n}

    summary = {"control": {n: entry(n) for n in CONTROLLER_NAMES}}
    from scara.views.controllers import view_of

    lines = view_of(cls).report({name: summary["control"][name]}, summary)
    assert isinstance(lines, list) and lines
    for line in lines:
        assert isinstance(line, str), line
        assert not NOT_A_NUMBER.search(line), line


# ------------------------------------------------------------------------------------------
# CLIK schemes
# ------------------------------------------------------------------------------------------


def test_the_registry_holds_the_package_schemes() -> None:
    assert {"inverse", "transpose", "pseudoinverse", "second_order"} <= set(clik.SCHEMES)


@pytest.mark.parametrize("scheme", SCHEME_NAMES, ids=SCHEME_NAMES)
def test_scheme_converges_from_a_perturbed_q0(clik_run, scheme) -> None:
    """From q0 OFFSET off the inverse kinematics of the start, the tracked position error
    (``position_error()``: y, z only for the pseudoinverse scheme, which relaxes x) and the
    heading error at the end of the 12 s path are below SETTLED (5 %) of their start; the
    start is at least MIN_START_ERROR off. Default gains except CLIK_GAINS. Measured (end /
    start, position and heading): inverse 1.7e-5 and 1.5e-5, pseudoinverse 1.0e-3 and 5.8e-4,
    second_order 0.018 and 0.018, transpose (K = 200) 0.013 and 1.6e-3."""
    res = clik_run(scheme)
    assert 3 in res.tracked  # every scheme tracks the heading
    ep = res.position_error()
    eo = np.abs(res.error()[:, 3])
    assert ep[0] > MIN_START_ERROR
    assert ep[-1] < SETTLED * ep[0], f"{scheme}: position {ep[-1] / ep[0]:.3g} of its start"
    assert eo[-1] < SETTLED * eo[0], f"{scheme}: heading {eo[-1] / eo[0]:.3g} of its start"


@pytest.mark.parametrize("scheme", SCHEME_NAMES, ids=SCHEME_NAMES)
def test_scheme_run_is_finite(clik_run, scheme) -> None:
    """Every array of the ClikResult (t, q, dq, ddq, x, x_ref, both manipulabilities) is
    finite."""
    for key, value in arrays(clik_run(scheme)).items():
        assert np.isfinite(value).all(), f"{scheme}: {key} is not finite"


@pytest.mark.parametrize("scheme", SCHEME_NAMES, ids=SCHEME_NAMES)
def test_scheme_run_is_deterministic(clik_run, scheme) -> None:
    """Two runs give bit-identical arrays (np.array_equal), the same gains and tracked set."""
    first, second = clik_run(scheme, 0), clik_run(scheme, 1)
    a, b = arrays(first), arrays(second)
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), f"{scheme}: {key} differs between two runs"
    assert (first.gains, first.tracked) == (second.gains, second.tracked)


@pytest.mark.parametrize("scheme", SCHEME_NAMES, ids=SCHEME_NAMES)
def test_the_registry_maps_the_scheme_name_to_its_class(clik_run, scheme) -> None:
    """``SCHEMES[name].name == name``, and a run reports that name and the class's tracked
    components."""
    cls = clik.SCHEMES[scheme]
    assert cls.name == scheme
    res = clik_run(scheme)
    assert res.scheme == scheme
    assert res.tracked == cls.tracked


def test_an_unknown_scheme_is_refused_with_every_name(model, clik_path) -> None:
    """InputError, on one line, naming every registered scheme."""
    with pytest.raises(InputError) as info:
        clik.solve(model, clik_path, "no_such_scheme")
    message = str(info.value)
    assert "\n" not in message
    missing = [name for name in clik.SCHEMES if name not in message]
    assert not missing, f"{message!r} does not list {missing}"


# --- every compiled law meets its formula ------------------------------------------------------


def _compiled_laws(module) -> list[str]:
    """Names of the Numba-compiled functions defined in ``module`` (not imported into it)."""
    from numba.core.registry import CPUDispatcher

    return sorted(
        name
        for name, obj in vars(module).items()
        if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == module.__name__
    )


@pytest.mark.parametrize("name", sorted(CONTROLLERS), ids=sorted(CONTROLLERS))
def test_each_compiled_law_is_checked_against_its_formula(name) -> None:
    """A controller's module that compiles its law (Numba) has each compiled function called
    in tests/test_control_laws.py, where it meets the formula written independently."""
    import importlib
    from pathlib import Path

    module = importlib.import_module(CONTROLLERS[name].__module__)
    laws = _compiled_laws(module)
    assert laws, f"{module.__name__} compiles no law: say so here if that is intended"
    text = (Path(__file__).parent / "test_control_laws.py").read_text()
    unchecked = [f for f in laws if not re.search(rf"\b{f}\(", text)]
    assert unchecked == [], f"{module.__name__}: no formula test calls {unchecked}"


def test_the_run_files_list_of_package_logs_is_the_registrys() -> None:
    """scara.runfile reads the package's logs as never NaN; its list is the registry's."""
    from scara.control import CONTROLLERS
    from scara.runfile import PACKAGE_LOGS

    keys = {f"log_{k}" for cls in CONTROLLERS.values() for k in cls.log_keys}
    assert keys == PACKAGE_LOGS
