"""The arm's kinematics seen from above: manipulability ellipses, manipulability against th2.

The velocity and force ellipses of several configurations are drawn to one scale
(:func:`ellipse_scale`), which each figure's title states.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
from matplotlib.figure import Figure

from scara.core.errors import SingularityError
from scara.model import kinematics as kin
from scara.model.robot import Robot
from scara.views.plots.style import literal, palette, save, styled


class EllipseScale(NamedTuple):
    """How long an ellipse's semi-axis is drawn, per unit of it [m per (m/s per rad/s)]
    for the velocity ellipse, [m per (N per N m)] for the force ellipse."""

    velocity: float
    force: float


def _ellipses(robot: Robot, q: np.ndarray) -> list:
    """The velocity and force ellipses at ``q`` (the force one None at a singularity)."""
    try:
        force = kin.force_ellipsoid(robot, q)
    except SingularityError:
        force = None
    return [kin.velocity_ellipsoid(robot, q), force]


def ellipse_scale(robot: Robot, qs: Iterable[np.ndarray], longest: float = 0.4) -> EllipseScale:
    """One scale per kind over the configurations ``qs``: the longest semi-axis among them is
    drawn ``longest`` metres long."""
    big = np.zeros(2)
    for q in qs:
        for k, ell in enumerate(_ellipses(robot, np.asarray(q, dtype=float))):
            if ell is not None:
                big[k] = max(big[k], float(ell.semi_axes.max()))
    v, f = (longest / b if b > 0 else 1.0 for b in big)
    return EllipseScale(v, f)


def arm_xy(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(3, 2) the base, the elbow and the end effector in the base plane [m]."""
    geo = kin.geometry(robot)
    u1 = geo.signs[0] * q[0] + geo.offsets[0]
    elbow = geo.base_xy + geo.a1 * np.array([np.cos(u1), np.sin(u1)])
    return np.stack([geo.base_xy, elbow, kin.pose(robot, q)[:2]])


#: an ellipse whose longest semi-axis the common scale would draw shorter than this [m] is
#: drawn on its own scale instead (:func:`visible_scale`), which the figure's title states
VISIBLE = 0.1


def visible_scale(robot: Robot, q: np.ndarray, common: EllipseScale) -> EllipseScale:
    """``common``, except for a kind whose ellipse at ``q`` it would draw with its longest
    semi-axis under :data:`VISIBLE` m: that kind gets this configuration's own scale
    (:func:`ellipse_scale` of ``q`` alone), so that every ellipse is seen."""
    own = ellipse_scale(robot, [q])
    out = []
    for ell, c, o in zip(_ellipses(robot, np.asarray(q, dtype=float)), common, own):
        small = ell is not None and float(ell.semi_axes.max()) * c < VISIBLE
        out.append(o if small else c)
    return EllipseScale(*out)


def _scale_note(scale: EllipseScale, common: EllipseScale | None, longest=(0.0, 0.0)) -> str:
    """The title's line on the scales: the common one, and on a line of its own each kind
    drawn on its own scale (``longest``: its longest semi-axis, to say how long the common
    scale would have drawn it)."""
    units = ("1 m/s per rad/s", "1 N per N m")
    common = common or scale
    same = [bool(np.isclose(s, c, rtol=1e-12)) for s, c in zip(scale, common)]
    lines = ["drawn to scale: " + ", ".join(
        f"{u} as {s:.3g} m" for u, s, ok in zip(units, scale, same) if ok)]  # fmt: skip
    for kind, u, s, c, ok, big in zip(("velocity", "force"), units, scale, common, same, longest):
        if not ok:
            lines.append(f"the {kind} ellipse on its own scale, {u} as {s:.3g} m (the common "
                         f"{c:.3g} m would draw it {big * c:.2g} m long)")  # fmt: skip
    return "\n".join(lines).replace("drawn to scale: \n", "")


@styled
def ellipsoid_figure(
    robot: Robot,
    q: np.ndarray,
    title: str = "",
    scale: EllipseScale | None = None,
    common: EllipseScale | None = None,
) -> Figure:
    """The arm seen from above with its velocity (left) and force (right) ellipses, drawn to
    ``scale`` (default: this configuration's alone, :func:`ellipse_scale`); both panels'
    axes fit the arm and the two ellipses. ``common``: the scale of the figures drawn beside
    this one, where ``scale`` departs from it the title says so."""
    q = np.asarray(q, dtype=float)
    scale = scale or ellipse_scale(robot, [q])
    arm, ells = arm_xy(robot, q), _ellipses(robot, q)
    colours = palette()[:2]
    outlines = [None if e is None else e.outline(scale=s) for e, s in zip(ells, scale)]
    pts = np.vstack([arm, *(o for o in outlines if o is not None)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.08 * float(max(hi - lo)) + 0.02
    aspect = (hi[1] - lo[1] + 2 * pad) / (hi[0] - lo[0] + 2 * pad)
    fig = Figure(figsize=(10.5, float(np.clip(4.9 * aspect + 1.7, 3.8, 7.0))), layout="constrained")
    units = ("m/s per rad/s", "N per N m")
    for ax, kind, ell, pts_k, s, unit, color in zip(
        fig.subplots(1, 2), ("velocity", "force"), ells, outlines, scale, units, colours
    ):
        ax.plot(arm[:, 0], arm[:, 1], "-o", color="0.45", lw=3.5, ms=7, label="arm", zorder=1.5)
        if ell is None:
            ax.set_title(f"{kind}: unbounded (singular configuration)")
        else:
            ax.fill(pts_k[:, 0], pts_k[:, 1], color=color, alpha=0.2, lw=0)
            ax.plot(*pts_k.T, color=color, lw=2, label=f"{kind} ellipse", gid=f"{kind}-ellipse")
            for k in range(2):
                d = ell.directions[:, k] * ell.semi_axes[k] * s
                ax.plot(*np.stack([ell.center - d, ell.center + d]).T, "--", color=color, lw=1)
            a, b = ell.semi_axes
            ax.set_title(f"{kind}: semi-axes {a:.3g} and {b:.3g} {unit}")
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        ax.grid(True)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    handles = {str(h.get_label()): h for ax in fig.axes for h in ax.get_lines()}
    shown = [h for k, h in handles.items() if not k.startswith("_")]
    fig.legend(handles=shown, loc="outside lower center", ncol=len(shown))
    note = _scale_note(
        scale, common, [0.0 if e is None else float(e.semi_axes.max()) for e in ells]
    )
    head = literal(title) or f"Manipulability ellipses, q = {np.round(q, 3).tolist()}"
    fig.suptitle(f"{head}\n{note}")
    return fig


def save_ellipsoid_figures(robot: Robot, th2_deg: Sequence[float], out: Path) -> list[Path]:
    """One figure per th2 value (th1 = 0, mid stroke, th4 = 0), all drawn to one scale
    (:func:`ellipse_scale` over the configurations), except an ellipse that scale would draw
    too small to see (:func:`visible_scale`); each title states its scales."""
    mid = 0.5 * (robot.q_lower[2] + robot.q_upper[2])
    qs = [np.array([0.0, np.radians(th2), mid, 0.0]) for th2 in th2_deg]
    scale = ellipse_scale(robot, qs)
    every = ", ".join(f"{th2:g}" for th2 in th2_deg)
    paths = []
    for th2, q in zip(th2_deg, qs):
        w = kin.manipulability(robot, q)
        title = f"th2 = {th2:g} deg: w = {w:.4f} m²; one scale for th2 = {every} deg"
        fig = ellipsoid_figure(robot, q, title, scale=visible_scale(robot, q, scale), common=scale)
        paths.append(save(fig, Path(out) / f"ellipsoids_th2_{th2:g}deg.png"))
    return paths


@styled
def manipulability_figure(robot: Robot) -> Figure:
    """w = sqrt(det(J_p J_p^T)) against th2 over its joint range."""
    th2 = np.linspace(robot.q_lower[1], robot.q_upper[1], 721)
    mid = 0.5 * (robot.q_lower[2] + robot.q_upper[2])
    w = [kin.manipulability(robot, np.array([0.0, t, mid, 0.0])) for t in th2]
    fig = Figure(figsize=(7, 3.8), layout="constrained")
    ax = fig.subplots()
    ax.plot(np.degrees(th2), w, lw=2)
    ax.axvline(0.0, color=palette()[1], ls="--", label="singularity th2 = 0")
    ax.set_xlabel("th2 [deg]")
    ax.set_ylabel("w [m²]")
    ax.set_title("Manipulability of the planar arm (th1 has no effect)")
    ax.grid(True)
    ax.legend(loc="lower right")
    return fig


def save_manipulability_figure(robot: Robot, out: Path) -> Path:
    """:func:`manipulability_figure` as ``manipulability_vs_th2.png`` in ``out``."""
    return save(manipulability_figure(robot), Path(out) / "manipulability_vs_th2.png")
