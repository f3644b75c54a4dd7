"""All of a study's controller runs side by side: one table, two figures.

The table's columns, from each run's metrics in ``summary.json`` (:func:`rows`):

* RMS, largest and final position error [m], largest orientation error [rad];
* peak torque as a fraction of the effort limit, the largest over the joints [-]; the
  fraction of the run with some joint saturated (commanded above what the plant applied);
* the torque effort normalised by the effort limits, ``sum_i int (tau_i / tau_max,i)^2 dt``
  [s] (a proxy for the energy the motors spend, with the quill's force and the revolute
  joints' torques each a fraction of its own limit, so that they add up); the torque
  variation per second as a fraction of the limits, ``sum_i sum_k |tau_i,k+1 - tau_i,k| /
  (tau_max,i T)`` [1/s] (chattering);
* the torque's sign changes per second and the fraction of the run at the torque limit, the
  largest over the joints (:mod:`scara.views.chatter`);
* for the robust runs, the fraction of the run outside the boundary layer.

The best value of each column is marked (the smallest; for the boundary-layer fraction none:
it describes the law, it does not rank it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from scara.views import plots

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: (key, header, unit, how to get it from a run's metrics, rank: "min" or None)
COLUMNS: tuple[tuple[str, str, str, Any, str | None], ...] = (
    ("rms_position_error_m", "RMS position error", "m", None, "min"),
    ("max_position_error_m", "max position error", "m", None, "min"),
    ("final_position_error_m", "final position error", "m", None, "min"),
    ("max_orientation_error_rad", "max orientation error", "rad", None, "min"),
    ("peak_torque_fraction", "peak torque / limit", "-",
     lambda m: max(m["peak_torque_fraction_of_limit"]), "min"),
    ("saturated_fraction", "time saturated", "-",
     lambda m: max(m.get("saturated_fraction", [0.0])), "min"),
    ("normalized_effort_s", "effort, sum of int (tau/tau_max)^2", "s", None, "min"),
    ("torque_variation_per_s", "torque variation / limit", "1/s",
     lambda m: _per_limit(m["torque_variation_per_s"], m["effort_limit"]), "min"),
    ("torque_sign_changes_per_s", "sign changes", "1/s",
     lambda m: max(m["torque_sign_changes_per_s"]), "min"),
    ("time_at_limit_fraction", "time at limit", "-",
     lambda m: max(m["time_at_limit_fraction"]), "min"),
    ("outside_boundary_layer_fraction", "outside boundary layer", "-", None, None),
)  # fmt: skip


def _per_limit(values, limits) -> float | None:
    """sum_i values_i / limits_i: each joint's quantity as a fraction of its effort limit
    (N m and N never added); None when a limit is not a finite positive number."""
    v, lim = np.asarray(values, dtype=float), np.asarray(limits, dtype=float)
    if v.shape != lim.shape or not np.all(np.isfinite(lim) & (lim > 0)):
        return None
    return float(np.sum(v / lim))


def rows(control: dict[str, dict]) -> dict[str, dict[str, float | None]]:
    """``{run: {column key: value or None}}`` from ``summary["control"]``."""
    out: dict[str, dict[str, float | None]] = {}
    for name, m in control.items():
        row: dict[str, float | None] = {}
        for key, _, _, get, _ in COLUMNS:
            try:
                value = get(m) if get is not None else m.get(key)
            except (KeyError, ValueError, TypeError):
                value = None
            row[key] = None if value is None else float(value)
        out[name] = row
    return out


def best(table: dict[str, dict[str, float | None]]) -> dict[str, list[str]]:
    """Column key -> the runs with the best (smallest) value, ties included, for the ranked
    columns."""
    out = {}
    for key, _, _, _, rank in COLUMNS:
        values = {n: r[key] for n, r in table.items() if r[key] is not None}
        if rank == "min" and values:
            low = min(values.values())
            out[key] = [n for n, v in values.items() if v == low]
    return out


def markdown(control: dict[str, dict]) -> list[str]:
    """The table in Markdown, the best value of each column in bold; the run names as text
    (:func:`scara.campaign.report.md_text`)."""
    from scara.views.text import md_text

    table = rows(control)
    top = best(table)
    keys = [c for c in COLUMNS if any(r[c[0]] is not None for r in table.values())]
    header = "| run | " + " | ".join(f"{h} [{u}]" for _, h, u, _, _ in keys) + " |"
    lines = [header, "|" + "---|" * (len(keys) + 1)]
    for name, r in table.items():
        cells = []
        for key, *_ in keys:
            v = r[key]
            text = "" if v is None else f"{v:.3g}"
            cells.append(f"**{text}**" if name in top.get(key, []) else text)
        lines.append(f"| {md_text(name)} | " + " | ".join(cells) + " |")
    return lines


def colours(names: list[str]) -> dict[str, str]:
    """One colour per run (:func:`scara.plots.run_colours`: its place in the study)."""
    return plots.run_colours(names)


@plots.styled
def error_figure(runs: dict, title: str = "Position error of every controller") -> Figure:
    """Small multiples: one panel per run, its position error against time in its colour over
    the other runs' in grey, one axis for all (log over the data's whole decades, linear
    when they span less than one: :func:`scara.views.plots.error_axis`); each panel titled
    with the run in words (:func:`scara.plots.legend_labels`)."""
    col = colours(list(runs))
    labels = {n: plots.literal(label) for n, label in plots.legend_labels(runs).items()}
    curves = {n: (r.t, np.linalg.norm(r.error()[:, :3], axis=1)) for n, r in runs.items()}
    ncols = 1 if len(runs) < 3 else 2
    nrows = -(-len(runs) // ncols)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0 * ncols + 1.0, 1.75 * nrows + 1.0), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)
    for ax, name in zip(axes.ravel(), curves):
        for other, (t, e) in curves.items():
            mine = other == name
            ax.plot(t, np.where(e > 0, e, np.nan), color=col[other] if mine else "0.82",
                    lw=1.6 if mine else 0.8, zorder=3 if mine else 2)  # fmt: skip
        ax.set_title(labels[name], loc="left", color=col[name])
        ax.grid(True, which="major")
    for ax in axes.ravel()[len(runs) :]:
        ax.set_visible(False)
    low = plots.log_lower_limit(curves.values())
    high = max(float(np.max(e)) for _, e in curves.values())
    plots.error_axis(axes[0, 0], low, high)  # the axes share y: one scale for all
    for ax in axes[:, 0]:
        ax.set_ylabel("|position error| [m]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{plots.literal(title)} (grey: the other runs)")
    return fig


#: how each family of columns is drawn: errors on a log axis over whole decades (they differ
#: by orders of magnitude between controllers), fractions of a whole on 0..1, the rest linear
#: from zero; every bar carries its value
FAMILIES = {"m": "log", "rad": "log", "-": "fraction"}


@plots.styled
def bar_figure(control: dict[str, dict]) -> Figure:
    """The table's ranked columns as bars, one panel per column, runs in the study's colours
    and named once, in words, in a legend (:func:`scara.plots.legend_labels` of each run's
    controller and gains in ``control``). One axis kind per family of panels
    (:data:`FAMILIES`), each bar labelled with its value; smaller is better in every panel."""
    table = rows(control)
    keys = [
        c for c in COLUMNS if c[4] == "min" and any(r[c[0]] is not None for r in table.values())
    ]
    names = list(table)
    col = colours(names)
    labels = plots.legend_labels(control)
    ncols = max(1, (len(keys) + 1) // 2)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(max(13.0, 3.25 * ncols), 6.8), layout="constrained")
    axes = fig.subplots(2, ncols, squeeze=False).ravel()
    for ax, (key, header, unit, _, _) in zip(axes, keys):
        values = np.array([np.nan if table[n][key] is None else table[n][key] for n in names])
        ax.set_title(f"{header} [{unit}]".replace("^2", "²").replace("tau", "τ"), fontsize=10)
        ax.set_xticks([])
        per_joint = _joint_efforts(control, names) if key == "normalized_effort_s" else None
        if per_joint is not None:  # the sum is the quill's gravity: show each joint apart
            _joint_panel(ax, per_joint, [col[n] for n in names])
            ax.set_title("effort per joint, ∫ (τᵢ/τmax,ᵢ)² dt [s]", fontsize=10)
            continue
        _bar_panel(ax, values, FAMILIES.get(unit, "linear"), [col[n] for n in names])
        for bar, n in zip(ax.patches, names):
            bar.set_label(plots.literal(labels[n]))
        if np.all(values[np.isfinite(values)] == 0.0):
            ax.text(0.5, 0.5, "0 for every run", ha="center", va="center", color="0.35",
                    transform=ax.transAxes)  # fmt: skip
    for ax in axes[len(keys) :]:
        ax.set_visible(False)
    handles, texts = axes[0].get_legend_handles_labels()
    fig.legend(handles, texts, loc="outside lower center", ncol=4)
    fig.suptitle("The controllers side by side: smaller is better in every panel")
    return fig


def _bar_panel(ax, values: np.ndarray, kind: str, colors: list[str]) -> None:
    """One panel's bars: ``kind`` "log" (whole decades around the positive values, at least
    one), "fraction" (0 to 1, or to the largest value above 1) or "linear" (from 0); each bar
    labelled with its value (a missing one with "n/a")."""
    from scara.core.numbers import number

    finite = values[np.isfinite(values)]
    positive = finite[finite > 0]
    if kind == "log" and positive.size:
        lo = 10.0 ** np.floor(np.log10(positive.min()))
        hi = 10.0 ** np.ceil(np.log10(4.0 * positive.max()))  # room for the labels
        if hi / lo < 10.0:
            hi = lo * 10.0
        ax.set_yscale("log")
        ax.set_ylim(lo, hi)
        base = lo
    else:
        top = max(float(finite.max()) if finite.size else 0.0, 1.0 if kind == "fraction" else 0.0)
        ax.set_ylim(0.0, 1.25 * top if top > 0 else 1.0)
        base = 0.0
    heights = np.where(np.isfinite(values), values, base) - base
    bars = ax.bar(range(len(values)), heights, bottom=base, color=colors)
    ax.grid(True, axis="y", which="major")
    if finite.size and np.all(finite == 0.0):
        return  # "0 for every run" says it once
    for bar, v in zip(bars, values):
        text = "n/a" if not np.isfinite(v) else number(float(v))
        top = bar.get_y() + bar.get_height()
        ax.annotate(text, (bar.get_x() + bar.get_width() / 2, top), xytext=(0, 2),
                    textcoords="offset points", ha="center", va="bottom", rotation=90,
                    fontsize=7, color="0.25")  # fmt: skip


def _joint_efforts(control: dict[str, dict], names: list[str]) -> np.ndarray | None:
    """(runs, joints) int (tau_i / tau_max,i)^2 dt [s] from each run's per-joint integral and
    effort limits, or None when a run lacks them."""
    out = []
    for n in names:
        m = control[n]
        try:
            sq = np.asarray(m["torque_squared_integral_per_joint"], dtype=float)
            limit = np.asarray(m["effort_limit"], dtype=float)
        except (KeyError, TypeError, ValueError):
            return None
        if sq.shape != limit.shape or not np.all(np.isfinite(limit) & (limit > 0)):
            return None
        out.append(sq / limit**2)
    return np.array(out) if out else None


def _joint_panel(ax, effort: np.ndarray, colors: list[str]) -> None:
    """Grouped bars: a group per joint, a bar per run in its colour, on a log axis over whole
    decades (the quill's, which holds the load against gravity, is orders above the rest)."""
    n_runs, n_joints = effort.shape
    width = 0.8 / n_runs
    positive = effort[np.isfinite(effort) & (effort > 0)]
    lo = 10.0 ** np.floor(np.log10(positive.min())) if positive.size else 1e-3
    hi = 10.0 ** np.ceil(np.log10(positive.max())) if positive.size else 1.0
    for i, color in enumerate(colors):
        x = np.arange(n_joints) + (i - (n_runs - 1) / 2) * width
        ax.bar(x, np.where(effort[i] > 0, effort[i], np.nan) - lo, bottom=lo, width=width,
               color=color)  # fmt: skip
    ax.set_yscale("log")
    ax.set_ylim(lo, max(hi, 10.0 * lo))
    ax.set_xticks(range(n_joints), [f"joint {k + 1}" for k in range(n_joints)])
    ax.grid(True, axis="y", which="major")
