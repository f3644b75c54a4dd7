"""The compiled closed loop (scara.motion.loop): the same numbers as the law stepped from
Python, errors named as before, no allocation in the loop, signals let through."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import tracemalloc

import numpy as np
import pytest
from numba import njit
from scara.control import CONTROLLERS
from scara.control.base import CompiledLaw, JointSpaceController, compiled_law
from scara.errors import ControllerError, SimulationError
from scara.plant import PlantOptions
from scara.sensors import SensorOptions

import scara
from scara import clik, simulation

KW = {"dt": 1e-3, "duration": 1.5, "substeps": 2}
SENSORS = SensorOptions(counts=4096, noise_std=1e-5, seed=3, velocity_cutoff=200.0, delay=1)
PLANT = PlantOptions(torque_rate_limit=20000.0)


@pytest.fixture(scope="module")
def setting():
    model, plant = scara.load_robot(), scara.load_robot(payload=3.0)
    traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    ref = clik.solve(model, traj, "second_order", dt=1e-3, duration=KW["duration"])
    return model, plant, traj, ref


def stepped(cls):
    """``cls`` with a Python ``torque`` (the law stepped from Python, one call per step)."""

    class Stepped(cls):
        def torque(self, k, q, dq):
            return super().torque(k, q, dq)

    return Stepped


def arrays(run):
    out = {k: getattr(run, k) for k in ("q", "dq", "ddq", "tau", "tau_cmd", "x", "q_meas")}
    out.update({f"log_{k}": v for k, v in run.logs.items()})
    return out


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_each_compiled_law_equals_the_same_law_stepped_from_python(setting, name) -> None:
    """Plant with a payload, a torque rate limit, two RK4 substeps, sensors with counts,
    noise, a filtered velocity and a delay: every logged array to 1e-12 relative."""
    model, plant, traj, ref = setting
    cls = CONTROLLERS[name]
    reference = traj if cls.reference_kind == "pose" else ref
    runs = []
    for c in (cls, stepped(cls)):
        ctrl = c(model)
        runs.append(simulation.simulate(plant, ctrl, reference, plant_options=PLANT,
                                        sensors=SENSORS, **KW))  # fmt: skip
    ctrl = cls(model)
    ctrl.prepare(reference, np.arange(10) * 1e-3)
    assert compiled_law(ctrl) is not None and compiled_law(stepped(cls)(model)) is None
    a, b = arrays(runs[0]), arrays(runs[1])
    assert a.keys() == b.keys()
    for key in a:
        scale = max(1.0, float(np.max(np.abs(b[key]))))
        assert np.max(np.abs(a[key] - b[key])) <= 1e-12 * scale, key


# --- a compiled law of the user's ------------------------------------------------------------


@njit
def pd_law(k, q, dq, tau, ctx):
    """A joint PD with a constant feed-forward: the documented signature."""
    R, kp, kd, ff = ctx
    n = q.size
    for i in range(n):
        tau[i] = kp[i] * (R[k, i] - q[i]) + kd[i] * (R[k, n + i] - dq[i]) + ff[i]
    return 0


class CompiledPD(CompiledLaw, JointSpaceController):
    name = "compiled_pd"
    law = staticmethod(pd_law)

    def _after_prepare(self):
        kp, kd = np.array([2000, 2000, 2000, 200.0]), np.array([200, 200, 200, 20.0])
        ff = scara.dynamics.gravity(self.model, self.q_d[0])
        self._ctx = (np.hstack([self.q_d, self.dq_d]), kp, kd, ff)


def test_a_plugin_numba_law_runs_compiled_and_equals_itself_stepped(setting) -> None:
    model, plant, _, ref = setting
    ctrl = CompiledPD(model)
    a = simulation.simulate(plant, ctrl, ref, **KW)
    assert compiled_law(ctrl) is not None
    b = simulation.simulate(plant, stepped(CompiledPD)(model), ref, **KW)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
    assert a.metrics()["max_position_error_m"] < 0.05  # it tracks


@njit
def nan_law(k, q, dq, tau, ctx):
    for i in range(tau.size):
        tau[i] = np.nan if k >= ctx[0] else 0.0
    return 0


@njit
def failing_law(k, q, dq, tau, ctx):
    for i in range(tau.size):
        tau[i] = 0.0
    return 7 if k == ctx[0] else 0


class Nan(CompiledLaw, JointSpaceController):
    name = "nan"
    law = staticmethod(nan_law)

    def _after_prepare(self):
        self._ctx = (25,)


class Failing(Nan):
    name = "failing"
    law = staticmethod(failing_law)


def test_a_nan_torque_inside_the_compiled_loop_is_one_line_naming_time_and_state(setting):
    model, plant, _, ref = setting
    with pytest.raises(SimulationError) as info:
        simulation.simulate(plant, Nan(model), ref, name="n", **KW)
    message = str(info.value)
    assert "\n" not in message and message.startswith("run 'n': t = 0.025 s: nan returned")
    assert "state q = [" in message


def test_a_law_error_code_inside_the_compiled_loop_is_one_line(setting):
    model, plant, _, ref = setting
    with pytest.raises(ControllerError) as info:
        simulation.simulate(plant, Failing(model), ref, **KW)
    message = str(info.value)
    assert "\n" not in message and "error code 7 at step 25" in message


def test_a_divergence_inside_the_compiled_loop_is_the_runs_simulation_error(setting, monkeypatch):
    model, plant, _, ref = setting
    monkeypatch.setattr(simulation, "ENERGY_FACTOR", 1e-9)
    with pytest.raises(SimulationError, match=r"^run 'r': t = 0\.010 s: kinetic energy .* exceeds"):
        simulation.simulate(plant, CONTROLLERS["robust"](model), ref, name="r", **KW)


def test_the_compiled_loop_allocates_nothing_between_two_chunks(setting, monkeypatch) -> None:
    """tracemalloc around each call of the compiled loop (chunks of 2000 steps here, so
    that the 8-s run makes four): the traced memory after a call exceeds the memory before
    it by less than 1 KB, the call's own return value (a tuple of three ints) and Numba's
    dispatch, the same for every chunk: nothing grows with the steps."""
    model, plant, _, _ = setting
    monkeypatch.setattr(simulation, "CHUNK", 2000)
    traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    ref = clik.solve(model, traj, "second_order", dt=1e-3, duration=8.0)
    growth, calls = [], []
    real = simulation.compiled_run

    def compiled_run(*args):
        run = real(*args)

        def traced(*args):
            before = tracemalloc.get_traced_memory()[0]
            out = run(*args)
            growth.append(tracemalloc.get_traced_memory()[0] - before)
            calls.append(args[3] - args[2])
            return out

        return traced

    monkeypatch.setattr(simulation, "compiled_run", compiled_run)
    simulation.simulate(plant, CONTROLLERS["robust"](model), ref, duration=1.0)  # warm-up
    tracemalloc.start()
    try:
        growth.clear()
        simulation.simulate(plant, CONTROLLERS["robust"](model), ref, duration=8.0)
    finally:
        tracemalloc.stop()
    assert len(growth) >= 4 and max(calls) == simulation.CHUNK
    assert max(growth) < 1024, growth  # under half a byte per step


_NRT_COUNT = """
import json
import scara
from numba.core.runtime import rtsys
from scara import clik, simulation
from scara.control import CONTROLLERS
model = scara.load_robot(payload=3.0)
traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
ref = clik.solve(model, traj, "second_order", dt=1e-3, duration=6.0)
calls = []
real = simulation.compiled_run
def compiled_run(*args):
    run = real(*args)
    def counted(*a):
        before = rtsys.get_allocation_stats().alloc
        out = run(*a)
        calls.append((a[3] - a[2], rtsys.get_allocation_stats().alloc - before))
        return out
    return counted
simulation.compiled_run = compiled_run
out = {}
for name in CONTROLLERS:
    reference = traj if name == "operational_space" else ref
    simulation.simulate(model, CONTROLLERS[name](model), reference, duration=1.0, progress=False)
    calls.clear()
    simulation.simulate(model, CONTROLLERS[name](model), reference, duration=6.0, progress=False)
    out[name] = calls[:]
print(json.dumps(out))
"""


@pytest.mark.slow
def test_the_compiled_loop_allocates_nothing_per_step() -> None:
    """Numba's own allocations (``NUMBA_NRT_STATS``, which tracemalloc does not see) over each
    call of the compiled loop, for every built-in controller: a 6-s run makes a call of
    5,000 steps and one of 1,001, and both allocate the same number of blocks (the
    arguments' unboxing, once per call), so no step allocates. Before the laws kept their
    temporaries in their workspaces, the operational-space law allocated 7 blocks a step and
    the adaptive one 1."""
    env = {**os.environ, "NUMBA_NRT_STATS": "1"}
    done = subprocess.run([sys.executable, "-c", _NRT_COUNT], capture_output=True, text=True,
                          env=env, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    counts = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(counts) >= {"robust", "adaptive", "operational_space", "computed_torque"}
    for name, calls in counts.items():
        steps = sorted({n for n, _ in calls})
        assert steps == [1001, simulation.CHUNK], (name, calls)
        assert len({blocks for _, blocks in calls}) == 1, (name, calls)


@pytest.mark.slow
def test_ctrl_c_stops_a_long_compiled_run_within_a_second(tmp_path) -> None:
    script = tmp_path / "long.py"
    script.write_text(
        textwrap.dedent(
            """
            import sys, scara
            from scara import clik, simulation
            from scara.control import RobustController
            model = scara.load_robot()
            traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
            ref = clik.solve(model, traj, "second_order", duration=1.0)
            simulation.simulate(model, RobustController(model), ref, duration=1.0)
            print("ready", flush=True)
            try:
                simulation.simulate(model, RobustController(model), ref, duration=3000.0)
                print("finished", flush=True)
            except KeyboardInterrupt:
                print("stopped", flush=True)
            """
        )
    )
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=os.environ.copy())  # fmt: skip
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(1.0)  # inside the long run
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        line = proc.stdout.readline().strip()  # the run's KeyboardInterrupt, caught
        elapsed = time.monotonic() - sent
    finally:
        proc.kill()
        proc.wait()
    assert line == "stopped"
    assert elapsed < 1.0, f"{elapsed:.2f} s from SIGINT to the run's end"
