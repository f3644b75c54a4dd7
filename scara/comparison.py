"""All of a study's controller runs side by side: one table, two figures.

The table's columns, from each run's metrics in ``summary.json`` (:func:`rows`):

* RMS, largest and final position error [m], largest orientation error [rad];
* peak torque as a fraction of the effort limit, the largest over the joints [-]; the
  fraction of the run with some joint saturated (commanded above what the plant applied);
* the integral of the squared torque, ``sum_i int tau_i^2 dt`` [N^2 m^2 s] (a proxy for the
  energy the motors spend); the torque variation per second, ``sum_i sum_k |tau_i,k+1 -
  tau_i,k| / T`` [N m/s] (chattering);
* for the robust runs, the fraction of the run outside the boundary layer.

The best value of each column is marked (the smallest; for the boundary-layer fraction none:
it describes the law, it does not rank it).
"""

from __future__ import annotations

from typing import Any

import numpy as np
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
    ("torque_squared_integral", "integral of tau^2", "N^2 m^2 s", None, "min"),
    ("torque_variation_per_s", "torque variation", "N m/s",
     lambda m: sum(m["torque_variation_per_s"]), "min"),
    ("outside_boundary_layer_fraction", "outside boundary layer", "-", None, None),
)  # fmt: skip
#: Okabe and Ito's colour-blind-safe palette, one colour per run in the order of the study.
PALETTE = ("#000000", "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7")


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
    """The table in Markdown, the best value of each column in bold."""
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
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def colours(names: list[str]) -> dict[str, str]:
    """One colour per run, in the order given (the palette repeats beyond eight runs)."""
    return {n: PALETTE[i % len(PALETTE)] for i, n in enumerate(names)}


def error_figure(runs: dict, title: str = "Position error of every controller") -> Figure:
    """The position error of every run against time on one plot, legend outside the data;
    the lower limit of the log axis from the data (the 1st percentile after 0.1 s)."""
    fig = Figure(figsize=(11, 4.8), layout="constrained")
    ax = fig.subplots()
    col = colours(list(runs))
    low = []
    for name, run in runs.items():
        e = np.linalg.norm(run.error()[:, :3], axis=1)
        ax.semilogy(run.t, np.maximum(e, 1e-15), color=col[name], lw=1.3, label=name)
        late = e[run.t >= min(0.1, run.t[-1] / 2)]
        if late.size and np.any(late > 0):
            low.append(np.percentile(late[late > 0], 1))
    if low:
        ax.set_ylim(bottom=0.5 * min(low))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|position error| [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)
    return fig


def bar_figure(control: dict[str, dict]) -> Figure:
    """The table's key columns as bars, one panel per column, runs in the study's colours."""
    table = rows(control)
    keys = [c for c in COLUMNS[:8] if any(r[c[0]] is not None for r in table.values())]
    names = list(table)
    col = colours(names)
    fig = Figure(figsize=(12, 6.5), layout="constrained")
    axes = fig.subplots(2, (len(keys) + 1) // 2, squeeze=False).ravel()
    for ax, (key, header, unit, _, _) in zip(axes, keys):
        values = [table[n][key] or 0.0 for n in names]
        ax.bar(range(len(names)), values, color=[col[n] for n in names])
        ax.set_title(f"{header} [{unit}]", fontsize=10)
        ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=8)
        ax.grid(True, axis="y", alpha=0.3)
        if min(values) > 0 and max(values) / min(values) > 50:
            ax.set_yscale("log")
    for ax in axes[len(keys) :]:
        ax.set_visible(False)
    fig.suptitle("The controllers side by side (smaller is better)")
    return fig
