"""The identification's figures (:func:`write_figures`), from an
:class:`~scara.identification.pipeline.Identification`: the excitation over one period against
its unoptimised start, with the joint limits; the torque measured on each validation path
against the identified model's prediction; the base parameters' errors in standard deviations
and their relative standard deviations; the tracking errors of computed torque on the nominal,
identified and true models.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from scara.core.numbers import number
from scara.motion.identification import excitation
from scara.motion.identification.estimation import WELL_EXCITED
from scara.views.identification.words import (
    BASE_FIGURE,
    EXCITATION_FIGURE,
    KIND_WORDS,
    TRACKING_FIGURE,
    TRACKING_RUNS,
    _kind,
    _mm,
    _normalised_error,
    _percent,
    _share,
    parameter_unit,
    path_label,
    position_units,
    torque_unit,
    validation_figure,
)
from scara.views.plots import literal, palette, save, styled


def _wrap(text: str, width: int) -> str:
    return "\n".join(textwrap.wrap(text, width)) or text


@styled
def excitation_figure(result) -> Figure:
    """Positions, velocities and the model's torque over one period, optimised against the
    unoptimised start, with the URDF limits and the design's (the margins), a column per
    joint."""
    from scara.model import dynamics as dyn
    from scara.motion.identification.regressor import joint_torques, stacked_regressor

    model, design = result.model, result.design
    ex, start = design.excitation, design.initial
    nv = model.model.nv
    t = np.linspace(0.0, ex.period, 1001)
    pi, fc = dyn.parameters(model), model.coulomb_friction
    curves = []
    for traj in (ex, start):
        q, dq, ddq = traj.sample(t)
        W = stacked_regressor(model, np.clip(q, model.q_lower, model.q_upper), dq, ddq)
        curves.append((q, dq, joint_torques(W, pi, dq, fc)))
    m = result.summary["excitation"].get("margins", excitation.DEFAULT_MARGINS)
    mid, half = 0.5 * (model.q_lower + model.q_upper), 0.5 * (model.q_upper - model.q_lower)
    c = palette()
    fig = Figure(figsize=(13.0, 8.2), layout="constrained")
    axes = fig.subplots(3, nv, sharex=True, squeeze=False)
    for j in range(nv):
        pu, vu = position_units(model, j)
        rows = (
            (f"position [{pu}]", 0, (model.q_lower[j], model.q_upper[j]),
             (mid[j] - m["position"] * half[j], mid[j] + m["position"] * half[j])),
            (f"velocity [{vu}]", 1, (-model.velocity_limit[j], model.velocity_limit[j]),
             (-m["velocity"] * model.velocity_limit[j], m["velocity"] * model.velocity_limit[j])),
            (f"model torque [{torque_unit(model, j)}]", 2,
             (-model.effort_limit[j], model.effort_limit[j]),
             (-m["effort"] * model.effort_limit[j], m["effort"] * model.effort_limit[j])),
        )  # fmt: skip
        for ax, (ylabel, k, urdf, margin) in zip(axes[:, j], rows):
            ax.plot(t, curves[1][k][:, j], color=c[1], lw=1.1, ls=(0, (4, 2)),
                    label="unoptimised start")  # fmt: skip
            ax.plot(t, curves[0][k][:, j], color=c[0], lw=1.6, label="optimised excitation")
            for v in urdf:
                if math.isfinite(v):
                    ax.axhline(v, color="0.15", lw=1.2, label="URDF limit")
            for v in margin:
                if math.isfinite(v):
                    ax.axhline(v, color="0.45", lw=1.0, ls=":", label="design limit (margin)")
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
        axes[0, j].set_title(f"joint {j + 1} ({KIND_WORDS[_kind(model, j)]})")
        axes[-1, j].set_xlabel("t [s]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    fig.legend(unique.values(), unique.keys(), loc="outside lower center", ncol=4,
               frameon=False)  # fmt: skip
    fig.suptitle(
        f"Excitation over one period ({ex.period:g} s, {ex.harmonics} harmonics of "
        f"{ex.base_frequency:g} Hz): condition number {number(design.condition_optimised)} "
        f"optimised, {number(design.condition_initial)} at the start\n"
        f"design limits: {_share(m['position'])} of the joint range, "
        f"{_share(m['velocity'])} of the velocity limit, {_share(m['effort'])} of the "
        "effort limit (torque of the model without payload)"
    )
    return fig


@styled
def torque_validation_figure(result, key: str) -> Figure:
    """Measured and predicted torque on one validation path, with the error below, per
    joint."""
    model = result.model
    v = result.validations[key]
    t = np.asarray(v["t"], dtype=float)
    meas, pred = np.asarray(v["measured"]), np.asarray(v["predicted"])
    nv = meas.shape[1]
    c = palette()
    fig = Figure(figsize=(12.0, 2.75 * nv + 1.2), layout="constrained")
    axes = fig.subplots(2 * nv, 1, sharex=True, gridspec_kw={"height_ratios": [2.6, 1.2] * nv})
    for j in range(nv):
        ax, ax_e = axes[2 * j], axes[2 * j + 1]
        unit = torque_unit(model, j)
        ax.plot(t, meas[:, j], color=c[5], lw=4.0, label="measured (filtered)")
        ax.plot(t, pred[:, j], color=c[1], lw=1.0, label="predicted by the identified model")
        ax_e.plot(t, pred[:, j] - meas[:, j], color=c[2], lw=0.7,
                  label="error (predicted − measured)")  # fmt: skip
        err, rms, rel = (v[k][j] for k in ("rms_torque_error", "rms_torque", "relative"))
        still = "" if v["moves"][j] else "; the joint barely moves"
        ax.set_title(
            f"joint {j + 1} ({KIND_WORDS[_kind(model, j)]}): RMS error {number(err)} {unit}, "
            f"{_percent(rel)} of the RMS torque {number(rms)} {unit}{still}",
            loc="left", fontsize=10,
        )  # fmt: skip
        ax.set_ylabel(f"torque [{unit}]")
        ax_e.set_ylabel(f"error [{unit}]")
        for a in (ax, ax_e):
            a.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    handles, labels = [], []
    for a in axes[:2]:
        h, lab = a.get_legend_handles_labels()
        handles += h
        labels += lab
    fig.legend(handles, labels, loc="outside lower center", ncol=3, frameon=False)
    fig.suptitle(
        f"Joint torque along {literal(path_label(key))} ({number(t[-1] - t[0])} s, not used for the "
        "estimation): measured against predicted"
    )
    return fig


@styled
def base_parameter_figure(result) -> Figure:
    """Per base parameter: (estimate − true) / std with the ±1 and ±3 bands (left), and the
    relative standard deviation on a log scale with the well-excited threshold (right);
    the poorly excited ones marked."""
    rows = result.summary["base_parameters"]
    n = len(rows)
    z = np.array([_normalised_error(r) for r in rows])
    rel = np.array([r["rel_std"] for r in rows], dtype=float)
    poor = np.array([not r["well_excited"] for r in rows])
    y = np.arange(n)
    c = palette()
    labels = [literal(_wrap(f"{r['name']} [{parameter_unit(r['name'], result.model)}]", 34))
              for r in rows]  # fmt: skip
    fig = Figure(figsize=(12.0, 1.9 + 0.44 * n), layout="constrained")
    ax_z, ax_r = fig.subplots(1, 2, sharey=True, width_ratios=[1.5, 1.0])
    ax_z.axvspan(-3, 3, color="0.88", zorder=0, label="within ±3 std")
    ax_z.axvspan(-1, 1, color="0.76", zorder=0, label="within ±1 std")
    ax_z.axvline(0.0, color="0.2", lw=1.0, zorder=1, label="true value")
    finite = np.isfinite(z)
    lim = max(4.5, 1.15 * float(np.abs(z[finite]).max())) if finite.any() else 4.5
    markers = {
        False: dict(marker="o", ms=7, color=c[0], ls="none",
                    label=f"well excited (relative std < {_share(WELL_EXCITED)})"),
        True: dict(marker="s", ms=7, mfc="white", mec=c[1], mew=1.8, ls="none",
                   label=f"poorly excited (relative std ≥ {_share(WELL_EXCITED)})"),
    }  # fmt: skip
    for flag, style in markers.items():
        sel = poor == flag
        if sel.any():
            ax_z.plot(z[sel], y[sel], zorder=3, **style)
            ax_r.plot(rel[sel], y[sel], zorder=3, **{**style, "label": None})
    ax_z.set_xlim(-lim, lim)
    ax_z.set_xlabel("estimate error\n(estimate − true) / std [standard deviations]")
    ax_z.set_yticks(y, labels, fontsize=8.5)
    for tick, flag in zip(ax_z.get_yticklabels(), poor):
        if flag:
            tick.set_color(c[1])
            tick.set_fontstyle("italic")
    ax_z.invert_yaxis()
    ax_z.set_title("error of the estimate, in its standard deviations", fontsize=10)
    pos = rel[np.isfinite(rel) & (rel > 0)]
    lo = min(float(pos.min()) if pos.size else WELL_EXCITED, WELL_EXCITED) / 2.5
    hi = max(float(pos.max()) if pos.size else WELL_EXCITED, WELL_EXCITED) * 2.5
    ax_r.set_xscale("log")
    ax_r.set_xlim(lo, hi)
    ax_r.axvspan(WELL_EXCITED, hi, color=c[1], alpha=0.1, zorder=0)
    ax_r.axvline(WELL_EXCITED, color=c[1], lw=1.2, ls="--", zorder=1,
                 label=f"threshold {_share(WELL_EXCITED)}")  # fmt: skip
    ax_r.xaxis.set_major_formatter(lambda v, _pos: f"{100 * v:g} %")
    ax_r.set_xlabel("relative standard deviation\nstd / |estimate| [%] (log scale)")
    ax_r.set_title("how well the excitation determines it", fontsize=10)
    for a in (ax_z, ax_r):
        a.grid(True, axis="x", which="major", alpha=0.3)
        a.set_ylim(n - 0.5, -0.5)
    handles, names = ax_z.get_legend_handles_labels()
    h2, n2 = ax_r.get_legend_handles_labels()
    fig.legend(handles + h2, names + n2, loc="outside lower center", ncol=3, frameon=False,
               fontsize=9)  # fmt: skip
    within = int(np.sum(np.abs(z[finite]) <= 3))
    fig.suptitle(
        f"Base parameters: estimate against the plant's true value ({within} of {int(finite.sum())} "
        f"within ±3 std; {int(poor.sum())} of {n} poorly excited)"
    )
    return fig


def tracking_curves(result) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """key -> (t, position error norm [m]) of the tracking runs present."""
    out = {}
    for key, _ in TRACKING_RUNS:
        run = result.runs.get(f"tracking_{key}")
        if run is not None:
            out[key] = (np.asarray(run.t), np.linalg.norm(run.error()[:, :3], axis=1))
    return out


@styled
def tracking_figure(result) -> Figure:
    """Position error norm of computed torque on the three models (log scale), and below the
    identified model's error less the true model's (linear)."""
    curves = tracking_curves(result)
    c = palette()
    styles = {"nominal": (c[1], "-", 1.2), "identified": (c[0], "-", 2.2),
              "true": (c[2], (0, (3, 2)), 1.2)}  # fmt: skip
    both = "identified" in curves and "true" in curves
    fig = Figure(figsize=(11.0, 6.6 if both else 4.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(2 if both else 1, 1, sharex=True, squeeze=False,
                                      gridspec_kw={"height_ratios": [2.4, 1.0] if both else [1]}
                                      )[:, 0])  # fmt: skip
    ax = axes[0]
    late = []
    for key, label in TRACKING_RUNS:
        if key not in curves:
            continue
        t, e = curves[key]
        color, ls, lw = styles[key]
        rms = float(np.sqrt(np.mean(e**2)))
        ax.plot(t, np.maximum(e, 1e-15), color=color, ls=ls, lw=lw,
                label=f"{label}: RMS {_mm(rms)}")  # fmt: skip
        after = e[t > t[0] + 0.1]
        late.append(after[after > 0])
    data = np.concatenate(late) if late else np.zeros(0)
    scale = "log"
    if data.size:  # whole decades, or linear when the errors span less than one
        from scara.views.plots.errors import error_axis

        high = max(float(np.max(c[1])) for c in curves.values())
        scale = error_axis(ax, 0.5 * float(np.percentile(data, 1)), high)
    ax.set_ylabel("position error |x_ref − x| [m]" + ("\n(log scale)" if scale == "log" else ""))
    if both:
        (t, ei), (_, et) = curves["identified"], curves["true"]
        n = min(len(ei), len(et))
        axes[1].plot(t[:n], 1e3 * (ei[:n] - et[:n]), color=c[3], lw=0.9,
                     label="identified model's error less the true model's")  # fmt: skip
        axes[1].set_ylabel("difference [mm]")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.legend(loc="outside lower center", ncol=1, frameon=False)
    gains = (result.summary.get("tracking") or {}).get("gains") or {}
    g = literal(", ".join(f"{k} = {v:g}" for k, v in gains.items()))
    fig.suptitle(
        "Computed torque along the seed study's path on the plant with the payload: "
        "position error with each model" + (f"\n(gains {g})" if g else "")
    )
    return fig


def write_figures(result, folder: Path) -> list[str]:
    """Write the figures (PNG) into ``folder/figures/``; returns their paths relative to
    ``folder``, in the report's order: the excitation, the base parameters, each validation
    path's torque, and the tracking errors if the comparison ran."""
    folder = Path(folder)
    (folder / "figures").mkdir(parents=True, exist_ok=True)
    made: list[tuple[str, Figure]] = [
        (EXCITATION_FIGURE, excitation_figure(result)),
        (BASE_FIGURE, base_parameter_figure(result)),
    ]
    for key in result.validations:
        made.append((validation_figure(key), torque_validation_figure(result, key)))
    if tracking_curves(result):
        made.append((TRACKING_FIGURE, tracking_figure(result)))
    for rel, fig in made:
        save(fig, folder / rel)
    return [rel for rel, _ in made]
