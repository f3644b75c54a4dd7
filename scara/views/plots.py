"""Figures (Matplotlib, object-oriented API: no pyplot state, no display needed).

Every figure the package makes is drawn and saved in one style, the style sheet
``scara/data/scara.mplstyle`` (:func:`styled`, :func:`save`), with one colour-blind-safe
palette (:func:`palette`). A run keeps its colour in every figure: :func:`run_colours` colours
it by its place in the study (:func:`run_order`), and :func:`legend_labels` names it in words
and symbols (``Robust control, ε = 0.005``), never by its identifier. Log-scale error plots
take their lower limit from the data (:func:`log_lower_limit`). Text a user wrote (names,
paths, a plug-in's title) is drawn through :func:`literal`: never read as mathtext.
"""

from __future__ import annotations

import contextlib
import functools
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextvars import ContextVar
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

import matplotlib.style
import numpy as np
from matplotlib.figure import Figure

from scara.core.errors import ScaraError, SingularityError
from scara.core.io import atomic_path
from scara.model import kinematics as kin
from scara.model.robot import Robot

#: The style sheet, a data file of :mod:`scara.data`.
STYLE_SHEET = "scara.mplstyle"
F = TypeVar("F", bound=Callable[..., Any])


@functools.cache
def style_params() -> dict[str, Any]:
    """The style sheet's rcParams (read once)."""
    from matplotlib import rc_params_from_file

    from scara.data import path

    params = rc_params_from_file(path(STYLE_SHEET), use_default_template=False)
    return {str(k): v for k, v in params.items()}


def styled(func: F) -> F:
    """Decorate a figure function: it draws inside ``matplotlib.style.context`` of the style
    sheet, so its figure has the package's look whatever the user's rcParams."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with matplotlib.style.context(style_params()):
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def literal(text: object) -> str:
    """``text`` as Matplotlib draws it literally: every ``$`` escaped (``\\$``), so that text a
    user wrote (a run's, a study's or a path's name, a URDF's joint names, a plug-in
    controller's title) is never read as mathtext (``pick $\\frac{1}$ place`` would fail to
    parse). Every figure module draws such text through this one helper."""
    return str(text).replace("$", r"\$")


def palette() -> list[str]:
    """The package's one palette (the style sheet's colour cycle): Okabe and Ito's
    colour-blind-safe colours without their yellow, then three of Paul Tol's; ten colours."""
    return list(style_params()["axes.prop_cycle"].by_key()["color"])


_ORDER: ContextVar[tuple[tuple[str, ...], ...]] = ContextVar("scara_run_order", default=())


@contextlib.contextmanager
def run_order(*groups: Sequence[str]) -> Iterator[None]:
    """Within the block, a run of one of ``groups`` (the study's CLIK schemes, its controller
    runs: each a sequence of names in the study's order) has the colour of its place in its
    group in every figure (:func:`run_colours`)."""
    token = _ORDER.set(tuple(tuple(g) for g in groups))
    try:
        yield
    finally:
        _ORDER.reset(token)


def run_colours(names: Iterable[str], default_order: Sequence[str] = ()) -> dict[str, str]:
    """Run name -> colour of :func:`palette`, by the run's place in the first group of
    :func:`run_order` (else in ``default_order``) that holds every one of ``names``; when
    none does, by the place in ``names``. The palette repeats after ten runs."""
    names, colours = list(names), palette()
    for group in (*_ORDER.get(), tuple(dict.fromkeys([*default_order, *names]))):
        if set(names) <= set(group):
            place = {n: i for i, n in enumerate(group)}
            return {n: colours[place[n] % len(colours)] for n in names}
    return {n: colours[i % len(colours)] for i, n in enumerate(names)}


def clik_label(name: str) -> str:
    """A CLIK scheme's name in words: ``second_order`` -> ``second order``,
    ``pseudoinverse_joint_range`` -> ``pseudoinverse, joint range`` (a scheme's variant)."""
    from scara.motion.clik import SCHEMES

    base = next((s for s in sorted(SCHEMES, key=len, reverse=True) if name.startswith(s)), "")
    rest = name[len(base) :].strip("_")
    words = [w.replace("_", " ") for w in (base, rest) if w]
    return ", ".join(words) or name


def _label_gains(gains: dict) -> dict[str, float]:
    """A run's recorded gains as the study file spells them: lower-case keys, a list of equal
    values as one number, other values (flags, mixed lists) left out."""
    out: dict[str, float] = {}
    for key, v in gains.items():
        values = np.ravel(np.asarray(v, dtype=object))
        numbers = all(isinstance(x, int | float) and not isinstance(x, bool) for x in values)
        if values.size and numbers and len(set(values.tolist())) == 1:
            out[key.lower()] = float(values[0])
    return out


def _get(run: Any, key: str) -> Any:
    """A run's ``controller`` or ``gains``, from a run or from its metrics in summary.json."""
    return run.get(key) if isinstance(run, dict) else getattr(run, key)


def _loaded(controller: object) -> bool:
    """Whether ``controller`` names a class without importing anything: a registry key, or a
    plug-in whose module is already loaded (the study's own). A name read from a run file
    never imports its module."""
    if not isinstance(controller, str):
        return False
    module, colon, _ = controller.partition(":")
    return module in sys.modules if colon else True


def legend_labels(runs: dict) -> dict[str, str]:
    """Key -> label in words and symbols for a figure's runs (runs, or their metrics in
    ``summary["control"]``, with its controller and gains): the controller's title and,
    where several runs share it, the gains in which they differ (``Robust control, ε =
    0.005``; :func:`scara.views.labels.run_labels`), a CLIK scheme's name in words
    (:func:`clik_label`); a key the helper cannot label, with its underscores as spaces."""
    if all(hasattr(r, "scheme") for r in runs.values()):
        return {n: clik_label(n) for n in runs}
    labels: dict[str, str] = {}
    try:
        from scara.views.labels import Labelled, run_labels

        specs = tuple(
            Labelled(n, _get(r, "controller"), _label_gains(_get(r, "gains")))
            for n, r in runs.items()
            if _loaded(_get(r, "controller"))
        )
        labels = dict(run_labels(specs))
    except (ScaraError, ImportError, TypeError, ValueError, AttributeError):
        pass
    out = {}
    for n in runs:
        label = labels.get(n) or n.replace("_", " ")  # run_labels' last resort: " (name)"
        out[n] = label.replace(f"({n})", f"({n.replace('_', ' ')})")
    return out


def log_lower_limit(
    curves: Iterable[tuple[np.ndarray, np.ndarray]], skip: float = 0.1, floor: float = 1e-12
) -> float | None:
    """The lower limit of a log axis from the data: half the smallest, over the curves
    ``(t, y)``, of the 1st percentile of each curve's positive values after its first
    ``skip`` seconds (an error that starts at zero does not squeeze the plot), and at least
    ``floor`` (an error below 1e-12 m or rad is round-off); None if no curve has a positive
    value there."""
    lows = []
    for t, y in curves:
        t, y = np.asarray(t, dtype=float), np.abs(np.asarray(y, dtype=float))
        late = y[(t >= t[0] + min(skip, 0.5 * (t[-1] - t[0]))) & np.isfinite(y) & (y > 0)]
        if late.size:
            lows.append(np.percentile(late, 1))
    return max(0.5 * float(min(lows)), floor) if lows else None


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as PNG atomically (a crash leaves no half-written file), in the style
    sheet's resolution."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, matplotlib.style.context(style_params()):
        fig.savefig(tmp, format="png")
    return path


# ---------------------------------------------------------------------------------------------
# manipulability ellipses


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


@styled
def ellipsoid_figure(
    robot: Robot, q: np.ndarray, title: str = "", scale: EllipseScale | None = None
) -> Figure:
    """The arm seen from above with its velocity (left) and force (right) ellipses, drawn to
    ``scale`` (default: this configuration's alone, :func:`ellipse_scale`); both panels'
    axes fit the arm and the two ellipses."""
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
    note = (
        f"drawn to scale: 1 m/s per rad/s as {scale.velocity:.3g} m, "
        f"1 N per N m as {scale.force:.3g} m"
    )
    head = literal(title) or f"Manipulability ellipses, q = {np.round(q, 3).tolist()}"
    fig.suptitle(f"{head}\n{note}")
    return fig


def save_ellipsoid_figures(robot: Robot, th2_deg: Sequence[float], out: Path) -> list[Path]:
    """One figure per th2 value (th1 = 0, mid stroke, th4 = 0), all drawn to one scale
    (:func:`ellipse_scale` over the configurations), which each title states."""
    mid = 0.5 * (robot.q_lower[2] + robot.q_upper[2])
    qs = [np.array([0.0, np.radians(th2), mid, 0.0]) for th2 in th2_deg]
    scale = ellipse_scale(robot, qs)
    every = ", ".join(f"{th2:g}" for th2 in th2_deg)
    paths = []
    for th2, q in zip(th2_deg, qs):
        w = kin.manipulability(robot, q)
        title = f"th2 = {th2:g} deg: w = {w:.4f} m²; one scale for th2 = {every} deg"
        fig = ellipsoid_figure(robot, q, title, scale=scale)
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


# ---------------------------------------------------------------------------------------------
# paths and time series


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


# ---------------------------------------------------------------------------------------------
# runs: errors, torques, accelerations


def _width_over(y: np.ndarray, drawn: list[tuple[np.ndarray, float]], lw: float = 1.6) -> float:
    """The line width of curve ``y``: ``lw``, or, when it coincides (within 2 % over 90 % of
    its points) with a curve drawn before, a third of that one's, so that it shows on top."""
    same = []
    for other, width in drawn:
        if other.shape == y.shape:
            with np.errstate(divide="ignore", invalid="ignore"):
                close = np.abs(other - y) <= 0.02 * np.maximum(np.abs(y), np.abs(other))
            if close.mean() >= 0.9:
                same.append(width)
    return min(same) / 3.0 if same else lw


@styled
def _error_figure(curves: dict, title: str, labels: dict, colours: dict) -> Figure:
    """Position error norm and |phi error| of several runs (log scale, the lower limit from
    the data); curves: name -> (t, position error (N,), phi error (N,))."""
    fig = Figure(figsize=(10.5, 6), layout="constrained")
    ax_p, ax_o = fig.subplots(2, 1, sharex=True)
    drawn: dict = {ax_p: [], ax_o: []}  # (curve, width) per axis, to spot coinciding curves
    for name, (t, ep, ephi) in curves.items():
        for ax, e in ((ax_p, ep), (ax_o, ephi)):
            y = np.abs(np.asarray(e, dtype=float))
            lw = _width_over(y, drawn[ax])
            drawn[ax].append((y, lw))
            ax.semilogy(t, np.where(y > 0, y, np.nan), color=colours[name], lw=lw,
                        label=literal(labels[name]))  # fmt: skip
    for ax, k, what in ((ax_p, 1, "|position error| [m]"), (ax_o, 2, "|phi error| [rad]")):
        low = log_lower_limit((c[0], c[k]) for c in curves.values())
        high = max(float(np.nanmax(np.abs(c[k]), initial=0.0)) for c in curves.values())
        if low is not None and high > low:
            ax.set_ylim(low, 2.0 * high)
        ax.set_ylabel(what)
        ax.grid(True, which="major")
        ax.grid(True, which="minor", alpha=0.2)
    ax_o.set_xlabel("t [s]")
    if len(curves) > 1:
        fig.legend(*ax_p.get_legend_handles_labels(), loc="outside lower center",
                   ncol=min(3, len(curves)))  # fmt: skip
    fig.suptitle(literal(title))
    return fig


def clik_error_figure(results: dict) -> Figure:
    """CLIK errors per scheme (tracked position components only)."""
    from scara.motion.clik import SCHEMES

    curves = {n: (r.t, r.position_error(), r.error()[:, 3]) for n, r in results.items()}
    colours = run_colours(results, default_order=list(SCHEMES))
    title = "CLIK tracking errors (pseudoinverse: y, z only; x is relaxed)"
    return _error_figure(curves, title, legend_labels(results), colours)


@styled
def clik_manipulability_figure(results: dict) -> Figure:
    """Manipulability along the runs: planar w and the (y, z, phi) w the pseudoinverse climbs."""
    from scara.motion.clik import SCHEMES

    colours = run_colours(results, default_order=list(SCHEMES))
    labels = {n: literal(label) for n, label in legend_labels(results).items()}
    fig = Figure(figsize=(10.5, 5.5), layout="constrained")
    ax_w, ax_r = fig.subplots(2, 1, sharex=True)
    for name, res in results.items():
        ax_w.plot(res.t, res.manipulability, color=colours[name], label=labels[name])
        ax_r.plot(res.t, res.manipulability_reduced, color=colours[name], label=labels[name])
    ax_w.set_ylabel("planar w = |a1 a2 sin th2| [m²]")
    ax_r.set_ylabel("w of rows y, z, phi [m]")
    ax_r.set_xlabel("t [s]")
    for ax in (ax_w, ax_r):
        ax.grid(True)
    fig.legend(*ax_w.get_legend_handles_labels(), loc="outside lower center", ncol=3)
    fig.suptitle("Manipulability along the CLIK runs")
    return fig


def control_error_figure(runs: dict, title: str) -> Figure:
    """Position error norm and orientation error of several closed-loop runs."""
    curves = {}
    for name, run in runs.items():
        e = run.error()
        curves[name] = (run.t, np.linalg.norm(e[:, :3], axis=1), e[:, 3])
    return _error_figure(curves, title, legend_labels(runs), run_colours(runs))


_JOINT_UNITS = ("N m", "N m", "N", "N m")  # the SCARA's R R P R joints' efforts


#: an effort limit up to this many times the peak torque is drawn as a line in the torque's
#: own panel too (the data keep at least a third of it); every limit is a line in the share
#: column of :func:`_first_and_differences`
LIMIT_DRAWN = 3.0


@styled
def _first_and_differences(
    runs: dict, field: str, rows: Sequence[tuple[str, str]], title: str, limits=None
) -> Figure:
    """A joint per row: the first run's ``field`` (N, nv) on the left, with ``limits`` (nv,)
    as lines where they are within :data:`LIMIT_DRAWN` times the peak; beside it, each other
    run minus the first (interpolated onto its time grid), so that runs that nearly coincide
    still differ visibly; with ``limits``, a narrow last column of every run's share of the
    limit, ``|field| / limit``, with the limit as a line at 1 (the seed study's torques stay
    far below their limits: drawn in the first column, the limit would flatten them).
    ``rows``: (symbol, unit) per joint."""
    names, colours = list(runs), run_colours(runs)
    labels = {n: literal(label) for n, label in legend_labels(runs).items()}
    first = runs[names[0]]
    v0 = np.asarray(getattr(first, field), dtype=float)
    nv, ndata = v0.shape[1], 1 if len(runs) == 1 else 2
    share = limits is not None
    ncols = ndata + share
    widths = [1.0] * ndata + ([0.42] if share else [])
    fig = Figure(figsize=(6.2 * ndata + 2.8 * share + 1.5, 1.75 * nv + 1.2), layout="constrained")
    axes = fig.subplots(nv, ncols, sharex=True, squeeze=False, width_ratios=widths)
    for j in range(nv):
        symbol, unit = rows[j] if j < len(rows) else (f"joint {j + 1}", "")
        ax = axes[j, 0]
        ax.plot(first.t, v0[:, j], color=colours[names[0]], label=labels[names[0]])
        if share:
            lim, peak = float(limits[j]), float(np.abs(v0[:, j]).max())
            if lim <= LIMIT_DRAWN * peak:
                for sign in (-1, 1):
                    ax.axhline(sign * lim, color="0.3", ls="--", lw=1, label="effort limit")
            sx, top = axes[j, -1], 1.0
            for n in names[::-1]:  # the first run, of the first column, on top
                frac = np.abs(np.asarray(getattr(runs[n], field))[:, j]) / lim
                sx.plot(runs[n].t, frac, color=colours[n], lw=0.9, label=labels[n])
                top = max(top, float(frac.max()))
            sx.axhline(1.0, color="0.3", ls="--", lw=1.2, label="effort limit")
            sx.set_ylim(0.0, 1.08 * top)
            sx.set_ylabel(f"|{symbol}| / limit [-]")
            sx.grid(True)
        ax.set_ylabel(f"{symbol} [{unit}]")
        ax.grid(True)
        for n in names[1:]:
            run = runs[n]
            other = np.interp(first.t, run.t, np.asarray(getattr(run, field))[:, j])
            axes[j, 1].plot(first.t, other - v0[:, j], color=colours[n], label=labels[n])
        if ndata == 2:
            axes[j, 1].set_ylabel(f"Δ{symbol} [{unit}]")
            axes[j, 1].grid(True)
    if share:
        axes[0, -1].set_title("share of the effort limit")
    if ndata == 2:
        axes[0, 0].set_title(labels[names[0]])
        axes[0, 1].set_title(f"each other run minus {labels[names[0]]}")
        fig.legend(*axes[0, 1].get_legend_handles_labels(), loc="outside lower center",
                   ncol=min(3, len(names) - 1), title="difference of")  # fmt: skip
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(literal(title))
    return fig


def torque_figure(runs: dict, title: str) -> Figure:
    """Joint torques: the first run's with the effort limits, then the others' differences
    from it (:func:`_first_and_differences`)."""
    first = next(iter(runs.values()))
    nv = first.tau.shape[1]
    rows = [(f"τ{j + 1}", _JOINT_UNITS[j] if j < 4 else "N m") for j in range(nv)]
    return _first_and_differences(runs, "tau", rows, title, limits=first.effort_limit)


def joint_acceleration_figure(runs: dict, title: str) -> Figure:
    """Joint accelerations: the first run's, then the others' differences from it."""
    nv = next(iter(runs.values())).ddq.shape[1]
    rows = [(f"ddq{j + 1}", "m/s²" if j == 2 else "rad/s²") for j in range(nv)]
    return _first_and_differences(runs, "ddq", rows, title)


# ---------------------------------------------------------------------------------------------
# adaptive estimates


@styled
def parameter_estimate_figure(run, names: list[str], model: Robot | None = None) -> Figure:
    """The adaptive estimates pi^(t) (solid) against the plant's true values (dashed, same
    colour), one panel per group of parameters and unit, then the base parameters
    (identifiable combinations) the same way; only those off their true value or their start
    by more than :data:`scara.estimates.SHOWN_FRACTION` of their group's scale (the
    title says how many of how many). The true values come from the plant the run records
    (:func:`scara.estimates.estimate_study`); without it, the estimates alone. Time on a
    log axis: the adaptation (about a second) and the whole run both show."""
    from scara.model import estimates as adaptive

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
        ax.set_title(literal(title), loc="left", fontsize=9.5)
    axes[-1].set_xscale("log")
    if len(t) > 1:
        axes[-1].set_xlim(t[1], t[-1])
    axes[-1].set_xlabel("t [s] (log scale)")
    fig.suptitle(_estimate_title(study, len(names)) + note, fontsize=10.5)
    return fig


def _estimate_panels(run, names, study, model=None) -> list[tuple[str, list[tuple]]]:
    """[(panel title, [(label, estimate (N,), true value or None, marker (t, y) or None)])]:
    the groups of pi in the order of :func:`scara.estimates.parameter_groups`, then the
    base parameters by unit; at most len(palette()) curves per panel (a group with more
    goes on over several panels)."""
    from scara.model import estimates as adaptive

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
        n = len(palette())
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
    for k, ((label, _, true, mark), y, color) in enumerate(zip(curves, values, palette())):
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
        labels.append(literal(label))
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

    from scara.model.estimates import SHOWN_FRACTION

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
