"""The controller runs: tracking errors, joint torques against the effort limits, joint
accelerations; the first run drawn whole and each other run as its difference from it."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from scara.views.plots.errors import _error_figure
from scara.views.plots.legend import legend_labels, run_colours
from scara.views.plots.style import literal, styled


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
