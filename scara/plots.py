"""Figures (Matplotlib, object-oriented API: no pyplot state, no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from scara import kinematics as kin
from scara.io import atomic_path
from scara.robot import Robot

AXIS_LABELS = ["x [m]", "y [m]", "z [m]", "phi [rad]"]
COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as PNG atomically (a crash leaves no half-written file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    return path


def _arm_xy(robot: Robot, q: np.ndarray) -> np.ndarray:
    geo = kin.geometry(robot)
    u1 = geo.signs[0] * q[0] + geo.offsets[0]
    elbow = geo.base_xy + geo.a1 * np.array([np.cos(u1), np.sin(u1)])
    return np.stack([geo.base_xy, elbow, kin.pose(robot, q)[:2]])


def ellipsoid_figure(robot: Robot, q: np.ndarray, title: str = "") -> Figure:
    """The arm seen from above with its velocity (left) and force (right) ellipses."""
    fig = Figure(figsize=(10, 4.6), layout="constrained")
    axes = fig.subplots(1, 2)
    arm = _arm_xy(robot, q)
    for ax, ell, color in zip(
        axes,
        (kin.velocity_ellipsoid(robot, q), kin.force_ellipsoid(robot, q)),
        ("tab:blue", "tab:red"),
    ):
        finite = np.isfinite(ell.semi_axes)
        biggest = float(np.max(ell.semi_axes[finite])) if finite.any() else 1.0
        scale = 0.35 / biggest  # draw the longest semi-axis 0.35 m long
        ax.plot(arm[:, 0], arm[:, 1], "-o", color="0.3", lw=4, ms=8, label="arm")
        if finite.all():
            pts = ell.outline(scale=scale)
            ax.fill(pts[:, 0], pts[:, 1], color=color, alpha=0.25)
            ax.plot(
                pts[:, 0], pts[:, 1], color=color, lw=2, label=f"{ell.kind} ellipse (x{scale:.3g})"
            )
        for k in range(2):
            d = ell.directions[:, k] * min(ell.semi_axes[k], 1e3 * biggest) * scale
            ax.plot(*np.stack([ell.center - d, ell.center + d]).T, "--", color=color, lw=1)
        unit = "m/s per rad/s" if ell.kind == "velocity" else "N per N m"
        ax.set_title(f"{ell.kind}: semi-axes {ell.semi_axes[0]:.3g}, {ell.semi_axes[1]:.3g} {unit}")
        reach = kin.geometry(robot).a1 + kin.geometry(robot).a2
        ax.set_xlim(-0.15 * reach, 1.45 * reach)
        ax.set_ylim(-0.6 * reach, 0.6 * reach)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(loc="lower left", fontsize=8)
    fig.suptitle(title or f"Manipulability ellipses, q = {np.round(q, 3).tolist()}")
    return fig


def save_ellipsoid_figures(robot: Robot, th2_deg: Sequence[float], out: Path) -> list[Path]:
    """One figure per th2 value (th1 = 0, mid stroke, th4 = 0)."""
    paths = []
    mid = 0.5 * (robot.q_lower[2] + robot.q_upper[2])
    for th2 in th2_deg:
        q = np.array([0.0, np.radians(th2), mid, 0.0])
        w = kin.manipulability(robot, q)
        fig = ellipsoid_figure(robot, q, f"th2 = {th2:g} deg: w = {w:.4f} m^2")
        paths.append(save(fig, Path(out) / f"ellipsoids_th2_{th2:g}deg.png"))
    return paths


def save_manipulability_figure(robot: Robot, out: Path) -> Path:
    """w = sqrt(det(J_p J_p^T)) against th2 over its joint range."""
    th2 = np.linspace(robot.q_lower[1], robot.q_upper[1], 721)
    mid = 0.5 * (robot.q_lower[2] + robot.q_upper[2])
    w = [kin.manipulability(robot, np.array([0.0, t, mid, 0.0])) for t in th2]
    fig = Figure(figsize=(7, 3.8), layout="constrained")
    ax = fig.subplots()
    ax.plot(np.degrees(th2), w, lw=2)
    ax.axvline(0.0, color="tab:red", ls="--", label="singularity th2 = 0")
    ax.set_xlabel("th2 [deg]")
    ax.set_ylabel("w [m^2]")
    ax.set_title("Manipulability of the planar arm (th1 has no effect)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return save(fig, Path(out) / "manipulability_vs_th2.png")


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
    for (name, values), color in zip(series.items(), COLORS * 4):
        v = np.asarray(values).reshape(len(t), -1)
        for j, ax in enumerate(axes[: v.shape[1]]):
            y = np.abs(v[:, j]) if logy else v[:, j]
            (ax.semilogy if logy else ax.plot)(t, y, color=color, lw=1.2, label=name)
    for ax, label in zip(axes, ylabels):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=min(3, len(series)))
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def trajectory_3d_figure(traj, dt: float = 0.01) -> Figure:
    """The path in 3-D with numbered waypoints (blended ones marked)."""
    t = np.arange(0.0, traj.duration + dt / 2, dt)
    x = traj.sample(t).x
    fig = Figure(figsize=(8, 7), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot(x[:, 0], x[:, 1], x[:, 2], color="tab:blue", lw=1.8, label="path")
    wps = traj.waypoints
    ax.scatter(wps[:, 0], wps[:, 1], wps[:, 2], color="k", s=14)
    for k, w in enumerate(wps):
        color = "tab:red" if k in traj.blended else "k"
        ax.text(w[0], w[1], w[2] + 0.01, str(k + 1), fontsize=8, color=color)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{traj.name}: {len(wps)} waypoints, {traj.duration:g} s (red: via-point blends)")
    return fig


def trajectory_time_figure(traj, dt: float = 0.01) -> Figure:
    """Position, velocity and acceleration against time, one column per quantity."""
    t = np.arange(0.0, traj.duration + dt / 2, dt)
    s = traj.sample(t)
    fig = Figure(figsize=(13, 8), layout="constrained")
    axes = fig.subplots(4, 3, sharex=True)
    units = [("m", "m/s", "m/s^2")] * 3 + [("rad", "rad/s", "rad/s^2")]
    for row, name in enumerate(["x", "y", "z", "phi"]):
        for col, (values, kind) in enumerate(zip((s.x, s.xdot, s.xddot), ("", "dot ", "ddot "))):
            ax = axes[row, col]
            ax.plot(t, values[:, row], color=COLORS[row], lw=1.1)
            for tk in traj.knot_times:
                ax.axvline(tk, color="0.85", lw=0.6, zorder=0)
            ax.set_ylabel(f"{name} {kind}[{units[row][col]}]")
            ax.grid(True, alpha=0.3)
    for col, title in enumerate(("position", "velocity", "acceleration")):
        axes[0, col].set_title(title)
        axes[-1, col].set_xlabel("t [s]")
    fig.suptitle(f"{traj.name}: operational-space trajectory (grey: knot times)")
    return fig


def _error_figure(curves: dict, title: str) -> Figure:
    """Position error norm and |phi error| of several runs (log scale); curves: name ->
    (t, position error (N,), phi error (N,))."""
    fig = Figure(figsize=(10, 6), layout="constrained")
    ax_p, ax_o = fig.subplots(2, 1, sharex=True)
    for (name, (t, ep, ephi)), color in zip(curves.items(), COLORS):
        ax_p.semilogy(t, np.maximum(ep, 1e-12), color=color, lw=1.1, label=name)
        ax_o.semilogy(t, np.maximum(np.abs(ephi), 1e-12), color=color, lw=1.1, label=name)
    ax_p.set_ylabel("|position error| [m]")
    ax_o.set_ylabel("|phi error| [rad]")
    ax_o.set_xlabel("t [s]")
    for ax in (ax_p, ax_o):
        ax.grid(True, which="both", alpha=0.3)
    ax_p.legend(ncol=4, fontsize=8, loc="upper right")
    fig.suptitle(title)
    return fig


def clik_error_figure(results: dict) -> Figure:
    """CLIK errors per scheme (tracked position components only)."""
    curves = {n: (r.t, r.position_error(), r.error()[:, 3]) for n, r in results.items()}
    return _error_figure(curves, "CLIK tracking errors (pseudoinverse: y, z only; x is relaxed)")


def clik_manipulability_figure(results: dict) -> Figure:
    """Manipulability along the runs: planar w and the (y, z, phi) w the pseudoinverse climbs."""
    fig = Figure(figsize=(10, 5.5), layout="constrained")
    ax_w, ax_r = fig.subplots(2, 1, sharex=True)
    for (name, res), color in zip(results.items(), COLORS):
        ax_w.plot(res.t, res.manipulability, color=color, lw=1.2, label=name)
        ax_r.plot(res.t, res.manipulability_reduced, color=color, lw=1.2, label=name)
    ax_w.set_ylabel("planar w = |a1 a2 sin th2| [m^2]")
    ax_r.set_ylabel("w of rows y, z, phi [m]")
    ax_r.set_xlabel("t [s]")
    for ax in (ax_w, ax_r):
        ax.grid(True, alpha=0.3)
    ax_w.legend(fontsize=8)
    fig.suptitle("Manipulability along the CLIK runs")
    return fig


def control_error_figure(runs: dict, title: str) -> Figure:
    """Position error norm and orientation error of several closed-loop runs."""
    curves = {}
    for name, run in runs.items():
        e = run.error()
        curves[name] = (run.t, np.linalg.norm(e[:, :3], axis=1), e[:, 3])
    return _error_figure(curves, title)


def torque_figure(runs: dict, title: str) -> Figure:
    """Joint torques of several runs, one row per joint, with the effort limits."""
    first = next(iter(runs.values()))
    nv = first.tau.shape[1]
    fig = Figure(figsize=(10, 1.9 * nv + 0.8), layout="constrained")
    axes = fig.subplots(nv, 1, sharex=True)
    units = ["N m", "N m", "N", "N m"]
    for (name, run), color in zip(runs.items(), COLORS):
        for j, ax in enumerate(axes):
            ax.plot(run.t, run.tau[:, j], color=color, lw=0.9, label=name)
    for j, ax in enumerate(axes):
        lim = first.effort_limit[j]
        ax.set_ylabel(f"tau{j + 1} [{units[j] if j < 4 else 'N m'}]")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"joint {j + 1}: effort limit {lim:g}", fontsize=8, loc="right")
    axes[0].legend(fontsize=8, ncol=3, loc="upper left")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def joint_acceleration_figure(runs: dict, title: str) -> Figure:
    """Joint accelerations of several runs."""
    first = next(iter(runs.values()))
    return time_series_figure(
        first.t,
        {name: run.ddq for name, run in runs.items()},
        ["ddq1 [rad/s^2]", "ddq2 [rad/s^2]", "ddd3 [m/s^2]", "ddq4 [rad/s^2]"],
        title,
    )


def parameter_estimate_figure(run, names: list[str], model: Robot | None = None) -> Figure:
    """The adaptive estimates pi^(t) (solid) against the plant's true values (dashed, same
    colour), one panel per group of parameters and unit, then the base parameters
    (identifiable combinations) the same way; only those off their true value or their start
    by more than :data:`scara.estimates.SHOWN_FRACTION` of their group's scale (the
    title says how many of how many). The true values come from the plant the run records
    (:func:`scara.estimates.estimate_study`); without it, the estimates alone. Time on a
    log axis: the adaptation (about a second) and the whole run both show."""
    from scara import estimates as adaptive

    max_panels = 8
    study = adaptive.estimate_study(run, model)
    panels = _estimate_panels(run, names, study, model)
    if not panels:
        panels = [("no estimate moved or is off its true value", [])]
    cut = len(panels) > max_panels
    note = f" (the first {max_panels} panels of {len(panels)})" if cut else ""
    panels = panels[:max_panels]
    fig = Figure(figsize=(11.5, 2.35 * len(panels) + 1.1), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0])
    t = np.asarray(run.t, dtype=float) - float(run.t[0])
    for ax, (title, curves) in zip(axes, panels):
        _estimate_panel(ax, t, curves)
        ax.set_title(title, loc="left", fontsize=9.5)
    axes[-1].set_xscale("log")
    if len(t) > 1:
        axes[-1].set_xlim(t[1], t[-1])
    axes[-1].set_xlabel("t [s] (log scale)")
    fig.suptitle(_estimate_title(study, len(names)) + note, fontsize=10.5)
    return fig


def _safe_colors() -> list[str]:
    """Okabe and Ito's colour-blind-safe palette without its yellow (too pale on white): at
    most this many curves share a panel, so that no colour repeats within one."""
    return ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000"]


def _estimate_panels(run, names, study, model=None) -> list[tuple[str, list[tuple]]]:
    """[(panel title, [(label, estimate (N,), true value or None, marker (t, y) or None)])]:
    the groups of pi in the order of :func:`scara.estimates.parameter_groups`, then the
    base parameters by unit; at most len(_safe_colors()) curves per panel (a group with more
    goes on over several panels)."""
    from scara import estimates as adaptive

    order = list(adaptive.GROUP_LABELS)
    groups: dict[tuple[str, str], list[tuple]] = {}
    base_groups: dict[tuple[str, str], list[tuple]] = {}
    if study is None:  # no plant: the estimates that moved, by their group's scale at start
        pi = np.asarray(run.logs["pi_hat"], dtype=float)
        kinds = adaptive.parameter_groups(model) if model is not None else None
        if kinds is None or len(kinds) != pi.shape[1]:
            kinds = [_group_from_name(n) for n in names]
        scale = np.ones(pi.shape[1])
        for g in set(kinds):
            idx = [j for j, gj in enumerate(kinds) if gj == g]
            scale[idx] = float(np.abs(pi[0, idx]).max()) or 1.0
        moved = np.abs(pi - pi[0]).max(axis=0)
        for j in np.flatnonzero(moved > adaptive.SHOWN_FRACTION * scale):
            groups.setdefault(kinds[j], []).append((names[j], pi[:, j], None, None))
    else:
        for j in study.shown():
            groups.setdefault(study.groups[j], []).append(
                (names[j], study.pi_hat[:, j], study.pi_true[j], None)
            )
        estimate_b = study.base_error + study.base_true
        for i in study.base_shown():
            label, mark, tau = study.base_names[i], None, study.tau_measured[i]
            if np.isfinite(tau):
                label += f"\no: its error within 1/e of its start from t = {tau:.3g} s on"
                mark = (tau, float(np.interp(tau, study.t - study.t[0], estimate_b[:, i])))
            base_groups.setdefault(("base", study.base_units[i]), []).append(
                (label, estimate_b[:, i], study.base_true[i], mark)
            )
    ranked = sorted(
        groups.items(), key=lambda kv: order.index(kv[0][0]) if kv[0][0] in order else 99
    )
    out = []
    for (group, unit), curves in ranked + list(base_groups.items()):
        if group == "base":
            title = f"base parameters: the combinations of pi the torque depends on [{unit}]"
        else:
            title = adaptive.group_label(group, unit)
        n = len(_safe_colors())
        chunks = [curves[k : k + n] for k in range(0, len(curves), n)]
        for c, chunk in enumerate(chunks):
            more = f" ({c + 1} of {len(chunks)})" if len(chunks) > 1 else ""
            out.append((title + more, list(chunk)))
    return out


def _group_from_name(name: str) -> tuple[str, str]:
    """(group, unit) of a parameter from its name (``joint2.mcx``), for a run without its
    plant: armature and friction units then depend on a joint kind not known here."""
    field = name.rsplit(".", 1)[-1]
    if field == "m":
        return "mass", "kg"
    if field.startswith("mc"):
        return "first moment", "kg m"
    if field.startswith("I"):
        return "inertia", "kg m^2"
    if field == "armature":
        return "armature", "kg m^2 or kg"
    return "friction", "N m s/rad or N s/m"


def _estimate_panel(ax, t: np.ndarray, curves: list[tuple]) -> None:
    """Estimates solid, true values dashed (white-edged dashes, drawn on top, so a true value
    shows on its own estimate too); equal true values get interleaved dashes, an estimate equal
    to an earlier one a thinner line on top: no curve hides another."""
    from matplotlib import patheffects
    from matplotlib.legend_handler import HandlerTuple
    from matplotlib.lines import Line2D

    if not curves:
        ax.text(0.5, 0.5, "nothing to show", ha="center", va="center", transform=ax.transAxes)
        ax.set_yticks([])
        return
    values = [np.asarray(y, dtype=float) for _, y, _, _ in curves]
    truths = [v for _, _, v, _ in curves if v is not None]
    lo = min([float(y.min()) for y in values] + truths)
    hi = max([float(y.max()) for y in values] + truths)
    span = (hi - lo) or max(abs(hi), 1.0)
    tol = 0.005 * span
    handles, labels = [], []
    widths: list[float] = []
    ts = t[1:] if len(t) > 1 else t
    for k, ((label, _, true, mark), y, color) in enumerate(zip(curves, values, _safe_colors())):
        same = [widths[i] for i in range(k) if np.abs(values[i] - y).max() < tol]
        lw = 0.6 * min(same) if same else 2.2
        widths.append(lw)
        (est,) = ax.plot(ts, y[1:] if len(t) > 1 else y, color=color, lw=lw, zorder=2 + k / 50)
        parts: tuple = (est,)
        if true is not None:
            equal = [i for i in range(len(curves)) if curves[i][2] is not None
                     and abs(curves[i][2] - true) < tol]  # fmt: skip
            m, pos = len(equal), equal.index(k)
            on, gap = 4.0, 2.5  # dash and gap, in line widths; m equal values interleave
            line = Line2D([], [], color=color, lw=1.5, ls=(0.0, (on, gap)))
            ax.axhline(true, color=color, lw=1.5, zorder=5,
                       ls=(pos * (on + gap), (on, m * (on + gap) - on)),
                       path_effects=[patheffects.withStroke(linewidth=3.2, foreground="white")])  # fmt: skip
            parts = (est, line)
            first, sep, rest = label.partition("\n")
            label = f"{first}, true {true:.4g}{sep}{rest}"
        if mark is not None:
            ax.plot(*mark, "o", ms=7, mfc="white", mec=color, mew=1.6, zorder=6)
        handles.append(parts)
        labels.append(label)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(
        handles,
        labels,
        handler_map={tuple: HandlerTuple(ndivide=None, pad=0.6)},
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=8,
        handlelength=4.0,
        frameon=False,
    )


def _estimate_title(study, n_par: int) -> str:
    import textwrap

    from scara.estimates import SHOWN_FRACTION

    if study is None:
        return (
            "Adaptive control: the parameter estimates that moved by more than "
            f"{100 * SHOWN_FRACTION:g} % of their group's scale\n"
            "(the run does not record its plant: no true values to compare with)"
        )
    head = (
        "Adaptive control: estimates (solid) against the plant's true values (dashed, same colour)"
    )

    k, kb = len(study.shown()), len(study.base_shown())
    r = study.base.rank
    shown = (
        f"Shown: {k} of the {n_par} parameters and {kb} of the {r} base parameters, those off "
        f"their true value or their start by more than {100 * SHOWN_FRACTION:g} % of their "
        f"group's scale at some time; the other {n_par - k} and {r - kb} stay closer."
    )
    return head + "\n" + "\n".join(textwrap.wrap(shown, 125))
