"""The CLIK runs: each scheme's tracking errors and the manipulability along its run."""

from __future__ import annotations

from matplotlib.figure import Figure

from scara.views.plots.errors import _error_figure
from scara.views.plots.legend import legend_labels, run_colours
from scara.views.plots.style import literal, styled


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
