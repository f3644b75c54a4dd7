"""Paths and time series: the operational-space trajectory in 3-D and against time.

Waypoints at one place share a label (:func:`waypoint_labels`); any run's (N, k) series can
be drawn one component per row against time (:func:`time_series_figure`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np
from matplotlib.figure import Figure

from scara.views.plots.style import literal, palette, styled


@styled
def time_series_figure(
    t: np.ndarray,
    series: dict[str, np.ndarray],
    ylabels: Sequence[str],
    title: str,
    logy: bool = False,
) -> Figure:
    """Rows of subplots sharing the time axis; each series is (N, k), column j on row j."""
    n_rows = len(ylabels)
    fig = Figure(figsize=(9, 1.9 * n_rows + 0.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(n_rows, 1, sharex=True))
    for (name, values), color in zip(series.items(), palette() * 4):
        v = np.asarray(values).reshape(len(t), -1)
        for j, ax in enumerate(axes[: v.shape[1]]):
            y = np.abs(v[:, j]) if logy else v[:, j]
            (ax.semilogy if logy else ax.plot)(t, y, color=color, lw=1.2, label=literal(name))
    for ax, label in zip(axes, ylabels):
        ax.set_ylabel(literal(label))
        ax.grid(True)
    if len(series) > 1:
        fig.legend(*axes[0].get_legend_handles_labels(), loc="outside right upper")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(literal(title))
    return fig


class WaypointLabel(NamedTuple):
    """A waypoint's label on the 3-D path: where, its text, whether a blend is among its
    waypoints."""

    position: np.ndarray
    text: str
    blended: bool


def waypoint_labels(
    waypoints: np.ndarray, blended: Iterable[int] = (), tol: float = 1e-3
) -> list[WaypointLabel]:
    """One label per place: waypoints (rows x, y, z, ...) within ``tol`` [m] of an earlier
    one share its label, numbered from 1 (``"1, 24"``); ``blended``: 0-based indices."""
    blended = set(blended)
    groups: list[list[int]] = []
    for k, w in enumerate(np.asarray(waypoints, dtype=float)[:, :3]):
        home = next((g for g in groups if np.linalg.norm(waypoints[g[0]][:3] - w) <= tol), None)
        if home is None:
            groups.append([k])
        else:
            home.append(k)
    return [
        WaypointLabel(np.asarray(waypoints[g[0]][:3], dtype=float),
                      ", ".join(str(k + 1) for k in g), any(k in blended for k in g))
        for g in groups
    ]  # fmt: skip


@styled
def trajectory_3d_figure(traj, dt: float = 0.01) -> Figure:
    """The path in 3-D with numbered waypoints (coinciding ones share a label; blended ones
    in the second colour)."""
    t = np.arange(0.0, traj.duration + dt / 2, dt)
    x = traj.sample(t).x
    blue, red = palette()[:2]
    fig = Figure(figsize=(8, 7), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot(x[:, 0], x[:, 1], x[:, 2], color=blue, lw=1.8, label="path")
    wps = traj.waypoints
    ax.scatter(wps[:, 0], wps[:, 1], wps[:, 2], color="k", s=14)
    for label in waypoint_labels(wps, traj.blended):
        p = label.position
        ax.text(
            p[0], p[1], p[2] + 0.01, label.text, fontsize=8, color=red if label.blended else "k"
        )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(
        f"{literal(traj.name)}: {len(wps)} waypoints, {traj.duration:g} s\n"
        "(in colour: via-point blends; waypoints at one place share a label)"
    )
    return fig


@styled
def trajectory_time_figure(traj, dt: float = 0.01) -> Figure:
    """Position, velocity and acceleration against time, one column per quantity."""
    t = np.arange(0.0, traj.duration + dt / 2, dt)
    s = traj.sample(t)
    fig = Figure(figsize=(13, 8), layout="constrained")
    axes = fig.subplots(4, 3, sharex=True)
    units = [("m", "m/s", "m/s²")] * 3 + [("rad", "rad/s", "rad/s²")]
    for row, name in enumerate(["x", "y", "z", "phi"]):
        for col, (values, kind) in enumerate(zip((s.x, s.xdot, s.xddot), ("", "dot ", "ddot "))):
            ax = axes[row, col]
            ax.plot(t, values[:, row], color=palette()[row], lw=1.1)
            for tk in traj.knot_times:
                ax.axvline(tk, color="0.85", lw=0.6, zorder=0)
            ax.set_ylabel(f"{name} {kind}[{units[row][col]}]")
            ax.grid(True, axis="y")
    for col, title in enumerate(("position", "velocity", "acceleration")):
        axes[0, col].set_title(title)
        axes[-1, col].set_xlabel("t [s]")
    fig.suptitle(f"{literal(traj.name)}: operational-space trajectory (grey: knot times)")
    return fig
