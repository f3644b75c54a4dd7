"""Tracking errors on a log scale over whole decades taken from the data (linear when the
data span less than a decade).

The one figure of position and orientation errors that the CLIK and the controller runs
share (:func:`scara.views.plots.clik.clik_error_figure`,
:func:`scara.views.plots.control.control_error_figure`); a curve that coincides with one
drawn before it is drawn thinner, on top.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from matplotlib.figure import Figure

from scara.views.plots.style import literal, styled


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


def error_axis(ax, low: float | None, high: float) -> str:
    """Scale ``ax`` for errors from ``low`` (:func:`log_lower_limit`) to ``high``: a log axis
    from the decade below ``low`` to the decade above ``high`` when the data span at least a
    decade (so every decade is labelled), else a linear axis from 0 (a log axis over less
    than a decade has one or two tick labels). Returns the scale, "log" or "linear"."""
    if low is not None and high > 0 and high / low >= 10.0:
        ax.set_yscale("log")
        ax.set_ylim(10.0 ** np.floor(np.log10(low)), 10.0 ** np.ceil(np.log10(high)))
        ax.grid(True, which="minor", alpha=0.2)
        return "log"
    ax.set_yscale("linear")
    ax.set_ylim(0.0, 1.08 * high if high > 0 else 1.0)
    return "linear"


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
    """Position error norm and |phi error| of several runs (a log scale from the data's
    decades, or linear when they span less than a decade: :func:`error_axis`); curves:
    name -> (t, position error (N,), phi error (N,))."""
    fig = Figure(figsize=(10.5, 6), layout="constrained")
    ax_p, ax_o = fig.subplots(2, 1, sharex=True)
    drawn: dict = {ax_p: [], ax_o: []}  # (curve, width) per axis, to spot coinciding curves
    for name, (t, ep, ephi) in curves.items():
        for ax, e in ((ax_p, ep), (ax_o, ephi)):
            y = np.abs(np.asarray(e, dtype=float))
            lw = _width_over(y, drawn[ax])
            drawn[ax].append((y, lw))
            ax.plot(t, np.where(y > 0, y, np.nan), color=colours[name], lw=lw,
                    label=literal(labels[name]))  # fmt: skip
    for ax, k, what in ((ax_p, 1, "|position error| [m]"), (ax_o, 2, "|phi error| [rad]")):
        low = log_lower_limit((c[0], c[k]) for c in curves.values())
        high = max(float(np.nanmax(np.abs(c[k]), initial=0.0)) for c in curves.values())
        error_axis(ax, low, high)
        ax.set_ylabel(what)
        ax.grid(True, which="major")
    ax_o.set_xlabel("t [s]")
    if len(curves) > 1:
        fig.legend(*ax_p.get_legend_handles_labels(), loc="outside lower center",
                   ncol=min(3, len(curves)))  # fmt: skip
    fig.suptitle(literal(title))
    return fig
