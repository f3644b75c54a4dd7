"""All of a study's controller runs side by side: one table, two figures.

The table's columns, from each run's metrics in ``summary.json`` (:func:`rows`):

* RMS, largest and final position error [m], largest orientation error [rad];
* peak torque as a fraction of the effort limit, the largest over the joints [-]; the
  fraction of the run with some joint saturated (commanded above what the plant applied);
* the integral of the squared torque, ``sum_i int tau_i^2 dt`` [N^2 m^2 s] (a proxy for the
  energy the motors spend); the torque variation per second, ``sum_i sum_k |tau_i,k+1 -
  tau_i,k| / T`` [N m/s] (chattering);
* the torque's sign changes per second and the fraction of the run at the torque limit, the
  largest over the joints (:mod:`scara.views.chatter`);
* for the robust runs, the fraction of the run outside the boundary layer.

The best value of each column is marked (the smallest; for the boundary-layer fraction none:
it describes the law, it does not rank it).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from scara.views import plots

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
    ("torque_squared_integral", "integral of tau^2", "N^2 m^2 s", None, "min"),
    ("torque_variation_per_s", "torque variation", "N m/s",
     lambda m: sum(m["torque_variation_per_s"]), "min"),
    ("torque_sign_changes_per_s", "sign changes", "1/s",
     lambda m: max(m["torque_sign_changes_per_s"]), "min"),
    ("time_at_limit_fraction", "time at limit", "-",
     lambda m: max(m["time_at_limit_fraction"]), "min"),
    ("outside_boundary_layer_fraction", "outside boundary layer", "-", None, None),
)  # fmt: skip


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
    the other runs' in grey, one log axis for all (its lower limit from the data,
    :func:`scara.plots.log_lower_limit`); each panel titled with the run in words
    (:func:`scara.plots.legend_labels`)."""
    col = colours(list(runs))
    labels = {n: plots.literal(label) for n, label in plots.legend_labels(runs).items()}
    curves = {n: (r.t, np.linalg.norm(r.error()[:, :3], axis=1)) for n, r in runs.items()}
    ncols = 1 if len(runs) < 3 else 2
    nrows = -(-len(runs) // ncols)
    fig = Figure(figsize=(6.0 * ncols + 1.0, 1.75 * nrows + 1.0), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)
    for ax, name in zip(axes.ravel(), curves):
        for other, (t, e) in curves.items():
            mine = other == name
            ax.semilogy(t, np.where(e > 0, e, np.nan), color=col[other] if mine else "0.82",
                        lw=1.6 if mine else 0.8, zorder=3 if mine else 2)  # fmt: skip
        ax.set_title(labels[name], loc="left", color=col[name])
        ax.grid(True, which="major")
    for ax in axes.ravel()[len(runs) :]:
        ax.set_visible(False)
    low = plots.log_lower_limit(curves.values())
    high = max(float(np.max(e)) for _, e in curves.values())
    if low is not None and high > low:
        axes[0, 0].set_ylim(low, 2.0 * high)
    for ax in axes[:, 0]:
        ax.set_ylabel("|position error| [m]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{plots.literal(title)} (grey: the other runs)")
    return fig


@plots.styled
def bar_figure(control: dict[str, dict]) -> Figure:
    """The table's ranked columns as bars, one panel per column, runs in the study's colours
    and named once, in words, in a legend (:func:`scara.plots.legend_labels` of each run's
    controller and gains in ``control``)."""
    table = rows(control)
    keys = [
        c for c in COLUMNS if c[4] == "min" and any(r[c[0]] is not None for r in table.values())
    ]
    names = list(table)
    col = colours(names)
    labels = plots.legend_labels(control)
    ncols = max(1, (len(keys) + 1) // 2)
    fig = Figure(figsize=(max(13.0, 3.25 * ncols), 6.8), layout="constrained")
    axes = fig.subplots(2, ncols, squeeze=False).ravel()
    for ax, (key, header, unit, _, _) in zip(axes, keys):
        values = [table[n][key] or 0.0 for n in names]
        bars = ax.bar(range(len(names)), values, color=[col[n] for n in names])
        for bar, n in zip(bars, names):
            bar.set_label(plots.literal(labels[n]))
        ax.set_title(f"{header} [{unit}]".replace("^2", "²"))
        ax.set_xticks([])
        ax.grid(True, axis="y")
        if max(values) == 0.0:
            ax.set_yticks([])
            ax.text(0.5, 0.5, "0 for every run", ha="center", va="center", color="0.35",
                    transform=ax.transAxes)  # fmt: skip
        elif min(values) > 0 and max(values) / min(values) > 50:
            ax.set_yscale("log")
    for ax in axes[len(keys) :]:
        ax.set_visible(False)
    handles, texts = axes[0].get_legend_handles_labels()
    fig.legend(handles, texts, loc="outside lower center", ncol=4)
    fig.suptitle("The controllers side by side (smaller is better)")
    return fig
