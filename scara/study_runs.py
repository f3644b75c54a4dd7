"""The study's independent runs, spread over worker processes.

The CLIK schemes are independent of each other, and so are the controller runs once the
joint reference exists; each is a deterministic function of the scenario, so running them
in parallel changes no result. Workers load the robot and the path themselves (fork start
method where available) and send back the result objects.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from scara import clik
from scara import kinematics as kin
from scara.control import (
    AdaptiveController,
    Controller,
    OperationalSpaceController,
    RobustController,
)
from scara.robot import load_robot
from scara.simulation import simulate
from scara.trajectory import load as load_trajectory

_CTX: dict[str, Any] = {}
_WARM = False  # the kernels are loaded in this process (see _warm_up)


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
    run = simulate(_CTX["plant"], ctrl, ref, dt=_CTX["dt"], progress=False, name=name)
    if kind == "operational_space":  # the joint reference the pose reference implies
        elbow = _CTX["traj"].elbow
        run.q_ref = kin.inverse_kinematics_many(model, run.x_ref, elbow)
    return run


def _warm_up(path_file: str, payload: float, dt: float, ref: clik.ClikResult | None) -> None:
    """Load the compiled kernels (scara._kernels) here, before forking: the workers inherit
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
    """Run ``{name: (function, args)}`` on ``jobs`` processes (in this process for 1)."""
    if jobs <= 1 or len(tasks) <= 1:
        _init(*init_args)
        try:
            return {name: fn(*args) for name, (fn, args) in tasks.items()}
        finally:
            _CTX.clear()
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    if ctx.get_start_method() == "fork" and not _WARM:
        _warm_up(*init_args)
    with ProcessPoolExecutor(
        min(jobs, len(tasks)), mp_context=ctx, initializer=_init, initargs=init_args
    ) as pool:
        futures = {name: pool.submit(fn, *args) for name, (fn, args) in tasks.items()}
        return {name: f.result() for name, f in futures.items()}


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
