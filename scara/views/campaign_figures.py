"""Figures of a Monte-Carlo campaign: the spread of each metric per run, the distribution of
the RMS position error, and the error against the sampled parameter it depends on most.

Rows are the campaign's table (:func:`scara.campaign.runner.run_campaign`): one dict per
(sample, run). A row "has" a metric when its value is a finite number: ``ok`` and
``saturated-out`` rows do, ``diverged`` and ``error`` rows do not and are left out (the
captions say how many). Each run keeps one colour (Okabe-Ito) in every figure.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import matplotlib
import numpy as np
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from scara.core.errors import InputError
from scara.core.numbers import SUPERSCRIPT
from scara.core.stats import MIN_CORRELATION_SAMPLES, rank_correlation, supported
from scara.views.plots import literal, run_colours, save, styled

Row = dict[str, Any]


class Metric(NamedTuple):
    """A metric column: its name in words and its SI unit (or what it is a fraction of)."""

    title: str
    unit: str


METRICS: dict[str, Metric] = {
    "rms_position_error_m": Metric("RMS position error", "m"),
    "settled_max_position_error_m": Metric(
        "max position error after the first 10 % of the run", "m"
    ),
    "settled_max_orientation_error_rad": Metric(
        "max orientation error after the first 10 % of the run", "rad"
    ),
    "peak_torque_fraction": Metric("peak torque, worst joint", "fraction of the effort limit"),
    "saturated_fraction": Metric("time at the effort limit, worst joint", "fraction of the run"),
    "normalized_effort_s": Metric("control effort Σᵢ ∫ (τᵢ / τmax,ᵢ)² dt", "s"),
}
#: metrics of the table that the report and figures leave out: over the whole run, the
#: sampled initial offset at t = 0 alone can decide them (the ``settled_`` ones replace them)
WHOLE_RUN = ("max_position_error_m", "max_orientation_error_rad")
BOX_SAMPLES = 20  # fewer values per run: the samples and their median, no box or whiskers
NOT_RANKED = ("noise_seed",)  # sampled, but not a physical parameter
_PARAMETER = re.compile(r"mass_scale(_.+)?|payload_kg|viscous_scale|coulomb_scale|q0_offset_\d+")
_JOINT_UNITS = ("rad", "rad", "m", "rad")  # the SCARA's R R P R joints
_PREFIXES = ((0.1, 1.0, ""), (1e-4, 1e3, "m"), (0.0, 1e6, "µ"))  # (from, factor, prefix)


class Influence(NamedTuple):
    """The sampled parameter a metric depends on most, Spearman's rank correlation, the
    number of samples and its 95 % confidence interval (:func:`scara.core.stats.rank_correlation`)."""

    parameter: str
    rho: float
    n: int = 0
    low: float = math.nan
    high: float = math.nan

    def text(self) -> str:
        """``Spearman ρ = 0.62 (n = 200, 95 % CI 0.53 to 0.70)``."""
        return (
            f"Spearman ρ = {self.rho:.2f} (n = {self.n}, 95 % CI {self.low:.2f} to {self.high:.2f})"
        )


class CampaignFigure(NamedTuple):
    """A written figure: its file relative to the campaign folder, and its caption."""

    file: str
    caption: str


def value(row: Row, key: str) -> float:
    """``row[key]`` as a float, NaN when absent, None or not a number."""
    try:
        return float(row.get(key))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


def run_values(rows: Sequence[Row], run: str, key: str) -> np.ndarray:
    """The finite values of ``key`` over the rows of ``run``."""
    return _run_data(rows, run, key)[0]


def sampled_parameters(rows: Sequence[Row]) -> list[str]:
    """The sampled parameter columns of ``rows``, in the order they first appear."""
    seen: dict[str, None] = {}
    for r in rows:
        seen.update((k, None) for k in r if _PARAMETER.fullmatch(k) or k in NOT_RANKED)
    return list(seen)


def parameter_label(name: str) -> tuple[str, str]:
    """(words, unit) of a sampled parameter, e.g. ``("payload", "kg")``; unit "" if none."""
    if name == "payload_kg":
        return "payload", "kg"
    if name == "mass_scale":
        return "mass scale", ""
    if name.startswith("mass_scale_"):
        return f"mass scale of {name[len('mass_scale_') :]}", ""
    if name in ("viscous_scale", "coulomb_scale"):
        return f"{'viscous' if name[0] == 'v' else 'Coulomb'} friction scale", ""
    if name.startswith("q0_offset_"):
        k = int(name.rsplit("_", 1)[1])
        unit = _JOINT_UNITS[k - 1] if 0 < k <= len(_JOINT_UNITS) else "rad or m"
        return f"initial offset of joint {k}", unit
    if name == "noise_seed":
        return "sensor-noise seed", ""
    return name, ""


def display_unit(key: str, values: np.ndarray, powers: bool = False) -> tuple[float, str]:
    """(factor, unit) to show ``key`` in: m and rad get the prefix that puts the median of
    ``values`` in [0.1, 1000) (mm, µrad, ...); with ``powers``, other units but fractions a
    power of ten (``10⁶ N² m² s``) when the median is 10⁴ or more, or below 0.01."""
    unit = METRICS[key].unit if key in METRICS else ""
    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v) & (v > 0)]
    if not v.size:
        return 1.0, unit
    ref = float(np.median(v))
    if unit in ("m", "rad"):
        factor, prefix = next((f, p) for low, f, p in _PREFIXES if ref >= low)
        return factor, prefix + unit
    if powers and not unit.startswith("fraction") and not 0.01 <= ref < 1e4:
        e = 3 * math.floor(math.log10(ref) / 3)
        return 10.0**-e, f"10{str(e).translate(SUPERSCRIPT)} {unit}".strip()
    return 1.0, unit


def most_influential(
    rows: Sequence[Row], run: str, metric: str = "rms_position_error_m"
) -> Influence | None:
    """The sampled parameter with the largest |Spearman ρ| with ``metric`` over the rows of
    ``run`` that have both, with its sample size and 95 % interval, or None: fewer than
    :data:`scara.core.stats.MIN_CORRELATION_SAMPLES` such rows, no parameter that varies,
    or a constant metric. ``noise_seed`` is never ranked."""
    mine = [r for r in rows if r.get("run") == run]
    y = np.array([value(r, metric) for r in mine], dtype=float)
    best: Influence | None = None
    for name in sampled_parameters(mine):
        if name in NOT_RANKED:
            continue
        x = np.array([value(r, name) for r in mine], dtype=float)
        c = rank_correlation(x, y)
        if c is not None and (best is None or abs(c.rho) > abs(best.rho)):
            best = Influence(name, *c)
    return best


def run_styles(runs: Sequence[tuple[str, str]]) -> dict[str, tuple[str, str]]:
    """Run name -> (colour, line style): the package's palette by the run's place in the
    campaign (:func:`scara.plots.run_colours`, ten colours); solid, dashed, dash-dotted and
    dotted lines in turn."""
    colours = run_colours([name for name, _ in runs])
    styles = ("-", "--", "-.", ":")  # in turn, so that curves that coincide stay visible
    return {name: (colours[name], styles[i % len(styles)]) for i, (name, _) in enumerate(runs)}


def _log_scale(values: np.ndarray) -> bool:
    """True when every value is positive and they span more than two decades."""
    return bool(values.size) and bool(np.all(values > 0)) and values.max() > 100 * values.min()


def _capital(text: str) -> str:
    return text[:1].upper() + text[1:]


def _axis_label(spec: Metric, unit: str, log: bool = False) -> str:
    return f"{spec.title} [{unit}]" + (" (log scale)" if log else "")


def _note(ax, text: str, x: float, y: float, transform, **kw) -> None:
    """Grey text at (x, y) in ``transform``'s coordinates."""
    kw = {"ha": "center", "va": "center", "color": "0.35", "fontsize": 9, **kw}
    ax.text(x, y, text, transform=transform, **kw)


def _run_data(rows: Sequence[Row], run: str, key: str) -> tuple[np.ndarray, np.ndarray, int]:
    """The finite values of ``key`` over the rows of ``run``, whether each one's row
    saturated out, and the number of rows of the run."""
    mine = [r for r in rows if r.get("run") == run]
    v = np.array([value(r, key) for r in mine], dtype=float)
    sat = np.array([r.get("status") == "saturated-out" for r in mine], dtype=bool)
    ok = np.isfinite(v)
    return v[ok], sat[ok], len(mine)


def _left_out(rows: Sequence[Row], runs: Sequence[tuple[str, str]], key: str) -> str:
    """The caption's sentence on the rows without ``key`` (diverged, error), per run."""
    counts = {name: _run_data(rows, name, key) for name, _ in runs}
    lost = {name: n - v.size for name, (v, _, n) in counts.items() if n > v.size}
    if not lost:
        return "No sample was left out."
    parts = ", ".join(f"{k} of {name}" for name, k in lost.items())
    return f"Left out, without a result (diverged or error): {parts}."


def _boxplot(ax, v: np.ndarray, pos: float, color: str) -> None:
    new = tuple(int(p) for p in matplotlib.__version__.split(".")[:2]) >= (3, 10)
    horizontal = {"orientation": "horizontal"} if new else {"vert": False}
    ax.boxplot(
        v,
        positions=[pos],
        widths=0.6,
        showfliers=False,
        patch_artist=True,
        boxprops={"facecolor": (*to_rgb(color), 0.15), "edgecolor": color},
        medianprops={"color": color, "lw": 2.2},
        whiskerprops={"color": color},
        capprops={"color": color},
        **horizontal,
    )


def _marks_legend(fig: Figure) -> None:
    marks = [
        Line2D([], [], color="0.3", marker=m, ls="", label=t)
        for m, t in (("o", "a sample"), ("x", "a sample that saturated out"))
    ]
    fig.legend(handles=marks, loc="outside lower center", ncol=2, fontsize=9, frameon=False)


@styled
def metric_figure(rows: Sequence[Row], runs: Sequence[tuple[str, str]], key: str):
    """A horizontal box per run (first run on top) with every sample jittered on it
    (× the samples that saturated out); returns (figure, caption)."""
    spec, styles = METRICS[key], run_styles(runs)
    data = [_run_data(rows, name, key) for name, _ in runs]
    every = np.concatenate([np.zeros(0), *(v for v, _, _ in data)])
    factor, unit = display_unit(key, every, powers=True)
    n = len(runs)
    fig = Figure(figsize=(9.0, 1.5 + 0.55 * n), layout="constrained")
    ax = fig.subplots()
    rng = np.random.default_rng(0)  # the same jitter every time
    labels = []
    for k, ((name, label), (v, sat, total)) in enumerate(zip(runs, data)):
        pos, color, label = n - 1 - k, styles[name][0], literal(label)
        labels.append(label if v.size == total else f"{label}\n({v.size} of {total})")
        if not v.size:
            _note(ax, "no result", 0.5, pos, ax.get_yaxis_transform())
            continue
        if v.size >= BOX_SAMPLES:
            _boxplot(ax, v * factor, pos, color)
        else:  # too few for quartiles: the median as a bar across the samples
            ax.plot([np.median(v) * factor] * 2, [pos - 0.3, pos + 0.3], color=color, lw=2.2)
        y = pos + rng.uniform(-0.22, 0.22, v.size)
        dot: dict[str, Any] = {
            "color": color,
            "s": 9 if v.size > 300 else 14,
            "alpha": 0.45,
            "zorder": 3,
        }
        ax.scatter(v[~sat] * factor, y[~sat], lw=0, marker="o", **dot)
        ax.scatter(v[sat] * factor, y[sat], lw=1.2, marker="x", **dot)
    ax.set_yticks(range(n), labels[::-1], fontsize=9)
    ax.set_ylim(-0.6, n - 0.4)
    log = _log_scale(every)
    ax.set_xscale("log" if log else "linear")
    ax.set_xlabel(_axis_label(spec, unit, log))
    if every.size and not log and every.min() >= 0.0:  # a non-negative metric starts at 0
        top = float(every.max() * factor) * 1.05
        ax.set_xlim(left=0.0, right=top if top > 0.0 else 1.0)
        if every.max() == 0.0:
            _note(ax, f"every sample: {spec.title} = 0", 0.5, 0.97, ax.transAxes, va="top")
    ax.grid(True, axis="x", alpha=0.3)
    ax.grid(True, axis="x", which="minor", alpha=0.1)
    ax.set_title(f"{_capital(spec.title)}: {len({r.get('sample') for r in rows})} sampled plants")
    saturated = any(sat.any() for _, sat, _ in data)
    if saturated:
        _marks_legend(fig)
    boxes = all(v.size >= BOX_SAMPLES for v, _, _ in data if v.size)
    how = (
        "one box per run: the box spans the 25th to the 75th percentile, the thick line is "
        "the median, the whiskers reach the furthest sample within 1.5 box lengths"
        if boxes
        else f"one row per run: the thick line is the median (a run with fewer than "
        f"{BOX_SAMPLES} samples has no box: too few for quartiles)"
    )
    caption = (
        f"{_capital(spec.title)}, {how}; one dot per sample"
        + ("; × a sample that saturated out. " if saturated else ". ")
        + _left_out(rows, runs, key)
    )
    return fig, caption


@styled
def cdf_figure(
    rows: Sequence[Row], runs: Sequence[tuple[str, str]], key: str = "rms_position_error_m"
):
    """The empirical CDF of ``key`` per run, as step curves; returns (figure, caption)."""
    spec, styles = METRICS[key], run_styles(runs)
    data = [_run_data(rows, name, key)[0] for name, _ in runs]
    every = np.concatenate([np.zeros(0), *data])
    factor, unit = display_unit(key, every, powers=True)
    fig = Figure(figsize=(10.0, 5.0), layout="constrained")
    ax = fig.subplots()
    for (name, label), v in zip(runs, data):
        color, ls, label = *styles[name], literal(label)
        if not v.size:
            ax.plot([], [], color=color, ls=ls, label=f"{label} (no result)")
            continue
        x = np.sort(v) * factor
        y = np.arange(1, x.size + 1) / x.size
        ax.step(
            np.r_[x[0], x], np.r_[0.0, y], where="post", color=color, ls=ls, lw=1.7, label=label
        )
    p99 = all(supported(99, v.size) for v in data if v.size)  # else no 99th percentile line
    for level in (0.5, 0.99) if p99 else (0.5,):
        ax.axhline(level, color="0.55", lw=0.8, ls=":", zorder=0)
    log = _log_scale(every)
    ax.set_xscale("log" if log else "linear")
    ax.set_ylim(0.0, 1.02)
    ax.set_xlabel(_axis_label(spec, unit, log))
    ax.set_ylabel("fraction of the samples at or below")
    ax.set_title(f"Empirical distribution of the {spec.title}")
    ax.grid(True, alpha=0.3)
    ax.grid(True, which="minor", alpha=0.1)
    fig.legend(loc="outside right upper", fontsize=9, title="run", title_fontsize=9)
    caption = (
        f"Empirical cumulative distribution of the {spec.title} of each run over its samples "
        "with a result (dotted: the median"
        + (" and the 99th percentile). " if p99 else "; the 99th percentile needs 100 samples). ")
        + _left_out(rows, runs, key)
    )
    return fig, caption


def _influence_panel(
    ax, rows: Sequence[Row], name: str, key: str, color: str, factor: float, unit: str
) -> None:
    """``key`` against the most influential parameter of run ``name``, or why there is none."""
    best = most_influential(rows, name, key)
    mine = [r for r in rows if r.get("run") == name]
    y = np.array([value(r, key) for r in mine], dtype=float)
    n_with = int(np.isfinite(y).sum())
    if best is None:
        why = (
            f"{n_with} of {len(mine)} samples with a result:\ntoo few for a rank correlation"
            f"\n(it needs {MIN_CORRELATION_SAMPLES})"
            if n_with < MIN_CORRELATION_SAMPLES
            else "no sampled parameter varies\n(or the error is constant)"
        )
        _note(ax, why, 0.5, 0.5, ax.transAxes)
        ax.set_axis_off()
        return
    x = np.array([value(r, best.parameter) for r in mine], dtype=float)
    sat = np.array([r.get("status") == "saturated-out" for r in mine], dtype=bool)
    ok = np.isfinite(x) & np.isfinite(y)
    for mask, marker, lw in ((ok & ~sat, "o", 0.0), (ok & sat, "x", 1.0)):
        ax.scatter(x[mask], y[mask] * factor, s=12, color=color, alpha=0.6, lw=lw, marker=marker)
    words, p_unit = parameter_label(best.parameter)
    ax.set_xlabel(literal(f"{words} [{p_unit}]" if p_unit else words), fontsize=9)
    ax.set_ylabel(_axis_label(METRICS[key], unit), fontsize=9)
    ax.tick_params(labelsize=8.5)
    ax.set_yscale("log" if _log_scale(y[ok]) else "linear")
    ax.grid(True, alpha=0.3)
    text = f"Spearman ρ = {best.rho:.2f}\n95 % CI {best.low:.2f} to {best.high:.2f}\n" + (
        f"{ok.sum()} of {len(mine)} samples" if ok.sum() < len(mine) else f"n = {best.n}"
    )
    left = best.rho >= 0  # the corner the points leave free
    ax.text(
        0.03 if left else 0.97,
        0.96,
        text,
        transform=ax.transAxes,
        va="top",
        ha="left" if left else "right",
        fontsize=9,
        bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.85},
    )


@styled
def influence_figure(
    rows: Sequence[Row], runs: Sequence[tuple[str, str]], key: str = "rms_position_error_m"
):
    """One panel per run: ``key`` against its most influential sampled parameter, with
    Spearman's ρ; returns (figure, caption)."""
    spec, styles = METRICS[key], run_styles(runs)
    every = np.concatenate([np.zeros(0), *(_run_data(rows, n, key)[0] for n, _ in runs)])
    factor, unit = display_unit(key, every, powers=True)
    ncols = min(3, len(runs))
    nrows = math.ceil(len(runs) / ncols)
    fig = Figure(figsize=(3.4 * ncols + 0.4, 2.9 * nrows + 0.7), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[len(runs) :]:
        ax.set_visible(False)
    import textwrap

    for ax, (name, label) in zip(axes, runs):
        ax.set_title(literal("\n".join(textwrap.wrap(label, 34))), fontsize=10)
        _influence_panel(ax, rows, name, key, styles[name][0], factor, unit)
    if any(r.get("status") == "saturated-out" for r in rows):
        _marks_legend(fig)
    fig.suptitle(f"{_capital(spec.title)} against the sampled parameter it depends on most")
    caption = (
        f"The {spec.title} of each run against the sampled parameter with the largest "
        "absolute Spearman rank correlation ρ with it, over the run's samples with a result "
        "(the sensor-noise seed and fixed parameters are not ranked; a rank correlation "
        "sees monotonic dependences only), with its 95 % confidence interval (Fisher's z); "
        f"a run with fewer than {MIN_CORRELATION_SAMPLES} samples is not ranked; one dot "
        "per sample."
    )
    return fig, caption


def campaign_figures(
    rows: Sequence[Row], runs: Sequence[tuple[str, str]], folder: str | Path
) -> list[CampaignFigure]:
    """Write the campaign's figures under ``folder / "figures"``; ``runs``: (name, label)
    in display order. Returns [(file relative to ``folder``, caption)] in report order: one
    box plot per metric of :data:`METRICS`, the CDF of the RMS position error, the RMS
    position error against each run's most influential parameter (only when a run has the
    :data:`scara.core.stats.MIN_CORRELATION_SAMPLES` samples a rank correlation needs)."""
    if not runs:
        raise InputError("campaign_figures: runs is empty; give one (name, label) per run")
    made = [(f"{key}.png", *metric_figure(rows, runs, key)) for key in METRICS]
    made.append(("rms_position_error_m_cdf.png", *cdf_figure(rows, runs)))
    key = "rms_position_error_m"
    if any(run_values(rows, name, key).size >= MIN_CORRELATION_SAMPLES for name, _ in runs):
        made.append((f"{key}_vs_parameter.png", *influence_figure(rows, runs)))
    out = []
    for name, fig, caption in made:
        save(fig, Path(folder) / "figures" / name)
        out.append(CampaignFigure(f"figures/{name}", caption))
    return out
