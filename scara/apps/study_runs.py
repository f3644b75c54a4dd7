"""The study's independent runs, spread over worker processes.

The CLIK schemes are independent of each other, and so are the controller runs once the
joint reference exists; each is a deterministic function of the scenario, so running them
in parallel changes no result. Each worker receives a small picklable description of
its run (:class:`ClikTask`, :class:`ControlTask`: the URDF path, the trajectory file, the
run's entry, the joint reference's run file), builds the robots from the files once per
process, and sends back the result object. The fork start method is used where available,
after a warm-up that loads the compiled laws once.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import importlib
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scara.apps.study_config import RunSpec
from scara.core.errors import ControllerError, ScaraError
from scara.motion import clik
from scara.motion.trajectory import load as load_trajectory

_WARM = False  # the kernels are loaded in this process (see warm_up)
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


@dataclass(frozen=True)
class ClikTask:
    """One CLIK run, as a worker receives it: the files and the scheme's gains."""

    urdf: str | None  # None: the reference SCARA
    trajectory: Any  # the study's path as read once (a ScenarioFile), or its file's name
    dt: float
    scheme: str
    gains: dict[str, Any]

    def __call__(self) -> clik.ClikResult:
        model = _robot(self.urdf, 0.0)
        return clik.solve(model, _trajectory(self.trajectory), self.scheme, dt=self.dt,
                          **self.gains)  # fmt: skip


@dataclass(frozen=True)
class ControlTask:
    """One controller run, as a worker receives it: the files (URDF, path, and the joint
    reference's run file for a joint-space controller) and the run's entry."""

    urdf: str | None
    trajectory: Any  # the study's path as read once (a ScenarioFile), or its file's name
    dt: float
    run: RunSpec
    reference_file: str | None = None  # a ClikResult .npz (joint-space controllers)
    progress: bool = False  # the run's own bar (in the foreground)

    def plant(self) -> Any:
        """The run's plant: its URDF with its payload (built once per process)."""
        return _robot(self.urdf, self.run.payload)

    def parts(self, plant=None) -> tuple[Any, Any, object]:
        """(plant, controller, reference) of the run: the plant of the run's URDF and payload
        unless one is given (a campaign's perturbed plant), the controller built on the
        model with the run's gains, its reference (the CLIK result or the path)."""
        run = self.run
        cls = run.controller_class()
        plant = self.plant() if plant is None else plant
        # each run builds its controller on a copy of the model: a controller that changes
        # its model (a plug-in's payload, a mass) cannot reach the next run of the process
        ctrl = cls(_robot(self.urdf, 0.0).copy(), **run.gains)
        ctrl.expect_sensors(run.sensor_options())  # its gains' checks see the delay
        if cls.reference_kind == "joint":
            if self.reference_file is None:
                raise ScaraError(f"run {run.name!r}: a joint-space controller needs a reference")
            return plant, ctrl, _reference(self.reference_file)
        return plant, ctrl, _trajectory(self.trajectory)

    def run_on(self, plant=None, q0_offset=None, noise_seed: int | None = None) -> Any:
        """The run (a SimResult) on its plant, or on ``plant``; ``q0_offset`` [rad or m] is
        added to its initial position and ``noise_seed`` replaces its sensors' seed (a
        campaign's sample; a run without sensors ignores it)."""

        from scara.motion.simulation import simulate

        run = self.run
        plant, ctrl, ref = self.parts(plant)
        dist = None if run.disturbance is None else np.array(run.disturbance)
        sensors = run.sensor_options()
        if noise_seed is not None and sensors.active:
            sensors = dataclasses.replace(sensors, seed=int(noise_seed))
        return simulate(plant, ctrl, ref, dt=self.dt * run.substeps, substeps=run.substeps,
                        progress=self.progress, name=run.name, disturbance=dist,
                        plant_options=run.plant_options(), sensors=sensors,
                        q0_offset=q0_offset)  # fmt: skip

    def __call__(self) -> Any:
        return self.run_on()


@functools.lru_cache(maxsize=8)
def _robot(urdf: str | None, payload: float):
    """The Robot of ``urdf`` with ``payload``, built once per process (and per study)."""
    from scara.model.robot import load_robot

    return load_robot(urdf, payload=payload)


def _trajectory(path: Any):
    """The task's Trajectory: of the scenario it carries (built from its table at most once
    per process, the file not read again), or of the file it names (read once per process)."""
    return _trajectory_file(path) if isinstance(path, str) else path.trajectory


@functools.lru_cache(maxsize=4)
def _trajectory_file(path: str):
    return load_trajectory(path)


@functools.lru_cache(maxsize=8)
def _reference(path: str) -> clik.ClikResult:
    return clik.ClikResult.load(path)


def _clear_caches() -> None:
    for cached in (_robot, _trajectory_file, _reference):
        cached.cache_clear()


def warm_up(tasks: dict[str, Callable[[], Any]]) -> None:
    """Load the compiled laws and kernels here, before forking: the workers inherit them
    instead of each loading Numba's cache (a few tenths of a second per process). Runs each
    task's scheme or controller for two or three steps."""
    global _WARM
    seen: set[object] = set()
    for task in tasks.values():
        if isinstance(task, ClikTask) and task.scheme not in seen:
            seen.add(task.scheme)
            traj = _trajectory(task.trajectory)
            clik.solve(_robot(task.urdf, 0.0), traj, task.scheme, dt=task.dt,
                       duration=3 * task.dt, **task.gains)  # fmt: skip
        elif isinstance(task, ControlTask) and task.run.controller not in seen:
            from scara.motion.simulation import simulate

            seen.add(task.run.controller)
            if task.run.reference is not None and task.reference_file is None:
                continue
            simulate(*task.parts(), dt=task.dt, duration=2 * task.dt, progress=False)
    _WARM = True


def default_jobs() -> int:
    """Worker processes: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)


def run_all(
    tasks: dict[str, Callable[[], Any]], jobs: int, progress: bool = False, desc: str = "runs"
) -> dict[str, Any]:
    """Run ``{name: task}`` (picklable callables without arguments, such as
    :class:`ClikTask` and :class:`ControlTask`) on ``jobs`` processes (in this process for 1).

    ``progress``: a tqdm bar on stderr across the runs (``desc``), and, in this process, the
    run's own bar within a controller run; neither when stderr is not a terminal
    (:func:`scara.core.progress.bar`).

    An error in a run is raised here with the run's name in front of its message (same
    exception class); the other runs are cancelled and the workers stopped. Workers ignore
    SIGINT (the parent handles it and stops them) and die with their parent.
    """
    from scara.core.progress import bar as progress_bar
    from scara.core.progress import on_terminal

    # off a terminal, the study's line per stage says it all (no bar frames in a log)
    bar = progress_bar(len(tasks), desc, "run", progress, leave=False, mininterval=0.5)
    try:
        isolated = {n: t for n, t in tasks.items() if is_plugin(t)}
        tasks = {n: t for n, t in tasks.items() if n not in isolated}
        results = {}
        for name, task in isolated.items():
            if bar is not None:
                bar.set_postfix_str(name)
            results[name] = run_isolated(name, task)
            if bar is not None:
                bar.update(1)
        if jobs <= 1 or len(tasks) <= 1:
            for name, task in tasks.items():
                if bar is not None:
                    bar.set_postfix_str(name)
                    if isinstance(task, ControlTask) and on_terminal():
                        task = dataclasses.replace(task, progress=True)
                try:
                    results[name] = task()
                except Exception as exc:
                    raise _named(name, exc) from exc
                if bar is not None:
                    bar.update(1)
            return results
        return {**results, **_run_pool(tasks, jobs, bar)}
    finally:
        if bar is not None:
            bar.close()
        _clear_caches()


def _run_pool(tasks: dict[str, Callable[[], Any]], jobs: int, bar: Any = None) -> dict[str, Any]:
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    if ctx.get_start_method() == "fork" and not _WARM:
        warm_up(tasks)
    pool = ProcessPoolExecutor(
        min(jobs, len(tasks)),
        mp_context=ctx,
        initializer=_worker_init,
        initargs=(os.getpid(),),
    )
    ok = False
    try:
        futures = {pool.submit(_call, task): name for name, task in tasks.items()}
        done = {}
        for future in as_completed(futures):  # the first error stops everything at once
            name = futures[future]
            try:
                done[name] = future.result()
            except BrokenProcessPool:
                raise ScaraError(
                    f"run {name!r}: a worker process ended without a result (killed by the "
                    "system, for example for lack of memory, or crashed)"
                ) from None
            except Exception as exc:
                raise _named(name, exc) from exc
            if bar is not None:
                bar.set_postfix_str(name)
                bar.update(1)
        ok = True
        return {name: done[name] for name in tasks}
    finally:
        _stop(pool, ok)


def is_plugin(task: object) -> bool:
    """Whether ``task`` runs a controller from outside the package (``"module:Class"``)."""
    return isinstance(task, ControlTask) and ":" in task.run.controller


def run_isolated(name: str, task: Callable[[], Any]) -> Any:
    """Run ``task`` in a process of its own, in a process group of its own, and return its
    result: what a plug-in controller does to its process cannot reach the study.

    A process that ends without a result (``os._exit``, a signal, a crash) is a one-line
    :class:`~scara.errors.ControllerError` naming the run; the group (the run's process and
    any process a plug-in started) is killed when the run ends, whatever its outcome.
    """
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    receive, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_isolated_main, args=(task, send, os.getpid()), daemon=True)
    proc.start()
    send.close()
    try:
        try:
            status, value = receive.recv()
        except EOFError:
            proc.join(5.0)
            raise ControllerError(
                f"run {name!r}: the run's process ended without a result ({_ended(proc)}); "
                "a controller must return from torque(), not end its process"
            ) from None
    finally:
        receive.close()
        _end_group(proc)
    if status == "error":
        raise _named(name, value) from None
    return value


def _isolated_main(task: Callable[[], Any], send: Any, parent: int) -> None:
    """The body of :func:`run_isolated`'s process: a group of its own, SIGINT left to the
    parent, dead with it; the task's result or its exception sent back."""
    os.setpgid(0, 0)
    _worker_init(parent)
    try:
        message: tuple[str, Any] = ("ok", _call(task))
    except Exception as exc:
        message = ("error", exc)
    try:
        send.send(message)
    except Exception as exc:  # a result that does not pickle
        send.send(("error", ScaraError(f"{type(exc).__name__}: {exc}")))
    send.close()


def _ended(proc: Any) -> str:
    """How a process ended, in words: its exit status or its signal."""
    code = proc.exitcode
    if code is None:
        return "it closed its result pipe and went on"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


def _end_group(proc: Any) -> None:
    """Kill ``proc``'s process group (it leads it) and reap ``proc``."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.join(5.0)


class _Carried(Exception):
    """A worker's exception that pickle could not rebuild (its ``__init__`` takes other
    arguments than its message): carried as class name, message and attributes."""

    def rebuild(self) -> Exception:
        module, qualname, message, state = self.args
        try:
            cls = getattr(importlib.import_module(module), qualname)
            exc = cls.__new__(cls)
            exc.args = (message,)
            exc.__dict__.update(state)
            return exc
        except Exception:  # pragma: no cover - the class is gone
            return ScaraError(f"{qualname}: {message}")


def _call(task: Callable[[], Any]) -> Any:
    """Run one task in a worker; an exception goes back to the parent intact."""
    try:
        return task()
    except Exception as exc:
        try:
            pickle.loads(pickle.dumps(exc))
        except Exception:
            state = {k: v for k, v in getattr(exc, "__dict__", {}).items() if _picklable(v)}
            raise _Carried(type(exc).__module__, type(exc).__qualname__, str(exc), state) from None
        raise


def _picklable(value: object) -> bool:
    try:
        pickle.dumps(value)
    except Exception:
        return False
    return True


def _named(name: str, exc: Exception) -> Exception:
    """``exc`` with ``run '<name>': `` in front of its message, of the same class if possible."""
    if isinstance(exc, _Carried):
        exc = exc.rebuild()
    prefix = f"run {name!r}"
    text = str(exc)
    if prefix in text or isinstance(exc, OSError):
        return exc
    try:
        new = type(exc).__new__(type(exc))  # no __init__: subclasses take other arguments
        new.args = (f"{prefix}: {text}",)
        new.__dict__.update(getattr(exc, "__dict__", {}))
        if str(new) == f"{prefix}: {text}":
            return new
    except Exception:  # pragma: no cover - an exception class that cannot be copied
        pass
    return ScaraError(f"{prefix}: {type(exc).__name__}: {text}")


def _stop(pool: ProcessPoolExecutor, ok: bool) -> None:
    """Shut the pool down; after an error or an interrupt, cancel and terminate the workers."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    if ok:
        pool.shutdown(wait=True)
        return
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + 2.0
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(1.0)


def _worker_init(parent: int) -> None:
    """Pool initializer: die with the parent, leave SIGINT to it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
    _die_with_parent(parent)


def _die_with_parent(parent: int) -> None:
    """SIGKILL this process when its parent dies (Linux prctl), and a watchdog thread as well
    (portable; tests switch prctl off with ``SCARA_TEST_NO_PDEATHSIG=1`` to check it alone)."""
    if sys.platform.startswith("linux") and not os.environ.get("SCARA_TEST_NO_PDEATHSIG"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, ctypes.c_ulong(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(1)


def clik_tasks(cfg) -> dict[str, ClikTask]:
    """The study's CLIK runs: one per scheme of :data:`scara.clik.SCHEMES`, and the variants
    of :data:`scara.study_config.CLIK_VARIANTS` (a scheme with other gains)."""
    from scara.apps.study_config import CLIK_VARIANTS

    urdf = None if cfg.urdf is None else str(cfg.urdf)
    return {
        name: ClikTask(
            urdf, cfg.path_task(), cfg.dt, CLIK_VARIANTS.get(name, name), dict(gains)
        )  # fmt: skip
        for name, gains in cfg.clik.items()
    }


def control_tasks(cfg, sweep: bool, clik_dir: Path | None = None) -> dict[str, ControlTask]:
    """The study's controller runs (with ``sweep`` also its sweeps'), their joint references
    read from ``clik_dir/<scheme>.npz`` (the CLIK stage's run files)."""
    urdf = None if cfg.urdf is None else str(cfg.urdf)
    traj = cfg.path_task()  # read once, with the study file: handed on, not read again
    tasks = {}
    for run in cfg.all_runs(sweep):
        ref = None
        if run.reference is not None and clik_dir is not None:
            ref = str(clik_dir / f"{run.reference}.npz")
        tasks[run.name] = ControlTask(urdf, traj, cfg.dt, run, ref)
    return tasks
