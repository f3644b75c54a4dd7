"""The adaptive controller's parameter estimates against the plant's true values.

One panel per group of parameters and unit, then the base parameters (the identifiable
combinations); only the estimates that moved or are off their true value are drawn.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from scara.model.robot import Robot
from scara.views.plots.style import literal, palette, styled

MAX_PANELS = 8  # panels per figure; more go on into further figures


def parameter_estimate_figure(run, names: list[str], model: Robot | None = None) -> Figure:
    """The first of :func:`parameter_estimate_figures` (all of them when there is one)."""
    return parameter_estimate_figures(run, names, model)[0]


def parameter_estimate_figures(run, names: list[str], model: Robot | None = None) -> list[Figure]:
    """The adaptive estimates pi^(t) (solid) against the plant's true values (dashed, same
    colour), one panel per group of parameters and unit, then the base parameters
    (identifiable combinations) the same way; only those off their true value or their start
    by more than :data:`scara.estimates.SHOWN_FRACTION` of their group's scale (the
    title says how many of how many). The true values come from the plant the run records
    (:func:`scara.estimates.estimate_study`); without it, the estimates alone. Time on a
    log axis: the adaptation (about a second) and the whole run both show. Every panel is
    shown: :data:`MAX_PANELS` per figure, and as many figures as that takes (each title
    says which panels it holds)."""
    from scara.model import estimates as adaptive

    study = adaptive.estimate_study(run, model)
    panels = _estimate_panels(run, names, study, model)
    if not panels:
        panels = [("no estimate moved or is off its true value", [])]
    title = _estimate_title(study, len(names))
    parts = [panels[i : i + MAX_PANELS] for i in range(0, len(panels), MAX_PANELS)]
    out = []
    for k, part in enumerate(parts):
        first = k * MAX_PANELS + 1
        note = (
            f" (panels {first} to {first + len(part) - 1} of {len(panels)}, figure {k + 1} "
            f"of {len(parts)})"
            if len(parts) > 1
            else ""
        )
        out.append(_estimate_figure(run, part, title + note))
    return out


@styled
def _estimate_figure(run, panels: list, title: str) -> Figure:
    fig = Figure(figsize=(11.5, 2.35 * len(panels) + 1.1), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0])
    t = np.asarray(run.t, dtype=float) - float(run.t[0])
    for ax, (name, curves) in zip(axes, panels):
        _estimate_panel(ax, t, curves)
        ax.set_title(literal(name), loc="left", fontsize=9.5)
    axes[-1].set_xscale("log")
    if len(t) > 1:
        axes[-1].set_xlim(t[1], t[-1])
    axes[-1].set_xlabel("t [s] (log scale)")
    fig.suptitle(title, fontsize=10.5)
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
