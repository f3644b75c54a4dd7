"""The figures and the report of ``scara identify`` (:mod:`scara.identification.pipeline`).

:func:`write_figures` draws, from an :class:`~scara.identification.pipeline.Identification`:
the excitation over one period against its unoptimised start, with the joint limits; the
torque measured on each validation path against the identified model's prediction; the base
parameters' errors in standard deviations and their relative standard deviations; the
tracking errors of computed torque on the nominal, identified and true models.
:func:`write_report` writes ``report.md`` and its rendering ``report.html`` (atomically, as
the campaign's report does), every number from the identification's summary.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np
from matplotlib.figure import Figure

from scara.core.io import write_text
from scara.core.numbers import SUPERSCRIPT, number
from scara.motion.identification import excitation
from scara.motion.identification.estimation import WELL_EXCITED
from scara.views.campaign_report import _table
from scara.views.plots import literal, palette, save, styled
from scara.views.text import _CSS, html_page, md_code, md_text

EXCITATION_FIGURE = "figures/excitation.png"
BASE_FIGURE = "figures/base_parameters.png"
TRACKING_FIGURE = "figures/tracking.png"
#: the validation paths in words (a path not listed is named by its key)
PATH_LABELS = {"seed_path": "the seed study's path", "fast_cycle": "the demanding cycle's path"}
#: the computed-torque runs of the tracking comparison: (key, label)
TRACKING_RUNS = (
    ("nominal", "nominal model (does not know the payload)"),
    ("identified", "identified model (with the identified payload)"),
    ("true", "true model (the plant, payload included)"),
)
KIND_WORDS = {"R": "revolute", "P": "prismatic"}


def validation_figure(key: str) -> str:
    """The file (relative to the output folder) of the validation figure of path ``key``."""
    return f"figures/validation_{key}.png"


def path_label(key: str) -> str:
    return PATH_LABELS.get(key, "the path " + key.replace("_", " "))


# ---------------------------------------------------------------------------------------------
# units and numbers


def _kind(model, j: int) -> str:
    return model.joint_kind(j) if model is not None else "R"


def torque_unit(model, j: int) -> str:
    """N m for a revolute joint, N for a prismatic one."""
    return "N" if _kind(model, j) == "P" else "N m"


def position_units(model, j: int) -> tuple[str, str]:
    """(position, velocity) units of joint j."""
    return ("m", "m/s") if _kind(model, j) == "P" else ("rad", "rad/s")


def parameter_unit(name: str, model=None) -> str:
    """The unit of a (base) parameter from its name, the leading term's for a combination:
    ``joint3.m + joint4.m`` kg, ``joint2.mcx`` kg m, ``joint1.Izz`` kg m², an armature kg m²
    (kg on a prismatic joint), ``Fv`` N m s/rad (N s/m), ``Fc`` N m (N); "" if unknown."""
    joint, _, field = name.split()[0].partition(".")
    prismatic = False
    if model is not None and joint in model.joint_names:
        prismatic = model.joint_kind(model.joint_names.index(joint)) == "P"
    if field == "m":
        return "kg"
    if field.startswith("mc"):
        return "kg m"
    if field.startswith("I"):
        return "kg m²"
    if field == "armature":
        return "kg" if prismatic else "kg m²"
    if field == "Fv":
        return "N s/m" if prismatic else "N m s/rad"
    if field == "Fc":
        return "N" if prismatic else "N m"
    return ""


def significant(v: float, digits: int) -> str:
    """``v`` to ``digits`` significant figures, written as :func:`number` writes 3."""
    if digits <= 3 or not math.isfinite(v) or v == 0.0:
        return number(v)
    rounded = float(f"{v:.{digits - 1}e}")
    e = math.floor(math.log10(abs(rounded)))
    if -3 <= e < 4:
        return f"{rounded:.{max(0, digits - 1 - e)}f}"
    return f"{rounded / 10.0**e:.{digits - 1}f} × 10" + str(e).translate(SUPERSCRIPT)


def to_std(v: float, std: float, reference: float | None = None) -> str:
    """``v`` to the digit of its standard deviation's first significant one (at least 3
    significant figures, at most 8): an estimate and its true value then show where they
    differ. ``reference``: the value whose magnitude sets the digits (default ``v``)."""
    ref = v if reference is None else reference
    digits = 3
    if all(math.isfinite(x) for x in (ref, std)) and std > 0 and ref != 0:
        digits = math.floor(math.log10(abs(ref))) - math.floor(math.log10(std)) + 1
    return significant(v, int(min(8, max(3, digits))))


def _percent(fraction: float) -> str:
    return f"{number(100.0 * fraction)} %"


def _share(fraction: float) -> str:
    """A set fraction (a margin, a threshold) as a percentage: ``85 %``."""
    return f"{100.0 * fraction:g} %"


def _mm(metres: float) -> str:
    return f"{number(1e3 * metres)} mm"


def _normalised_error(row: dict[str, Any]) -> float:
    std = float(row.get("std", 0.0))
    return (row["estimate"] - row["true"]) / std if std > 0 else math.nan


def in_std(v: float) -> str:
    """A ratio to a standard deviation: ``+1.47``, ``-0.80``, ``+9600``; ``n/a``."""
    if not math.isfinite(v):
        return "n/a"
    return f"{v:+.2f}" if abs(v) < 100 else ("+" if v > 0 else "") + number(v)


def _wrap(text: str, width: int) -> str:
    return "\n".join(textwrap.wrap(text, width)) or text


# ---------------------------------------------------------------------------------------------
# figures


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
        ax.semilogy(t, np.maximum(e, 1e-15), color=color, ls=ls, lw=lw,
                    label=f"{label}: RMS {_mm(rms)}")  # fmt: skip
        after = e[t > t[0] + 0.1]
        late.append(after[after > 0])
    data = np.concatenate(late) if late else np.zeros(0)
    if data.size:
        ax.set_ylim(0.5 * float(np.percentile(data, 1)), 2.0 * float(data.max()))
    ax.set_ylabel("position error |x_ref − x| [m]\n(log scale)")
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


# ---------------------------------------------------------------------------------------------
# the report


class _Figures:
    """Numbers the figures in order of appearance; only those written are embedded."""

    def __init__(self, folder: Path, listed: list[str] | None) -> None:
        self.folder, self.listed, self.k = folder, listed, 0

    def __call__(self, file: str, caption: str) -> list[str]:
        if self.listed is not None and file not in self.listed:
            return []
        if not (self.folder / file).is_file():
            return []
        self.k += 1
        return [f"![Figure {self.k}]({quote(file)})", "", f"**Figure {self.k}.** {md_text(caption)}",
                ""]  # fmt: skip


def _yes(flag: bool) -> str:
    return "yes" if flag else "**no**"


def _joint_header(model, nv: int) -> list[str]:
    return [f"joint {j + 1} ({KIND_WORDS[_kind(model, j)]})" for j in range(nv)]


def _worst_validation(val: dict[str, Any]) -> tuple[float, str, int] | None:
    worst = None
    for key, v in val.items():
        for j, (rel, moves) in enumerate(zip(v["relative"], v["moves"])):
            if moves and (worst is None or rel > worst[0]):
                worst = (float(rel), key, j)
    return worst


def key_results(result) -> list[str]:
    s = result.summary
    cn = s["condition_number"]
    out = ["## Key results", ""]
    seed, init, opt = cn.get("seed_path"), cn["initial"], cn["optimised"]
    text = "- **Condition number** of the base regressor: "
    if seed is not None:
        text += f"{number(seed)} on the seed study's path, "
    text += f"{number(init)} for the unoptimised excitation and {number(opt)} for the optimised one"
    ratios = []
    if seed is not None:
        ratios.append(f"{number(seed / opt)} times smaller than the seed path's")
    ratios.append(f"{number(init / opt)} times smaller than the start's")
    out.append(text + ": " + " and ".join(ratios) + ".")
    rows = s["base_parameters"]
    poor = [r["name"] for r in rows if not r["well_excited"]]
    z = np.array([_normalised_error(r) for r in rows])
    zf = z[np.isfinite(z)]
    out.append(
        f"- **Base parameters**: {len(rows) - len(poor)} of {len(rows)} well excited "
        f"(relative standard deviation below {_share(WELL_EXCITED)}); "
        f"{int(np.sum(np.abs(zf) <= 3))} of {zf.size} estimates within 3 standard deviations "
        f"of the true value (RMS of the normalised errors {number(float(np.sqrt(np.mean(zf**2))))}"
        ", 1 if the standard deviations are right)."
        if zf.size
        else f"- **Base parameters**: {len(rows) - len(poor)} of {len(rows)} well excited."
    )
    p = s.get("payload_kg")
    if p:
        err = p["estimate"] - p["true"]
        out.append(
            f"- **Payload**: {payload_text(p)} identified, true {number(p['true'])} kg "
            f"(error {number(err)} kg, {number(err / p['std']) if p['std'] > 0 else 'n/a'} std)."
        )
    tr = s.get("tracking")
    if tr:
        parts = [f"{key} model {_mm(tr[key]['rms_position_error_m'])}"
                 for key, _ in TRACKING_RUNS if key in tr]  # fmt: skip
        out.append(
            "- **Tracking** of the seed study's path by computed torque on the plant with the "
            "payload, RMS position error: " + ", ".join(parts) + "."
        )
    worst = _worst_validation(s.get("validation") or {})
    if worst is not None:
        rel, key, j = worst
        out.append(
            f"- **Torque validation**: the worst relative RMS torque error of a moving joint is "
            f"{_percent(rel)} ({md_text(path_label(key))}, joint {j + 1})."
        )
    c = s["consistency"]
    out.append(
        "- **Physical consistency**: "
        + ("every sign check holds" if c["all_checks_hold"] else "**a sign check fails**")
        + "; "
        + (
            "a physically consistent full parameter set reproduces the estimate "
            "([identified.urdf](identified.urdf))."
            if c["reconstruction"]["consistent"]
            else "**no physically consistent full parameter set reproduces the estimate**."
        )
    )
    return out + [""]


def payload_text(p: dict[str, Any]) -> str:
    """``2.9995 ± 6.01 × 10⁻⁴ kg``: the payload estimate to the digit of its std."""
    return f"{to_std(p['estimate'], p['std'])} ± {number(p['std'])} kg"


def _excitation_section(result, fig: _Figures) -> list[str]:
    s, model = result.summary, result.model
    e = s["excitation"]
    ex = e["excitation"]
    nv = model.model.nv
    period = 1.0 / ex["base_frequency_hz"]
    cn = s["condition_number"]
    m = e.get("margins", excitation.DEFAULT_MARGINS)
    out = [
        "## Excitation",
        "",
        f"Each joint follows a finite Fourier series of {ex['harmonics']} harmonics of "
        f"{number(ex['base_frequency_hz'])} Hz (period {number(period)} s, bandwidth "
        f"{number(ex['harmonics'] * ex['base_frequency_hz'])} Hz), run for "
        f"{number(ex['duration_s'])} s ({number(ex['duration_s'] / period)} periods), starting "
        "and ending at rest. Its coefficients minimise the condition number of the base "
        "regressor within the design limits: "
        f"{_share(m['position'])} of each joint range (about its middle), "
        f"{_share(m['velocity'])} of the velocity limits and {_share(m['effort'])} of the "
        "effort limits (the model's torque, without payload). The optimiser (SLSQP) ran "
        f"{e['iterations']} iterations in {number(e['seconds'])} s and "
        + ("converged" if e["converged"] else "**did not converge**")
        + f" ({md_text(e['message'])}).",
        "",
    ]
    rows = []
    if cn.get("seed_path") is not None:
        rows.append(["the seed study's path (100 Hz samples)", number(cn["seed_path"])])
    rows += [
        ["the unoptimised start", number(cn["initial"])],
        ["the optimised excitation", number(cn["optimised"])],
    ]
    out += [_table(["trajectory", "condition number"], rows, numeric_from=1), ""]
    lim = e["limits_used"]
    words = {"position": "joint range", "velocity": "velocity limit", "effort": "effort limit"}
    table = [
        [f"{md_text(words.get(k, k))} (design limit {_share(m[k])})" if k in m
         else md_text(words.get(k, k)),
         *(_percent(v) if v < 1.0 else f"**{_percent(v)}**" for v in lim[k])]
        for k in lim
    ]  # fmt: skip
    grid = excitation.SAMPLES_PER_PERIOD_OF_TOP_HARMONIC * ex["harmonics"]
    out += [
        "Fraction of each URDF limit the optimised excitation uses, on one period sampled at "
        f"1 kHz (the design checks its limits on {grid} samples per period, so a design limit "
        "can be passed slightly between them; a URDF limit passed is in bold):",
        "",
        _table(["limit", *_joint_header(model, nv)], table, numeric_from=1),
        "",
    ]
    out += fig(
        EXCITATION_FIGURE,
        f"The excitation over one period ({number(period)} s): joint positions, velocities and "
        "the model's torque, the optimised trajectory (solid) against the unoptimised start "
        "(dashed), with the URDF limits (solid black) and the design limits (dotted).",
    )
    return out


def _measurement_section(result) -> list[str]:
    s, model = result.summary, result.model
    m = s["measurement"]
    o = s.get("options", {})
    dt = float(o.get("dt", 1e-3))
    nv = model.model.nv
    noise = [f"{number(m['torque_noise'] * model.effort_limit[j])} {torque_unit(model, j)}"
             for j in range(nv)]  # fmt: skip
    counts = m.get("counts")
    gains = ", ".join(f"{md_text(k)} = {v:g}" for k, v in m.get("gains", {}).items())
    rows = [
        ["encoder counts per motor revolution", "none (no quantisation)" if counts is None
         else str(counts)],
        ["position noise (white, std)", f"{number(m['position_noise'])} rad or m"],
        ["torque noise (white, std)", f"{_share(m['torque_noise'])} of the effort limit: "
         + ", ".join(noise)],
        ["velocity filter cut-off", "none" if m.get("velocity_cutoff") is None
         else f"{number(m['velocity_cutoff'])} Hz"],
        ["delay", f"{m['delay']} control period{'s' * (m['delay'] != 1)} "
         f"({number(m['delay'] * dt * 1e3)} ms)"],
        ["control period", f"{number(dt * 1e3)} ms"],
        ["noise seed", str(m["seed"])],
    ]  # fmt: skip
    for key, steps in m.get("saturated_steps", {}).items():
        what = "with the payload" if key.endswith("payload") else "without payload"
        rows.append([f"steps with the torque command saturated, {what} (per joint)",
                     ", ".join(str(k) for k in steps)])  # fmt: skip
    payload = o.get("payload", 0)
    second = (
        f" A second experiment repeats the excitation with an unknown {number(payload)} kg "
        "payload on the plant."
        if payload
        else ""
    )
    return [
        "## Measurement",
        "",
        "The excitation runs on the simulated plant in closed loop (computed torque on the "
        f"nominal model, {gains}), with the sensor model between them. The log keeps what a "
        "real controller has: the measured joint positions and the torque from the motor "
        "currents." + second,
        "",
        _table(["sensor setting", "value"], rows),
        "",
    ]


def _estimation_section(result, fig: _Figures) -> list[str]:
    s, model = result.summary, result.model
    e = s["estimation"]
    nv = model.model.nv
    dt = float(s.get("options", {}).get("dt", 1e-3))
    units = [torque_unit(model, j) for j in range(nv)]
    out = [
        "## Estimation",
        "",
        f"Positions and torque through a zero-phase Butterworth low-pass filter at "
        f"{number(e['cutoff_hz'])} Hz, velocities and accelerations by central differences, "
        f"every {e['decimation']}th sample kept ({number(e['decimation'] * dt * 1e3)} ms "
        f"apart): {e['rows']} equations used, {e['outliers']} dropped as outliers"
        + (
            f", {e['slow_equations']} left out as too slow for the Coulomb model"
            if e.get("slow_equations")
            else ""
        )
        + ". Weighted "
        f"least squares (condition number of the weighted regressor {number(e['condition_number'])}); "
        + ("Coulomb friction identified." if e.get("coulomb") else "no Coulomb friction term."),
        "",
        _table(
            ["", *_joint_header(model, nv)],
            [
                ["residual std σ", *(f"{number(v)} {u}" for v, u in zip(e["sigma"], units))],
                ["residual RMS", *(f"{number(v)} {u}" for v, u in zip(e["residual_rms"], units))],
            ],
            numeric_from=1,
        ),
        "",
        "Each base parameter is the combination of standard parameters it is (its unit: the "
        "leading term's). Estimate and true value are shown to the digit of the standard "
        f"deviation; poorly excited (relative standard deviation ≥ {_share(WELL_EXCITED)}) "
        "in bold.",
        "",
    ]
    table = []
    for r in s["base_parameters"]:
        name = md_code(r["name"])
        if not r["well_excited"]:
            name = f"**{name}** (poorly excited)"
        z = _normalised_error(r)
        table.append([
            name, parameter_unit(r["name"], model),
            to_std(r["true"], r["std"], r["estimate"]), to_std(r["estimate"], r["std"]),
            number(r["std"]), _percent(r["rel_std"]), in_std(z),
        ])  # fmt: skip
    header = ["base parameter", "unit", "true", "estimate", "std", "relative std",
              "(estimate − true) / std"]  # fmt: skip
    out += [_table(header, table, numeric_from=2), ""]
    out += fig(
        BASE_FIGURE,
        "The base parameters: left, each estimate's error in its standard deviations, "
        "(estimate − true) / std, with the ±1 and ±3 bands; right, its relative standard "
        f"deviation on a log scale, poorly excited at {_share(WELL_EXCITED)} and above "
        "(open squares, italic names).",
    )
    return out


def _failed_within_noise(checks: list[dict[str, Any]], std: dict[str, float]) -> str:
    """A sentence on the failed checks whose estimate is within 3 std of the bound."""
    near = [md_code(ck["parameter"]) for ck in checks if not ck["holds"]
            and std.get(ck["parameter"], 0.0) > 0
            and abs(ck["value"]) < 3.0 * std[ck["parameter"]]]  # fmt: skip
    if not near:
        return ""
    return (
        f" The estimate of {', '.join(near)} is within 3 standard deviations of the bound: "
        "the data do not tell its sign."
    )


def _consistency_section(result) -> list[str]:
    c = result.summary["consistency"]
    r = c["reconstruction"]
    std = {row["name"]: row["std"] for row in result.summary["base_parameters"]}

    def ratio(ck: dict[str, Any]) -> str:
        sd = std.get(ck["parameter"], 0.0)
        return in_std(ck["value"] / sd) if sd > 0 else "n/a"

    rows = [[md_text(ck["check"]), md_code(ck["parameter"]), number(ck["value"]), ratio(ck),
             _yes(ck["holds"])] for ck in c["checks"]]  # fmt: skip
    eig = ", ".join(number(v) for v in r["min_pseudo_inertia_eigenvalue"])
    verdict = (
        "A physically consistent full parameter set (every link's pseudo-inertia positive "
        "definite, armatures and friction non-negative) reproduces the identified base "
        "parameters"
        if r["consistent"]
        else "**No physically consistent full parameter set reproducing the identified base "
        "parameters was found**"
    )
    return [
        "## Physical consistency",
        "",
        "The sign checks the base combinations determine: "
        + ("all hold." if c["all_checks_hold"] else "**some fail**.")
        + _failed_within_noise(c["checks"], std),
        "",
        _table(
            ["check", "base parameter", "estimate", "estimate / std", "holds"], rows, numeric_from=2
        ),  # fmt: skip
        "",
        (
            f"{verdict}: the parameters closest to the nominal URDF's, written as "
            "[identified.urdf](identified.urdf)."
            if r["consistent"]
            else f"{verdict} (the closest found is not physical: no identified.urdf is written, "
            "and the tracking comparison has no identified model)."
        )
        + " Largest relative base residual "
        f"{number(r['base_residual'])}; smallest eigenvalue of each link's pseudo-inertia "
        f"{eig}; optimiser: {md_text(r['message'])}.",
        "",
    ]


def _payload_section(result) -> list[str]:
    p = result.summary.get("payload_kg")
    if not p:
        return ["## Payload", "", "No payload experiment (payload 0).", ""]
    axes = "xyz"
    offsets = [f"{a}: {_mm(v)}" for a, v in zip(axes, p.get("com_offset_m") or []) if v is not None]
    hidden = [a for a in axes if a not in p.get("observable", [])]
    err = p["estimate"] - p["true"]
    out = [
        "## Payload",
        "",
        f"From the change of the base parameters between the experiments without and with the "
        f"payload: {payload_text(p)} (true {number(p['true'])} kg; error {number(err)} kg, "
        f"{number(err / p['std']) if p['std'] > 0 else 'n/a'} std).",
    ]
    if offsets:
        out.append(
            "Offset of its centre of mass from the end-effector frame: " + ", ".join(offsets)
            + (f" ({', '.join(hidden)}: not observable from the base parameters)" if hidden
               else "") + "."
        )  # fmt: skip
    return out + [""]


def _validation_section(result, fig: _Figures) -> list[str]:
    s, model = result.summary, result.model
    val = s.get("validation") or {}
    out = ["## Validation", ""]
    if not val:
        return out + ["No validation path.", ""]
    out += [
        "The torque the identified model predicts along other paths, logged like the "
        "excitation (same sensors, its own noise) and filtered like it, against the measured "
        "torque.",
        "",
    ]
    for key, v in val.items():
        span = ""
        if key in result.validations:
            t = np.asarray(result.validations[key]["t"])
            span = f" ({number(float(t[-1] - t[0]))} s)"
        label = path_label(key)
        out += [f"### {md_text(label[0].upper() + label[1:])}{span}", ""]
        rows, joints = [], _joint_header(model, len(v["relative"]))
        for j in range(len(v["relative"])):
            u = torque_unit(model, j)
            rows.append([
                joints[j], f"{number(v['rms_torque_error'][j])} {u}",
                f"{number(v['rms_torque'][j])} {u}", _percent(v["relative"][j]),
                "yes" if v["moves"][j] else "no",
            ])  # fmt: skip
        header = ["joint", "RMS error", "RMS torque", "relative", "moves"]
        out += [_table(header, rows, numeric_from=1), ""]
        out += fig(
            validation_figure(key),
            f"Joint torque along {label}: measured (filtered like the excitation's) and "
            "predicted by the identified model, and their difference below, per joint; the "
            "RMS error in each panel's title.",
        )
    return out


def _tracking_section(result, fig: _Figures) -> list[str]:
    tr = result.summary.get("tracking")
    if not tr:
        return []
    gains = ", ".join(f"{md_text(k)} = {v:g}" for k, v in (tr.get("gains") or {}).items())
    rows = [
        [label, _mm(tr[key]["rms_position_error_m"]), _mm(tr[key]["max_position_error_m"]),
         f"{number(1e3 * tr[key]['max_orientation_error_rad'])} mrad"]
        for key, label in TRACKING_RUNS
        if key in tr
    ]  # fmt: skip
    header = ["model", "RMS position error", "max position error", "max orientation error"]
    out = [
        "## Tracking",
        "",
        "Computed torque along the seed study's path on the plant carrying the payload, with "
        f"the seed study's gains ({gains}), on three models: the nominal one, the identified "
        "one (identified.urdf with the identified payload) and the plant's own.",
        "",
        _table(header, rows, numeric_from=1),
        "",
    ]
    out += fig(
        TRACKING_FIGURE,
        "Position error norm of computed torque along the seed study's path on the plant with "
        "the payload, with the nominal, identified and true models (log scale).",
    )
    return out


def _provenance_section(summary: dict[str, Any]) -> list[str]:
    p = summary.get("provenance")
    if not p:
        return []
    from scara.views.report import _provenance

    try:
        return _provenance(p)
    except (KeyError, TypeError):  # a provenance of another shape: its fields as they are
        rows = [[md_text(k), md_code(v)] for k, v in p.items()]
        return ["## Provenance", "", _table(["what", "value"], rows), ""]


def build_markdown(result, folder: Path) -> str:
    """The report's Markdown (see :func:`write_report`)."""
    s = result.summary
    listed = s.get("figures")
    fig = _Figures(Path(folder), list(listed) if listed is not None else None)
    o = s.get("options", {})
    arm = Path(result.model.urdf_path).name
    out = [
        f"# Identification of the dynamic parameters: {md_text(arm)}",
        "",
        "The arm of the URDF is the simulated plant (the truth) and the nominal model; the "
        "estimator uses only the model's structure. The \"true\" values are the plant's, which "
        f"a real arm would not give. Noise scale {number(float(o.get('noise_scale', 1.0)))}, "
        f"seed {md_text(o.get('seed', 'not recorded'))}.",
        "",
    ]
    out += key_results(result)
    out += _excitation_section(result, fig)
    out += _measurement_section(result)
    out += _estimation_section(result, fig)
    out += _consistency_section(result)
    out += _payload_section(result)
    out += _validation_section(result, fig)
    out += _tracking_section(result, fig)
    timing = s.get("timing")
    if timing:
        words = {"excitation_design_s": "excitation design", "experiments_s": "experiments",
                 "estimation_s": "estimation", "validation_s": "validation and tracking",
                 "total_s": "total"}  # fmt: skip
        rows = [[words.get(k, k), f"{number(v)} s"] for k, v in timing.items()]
        out += ["## Computing time", "", _table(["stage", "time"], rows, numeric_from=1), ""]
    out += _provenance_section(s)
    return "\n".join(out)


def write_report(result, folder: Path) -> None:
    """Write ``folder/report.md`` and its rendering ``folder/report.html`` (atomically);
    the figures :func:`write_figures` wrote into ``folder`` are embedded."""
    import markdown

    folder = Path(folder)
    md = build_markdown(result, folder)
    body = markdown.markdown(md, extensions=["tables"])
    page = html_page(f"SCARA identification: {Path(result.model.urdf_path).name}", body, _CSS)
    write_text(folder / "report.md", md)
    write_text(folder / "report.html", page)
