"""The figures of ``scara cycle`` (:mod:`scara.apps.cycle.pipeline`): the path coloured by
its speed, the phase plane, each joint's torque against its limit, the gear sweeps and the
controllers' errors against the slowdown."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from scara.motion.timing_optimal.timing import torque_limit_curve
from scara.views.plots import literal, palette, save, styled

FIGURES = {
    "path": "figures/cycle_path.png",
    "phase": "figures/cycle_phase_plane.png",
    "torques": "figures/cycle_torques.png",
    "controllers": "figures/cycle_controllers.png",
}


def _unit(robot: Any, j: int, what: str) -> str:
    rev = robot.joint_kind(j) == "R"
    return {"torque": "N m" if rev else "N", "speed": "rad/s" if rev else "m/s"}[what]


@styled
def path_figure(result: Any) -> Figure:
    """The go and back halves in the vertical plane of the move, coloured by the speed of
    the tool [m/s], and the speed over the cycle."""
    timing = result.timing
    traj = timing.trajectory()
    t = np.linspace(0.0, timing.duration, 1500)
    smp = traj.sample(t)
    speed = np.linalg.norm(smp.xdot[:, :3], axis=1)
    start = smp.x[0, :3]
    across = smp.x[np.argmax(np.linalg.norm(smp.x[:, :2] - start[:2], axis=1)), :2] - start[:2]
    across = across / (np.linalg.norm(across) or 1.0)
    h = (smp.x[:, :2] - start[:2]) @ across
    z = smp.x[:, 2]
    half = t < timing.pieces[0].t[-1] if len(timing.pieces) > 1 else np.ones_like(t, bool)
    fig = Figure(figsize=(11.0, 6.4), layout="constrained")
    grid = fig.add_gridspec(2, 2, height_ratios=[1.2, 1.0])
    norm = (0.0, float(speed.max()) or 1.0)
    lc = None
    for k, (mask, title) in enumerate(((half, "go"), (~half, "back"))):
        ax = fig.add_subplot(grid[0, k])
        if mask.sum() > 1:
            pts = np.stack([h[mask] * 1e3, z[mask] * 1e3], axis=1)
            segs = np.stack([pts[:-1], pts[1:]], axis=1)
            lc = LineCollection(list(segs), cmap="viridis", linewidths=3.0)
            lc.set_array(speed[mask][:-1])
            lc.set_clim(*norm)
            ax.add_collection(lc)
            ax.autoscale()
        ax.set_xlabel("across [mm]")
        ax.set_ylabel("height z [mm]")
        ax.set_title(f"{title}: {float(np.ptp(t[mask])) if mask.any() else 0:.3f} s")
        ax.margins(0.05, 0.25)
    if lc is not None:
        fig.colorbar(lc, ax=fig.axes, label="tool speed [m/s]", shrink=0.9)
    ax = fig.add_subplot(grid[1, :])
    ax.plot(t, speed, color=palette()[0])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tool speed [m/s]")
    ax.set_title(f"cycle time {timing.duration:.3f} s")
    return fig


@styled
def phase_figure(result: Any) -> Figure:
    """s' against s: the velocity limit curve, the torque limit curve and the optimal profile,
    the segments' boundaries marked."""
    robot, timing = result.robot, result.timing
    c = palette()
    fig = Figure(figsize=(11.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    top = 0.0
    for k, p in enumerate(timing.pieces):
        with np.errstate(divide="ignore"):
            vel = np.sqrt(np.min((robot.velocity_limit / p.Qs) ** 2, axis=1))
        tor = torque_limit_curve(p, robot.effort_limit)
        lab = k == 0
        ax.plot(p.s, vel, color=c[1], ls="--", label="velocity limit curve" if lab else None)
        ax.plot(p.s, tor, color=c[2], ls=":", label="torque limit curve" if lab else None)
        ax.plot(p.s, p.sd, color=c[0], lw=2.0, label="time-optimal profile" if lab else None)
        top = max(top, float(p.sd.max()))
    for b in timing.path.bounds[1:-1]:
        ax.axvline(b, color="0.8", lw=0.6, zorder=0)
    ax.set_ylim(0.0, 1.6 * top)
    ax.set_xlim(0.0, timing.path.length)
    ax.set_xlabel("path position s [m]")
    ax.set_ylabel("path speed s' [m/s]")
    ax.set_title("phase plane (grey lines: segment boundaries)")
    ax.legend(loc="upper right")
    return fig


@styled
def torque_figure(result: Any) -> Figure:
    """Each joint's torque over the cycle (RNEA with friction) against its effort limit."""
    robot, m = result.robot, result.motion
    c = palette()
    fig = Figure(figsize=(11.0, 6.4), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True).ravel()
    for j, ax in enumerate(axes[: robot.nq]):
        lim = robot.effort_limit[j]
        ax.plot(m["t"], m["tau"][:, j], color=c[0])
        for sign in (1, -1):
            ax.axhline(sign * lim, color=c[1], ls="--", lw=1.0)
        ax.set_title(literal(robot.joint_names[j]))
        ax.set_ylabel(f"torque [{_unit(robot, j, 'torque')}]")
        ax.set_ylim(-1.15 * lim, 1.15 * lim)
    for ax in axes[2:]:
        ax.set_xlabel("time [s]")
    return fig


@styled
def sizing_figure(result: Any, j: int) -> Figure:
    """Joint ``j``'s cycle time against its gear reduction (its motor held)."""
    c = palette()
    r = result.sweeps[j]
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    f = np.array(r["factors"])
    t = np.array([np.nan if v is None else v for v in r["cycle_time_s"]])
    ax.semilogx(f, t, "o-", color=c[0], ms=4)
    ax.axvline(1.0, color=c[1], ls="--", lw=1.0, label=f"URDF: k_r = {r['gear_ratio']:.4g}")
    if r["best_factor"] is not None:
        ax.plot([r["best_factor"]], [r["best_cycle_time_s"]], "*", color=c[2], ms=12,
                label=f"best: {r['best_factor']:.3g} x")  # fmt: skip
    ax.set_title(literal(f"{r['joint']}: inertia ratio {r['inertia_ratio']:.3g}"))
    ax.set_xlabel("gear reduction / URDF's (the motor held)")
    ax.set_ylabel("cycle time [s]")
    ax.legend(loc="best")
    ticks = [v for v in (0.5, 0.71, 1.0, 1.41, 2.0) if f.min() <= v <= f.max()]
    ax.set_xticks(ticks, [f"{v:g}" for v in ticks])
    ax.xaxis.set_minor_formatter(NullFormatter())
    return fig


@styled
def controllers_figure(result: Any) -> Figure:
    """Each controller's worst position error against the slowdown of the cycle."""
    table = result.summary["controllers"]
    fig = Figure(figsize=(9.0, 5.0), layout="constrained")
    ax = fig.add_subplot()
    colours = palette()
    for k, (name, rows) in enumerate(table["runs"].items()):
        f = [r["slowdown"] for r in rows]
        e = [r["max_position_error_m"] * 1e3 for r in rows]
        ax.semilogy(f, e, "o-", color=colours[k % len(colours)], label=literal(name))
    for thr in (0.1, 1.0):
        ax.axhline(thr, color="0.5", ls=":", lw=1.0)
    ax.set_xlabel("time / optimal cycle time")
    ax.set_ylabel("worst position error [mm]")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return fig


def sizing_file(j: int) -> str:
    """The gear sweep's figure of joint ``j`` (numbered from 1: a joint's name is the URDF's)."""
    return f"figures/cycle_gear_sweep_joint{j + 1}.png"


def write_figures(result: Any, folder: Path) -> list[str]:
    """Draw every figure that applies into ``folder``; their relative paths."""
    makers = {"path": path_figure, "phase": phase_figure, "torques": torque_figure}
    if result.summary.get("controllers"):
        makers["controllers"] = controllers_figure
    out = []
    for key, make in makers.items():
        save(make(result), Path(folder) / FIGURES[key])
        out.append(FIGURES[key])
    for j in range(len(result.sweeps)):
        save(sizing_figure(result, j), Path(folder) / sizing_file(j))
        out.append(sizing_file(j))
    return out
