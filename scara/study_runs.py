"""The study's independent runs, spread over worker processes.

The CLIK schemes are independent of each other, and so are the controller runs once the
joint reference exists; each is a deterministic function of the scenario, so running them
in parallel changes no result. Workers load the robot and the path themselves (fork start
method where available) and send back the result objects.
"""

from __future__ import annotations

import ctypes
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
from typing import Any

from scara import clik
from scara.control import (
    AdaptiveController,
    Controller,
    OperationalSpaceController,
    RobustController,
)
from scara.errors import ScaraError
from scara.robot import load_robot
from scara.simulation import simulate
from scara.trajectory import load as load_trajectory

_CTX: dict[str, Any] = {}
_WARM = False  # the kernels are loaded in this process (see _warm_up)
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _init(path_file: str, payload: float, dt: float, ref: clik.ClikResult | None) -> None:
    _CTX.update(
        model=load_robot(),
        plant=load_robot(payload=payload),
        traj=load_trajectory(path_file),
        dt=dt,
        ref=ref,
    )


def _clik(scheme: str, gains: dict[str, Any]) -> clik.ClikResult:
    return clik.solve(_CTX["model"], _CTX["traj"], scheme, dt=_CTX["dt"], **gains)


def _control(name: str, kind: str, kwargs: dict[str, Any]):
    model = _CTX["model"]
    ctrl: Controller
    if kind == "robust":
        ctrl, ref = RobustController(model, **kwargs), _CTX["ref"]
    elif kind == "adaptive":
        ctrl, ref = AdaptiveController(model, **kwargs), _CTX["ref"]
    else:
        ctrl, ref = OperationalSpaceController(model, **kwargs), _CTX["traj"]
    return simulate(_CTX["plant"], ctrl, ref, dt=_CTX["dt"], progress=False, name=name)


def _warm_up(path_file: str, payload: float, dt: float, ref: clik.ClikResult | None) -> None:
    """Load the compiled laws and kernels here, before forking: the workers inherit
    them instead of each loading Numba's cache (a few tenths of a second per process)."""
    global _WARM
    model, plant, traj = load_robot(), load_robot(payload=payload), load_trajectory(path_file)
    for scheme in clik.SCHEMES:
        short = clik.solve(model, traj, scheme, dt=dt, duration=3 * dt)
    runs: list[tuple[Controller, object]] = [
        (RobustController(model), short),
        (AdaptiveController(model), short),
        (OperationalSpaceController(model), traj),
    ]
    for ctrl, reference in runs:
        simulate(plant, ctrl, reference, dt=dt, duration=2 * dt, progress=False)
    _WARM = True


def default_jobs() -> int:
    """Worker processes: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)


def run_all(
    tasks: dict[str, tuple[Callable, tuple]],
    init_args: tuple,
    jobs: int,
) -> dict[str, Any]:
    """Run ``{name: (function, args)}`` on ``jobs`` processes (in this process for 1).

    An error in a run is raised here with the run's name in front of its message (same
    exception class); the other runs are cancelled and the workers stopped. Workers ignore
    SIGINT (the parent handles it and stops them) and die with their parent.
    """
    if jobs <= 1 or len(tasks) <= 1:
        _init(*init_args)
        try:
            results = {}
            for name, (fn, args) in tasks.items():
                try:
                    results[name] = fn(*args)
                except Exception as exc:
                    raise _named(name, exc) from exc
            return results
        finally:
            _CTX.clear()
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    if ctx.get_start_method() == "fork" and not _WARM:
        _warm_up(*init_args)
    pool = ProcessPoolExecutor(
        min(jobs, len(tasks)),
        mp_context=ctx,
        initializer=_worker_init,
        initargs=(os.getpid(), *init_args),
    )
    ok = False
    try:
        futures = {pool.submit(_call, fn, args): name for name, (fn, args) in tasks.items()}
        done = {}
        for future in as_completed(futures):  # the first error stops everything at once
            name = futures[future]
            try:
                done[name] = future.result()
            except BrokenProcessPool:
                raise ScaraError(
                    f"run {name!r}: a worker process died (killed by the system, for example "
                    "for lack of memory, or crashed); try again with --jobs 1"
                ) from None
            except Exception as exc:
                raise _named(name, exc) from exc
        ok = True
        return {name: done[name] for name in tasks}
    finally:
        _stop(pool, ok)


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


def _call(fn: Callable, args: tuple) -> Any:
    """Run one task in a worker; an exception goes back to the parent intact."""
    try:
        return fn(*args)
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


def _worker_init(parent: int, *init_args: Any) -> None:
    """Pool initializer: die with the parent, leave SIGINT to it, then load the robot."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
    _die_with_parent(parent)
    _init(*init_args)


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


def clik_tasks(cfg) -> dict[str, tuple[Callable, tuple]]:
    return {s: (_clik, (s, cfg.clik[s])) for s in clik.SCHEMES}


def control_tasks(cfg, sweep: bool) -> dict[str, tuple[Callable, tuple]]:
    """The study's controller runs, and with ``sweep`` the extra runs of the P sweep."""
    rb = {k: cfg.robust[k] for k in ("kp", "kd", "rho", "p")}
    tasks: dict[str, tuple[Callable, tuple]] = {}
    for eps in cfg.robust["eps"]:
        tasks[f"robust_eps_{eps:g}"] = (
            _control,
            (f"robust_eps_{eps:g}", "robust", {**rb, "eps": eps}),
        )
    tasks["adaptive"] = (_control, ("adaptive", "adaptive", dict(cfg.adaptive)))
    osc = cfg.operational_space
    for name, ki in (("operational_space_integral", osc["ki"]), ("operational_space_plain", 0.0)):
        tasks[name] = (
            _control,
            (name, "operational_space", {"kp": osc["kp"], "kd": osc["kd"], "ki": ki}),
        )
    if sweep:
        eps0 = cfg.robust["eps"][0]
        for p in cfg.robust["p_sweep"]:
            if float(p) != float(cfg.robust["p"]):
                tasks[f"sweep_p_{p:g}"] = (
                    _control,
                    (f"p = {p:g}", "robust", {**rb, "p": float(p), "eps": eps0}),
                )
    return tasks
