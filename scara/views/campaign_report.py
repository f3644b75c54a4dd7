"""The campaign report: Markdown rendered to HTML, every number and sentence from the data.

Sections: the campaign (samples, seed, sampled parameters, runs, failures), the findings of
each run (two sentences computed from its rows and percentiles, and how to replay its worst
sample), a table of percentiles per metric, the failures, the figures with numbered
captions (:func:`scara.campaign.figures.campaign_figures`).
"""

from __future__ import annotations

import math
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from scara.core.io import write_text
from scara.core.numbers import SUPERSCRIPT, number, plural  # noqa: F401 (number: as before)
from scara.core.stats import MIN_CORRELATION_SAMPLES, describe, min_samples
from scara.views.campaign_figures import (
    METRICS,
    NOT_RANKED,
    display_unit,
    most_influential,
    parameter_label,
    run_values,
    sampled_parameters,
    value,
)
from scara.views.text import (  # noqa: F401 (the page helpers, as before)
    _CSS,
    REPORT_CSP,
    figure_image,
    html_page,
    md_code,
    md_text,
)

Row = dict[str, Any]
FAILURES = ("diverged", "saturated-out", "error")
WEAK = 0.3  # |Spearman ρ| below which a dependence is reported as weak
STATS = (
    ("min", "min"),
    ("p5", "p5"),
    ("p50", "median"),
    ("p95", "p95"),
    ("p99", "p99"),
    ("max", "max"),
)
RULE = (
    "A percentile is given only where the sample supports it: p5 and p95 from "
    f"{min_samples(5)} samples with a result, p99 from {min_samples(99)} (– below that); "
    "the minimum, median and maximum always."
)


def _quantity(v: float, factor: float, unit: str) -> str:
    return f"{number(v * factor)} {unit}".strip()


def _table(header: list[str], rows: list[list[str]], numeric_from: int | None = None) -> str:
    """A Markdown table; the columns from ``numeric_from`` on are right-aligned."""
    n = len(header) if numeric_from is None else numeric_from
    align = "|" + "---|" * n + "--:|" * (len(header) - n)
    lines = ["| " + " | ".join(header) + " |", align]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def _plural(k: int, word: str) -> str:
    return plural(k, word)


def _failures(entry: dict[str, Any], mine: Sequence[Row]) -> dict[str, int]:
    """Failure counts by class: the summary's, else counted in the rows."""
    given = entry.get("failures", {})
    return {s: int(given.get(s, sum(r.get("status") == s for r in mine))) for s in FAILURES}


def _stats(entry: dict[str, Any], mine: Sequence[Row], key: str) -> dict[str, float] | None:
    """The count, min, supported percentiles and max of ``key`` over the rows with a value
    (:func:`scara.core.stats.describe`), computed from the rows (the summary's when there
    are none)."""
    v = np.array([value(r, key) for r in mine], dtype=float)
    if np.isfinite(v).any():
        return describe(v)
    given = entry.get(key)
    if isinstance(given, dict):
        return {k: float(x) for k, x in given.items() if isinstance(x, int | float)}
    return None


def _parameters_text(rows: Sequence[Row]) -> str:
    parts = []
    for name in sampled_parameters(rows):
        v = np.array([value(r, name) for r in rows], dtype=float)
        v = v[np.isfinite(v)]
        if name in NOT_RANKED:
            parts.append(f"{md_code(name)} (one sensor-noise seed per sample)")
        elif v.size and np.ptp(v) == 0.0:
            words, unit = parameter_label(name)
            parts.append(f"{md_code(name)} (fixed at {md_text(_quantity(v[0], 1.0, unit))})")
        else:
            parts.append(md_code(name))
    return ", ".join(parts) if parts else "none (every plant is the nominal one)"


def _and(words: list[str]) -> str:
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def _failure_clause(fails: dict[str, int], noun: str | None = "sample") -> str:
    """``3 samples saturated out and 1 diverged``, or ``no sample failed``; without
    ``noun``: ``3 saturated out and 1 diverged``."""
    verbs = {"saturated-out": "saturated out", "diverged": "diverged", "error": "ended in an error"}
    parts = [(fails[s], verbs[s]) for s in FAILURES if fails[s]]
    if not parts:
        return f"no {noun or 'sample'} failed"
    return _and(
        [f"{_plural(k, noun) if noun and not i else k} {verb}" for i, (k, verb) in enumerate(parts)]
    )


def run_findings(
    name: str, rows: Sequence[Row], entry: dict[str, Any], scale: tuple[float, str]
) -> list[str]:
    """The sentences on one run: the RMS error's median, 99th percentile and worst sample;
    the parameter it depends on most and the failures; how to replay the worst sample.
    ``scale``: (factor, unit) the RMS error is shown in."""
    key = "rms_position_error_m"
    mine = [r for r in rows if r.get("run") == name]
    n = int(entry.get("samples", len(mine)))
    fails, stats = _failures(entry, mine), _stats(entry, mine, key)
    with_value = [r for r in mine if math.isfinite(value(r, key))]
    best = most_influential(rows, name, key)
    if stats is None or not with_value:
        first = f"None of the {_plural(n, 'sample')} gave a result."
    else:
        worst = max(with_value, key=lambda r: value(r, key))
        about = ""
        if best is not None:
            words, unit = parameter_label(best.parameter)
            about = f", {md_text(words)} = {_quantity(value(worst, best.parameter), 1.0, unit)}"
        share = f" ({len(with_value)} with a result)" if len(with_value) < n else ""
        tail = (
            f" and the 99th percentile {_quantity(stats['p99'], *scale)}"
            if "p99" in stats
            else f" (between {_quantity(stats['min'], *scale)} and "
            f"{_quantity(stats['max'], *scale)}; too few samples for a 99th percentile)"
            if "min" in stats and len(with_value) > 1
            else ""
        )
        first = (
            f"On {_plural(n, 'sample')}{share} the median RMS position error was "
            f"{_quantity(stats['p50'], *scale)}{tail}; the worst sample (sample "
            f"{md_text(worst.get('sample'))}"
            f"{about}) reached {_quantity(value(worst, key), *scale)}."
        )
    if best is None:
        second = (
            f"No sampled parameter is ranked: {len(with_value)} samples with a result are too "
            f"few for a rank correlation (it needs {MIN_CORRELATION_SAMPLES})"
            if len(with_value) < MIN_CORRELATION_SAMPLES
            else "No sampled parameter could be ranked (none varies, or the error is constant)"
        )
    else:
        words, _ = parameter_label(best.parameter)
        which = f"the {md_text(words)} ({md_code(best.parameter)}, {best.text()})"
        second = (
            f"The error depends most on {which}"
            if abs(best.rho) >= WEAK
            else "No sampled parameter explains much of the spread; the strongest rank "
            f"correlation is with {which}"
        )
    out = [first, f"{second}; {_failure_clause(fails)}."]
    if with_value:
        files = (shlex.quote(f"worst/{name}.{ext}") for ext in ("npz", "html"))
        out.append(
            f"Replay the worst sample with {md_code('scara replay {} --html {}'.format(*files))}."
        )
    return out


_KEYS = {"config": "campaign file", "study": "study file", "workers": "Dask workers"}


def _campaign_name(camp: dict[str, Any]) -> str:
    """The campaign's name, else its file's name, else ""."""
    return str(camp.get("name") or (Path(str(camp["config"])).name if camp.get("config") else ""))


def _intro(summary, rows, runs, fails, info) -> list[str]:
    """The title, the campaign's paragraph and its (what, value) table."""
    camp, per_run = {**summary.get("campaign", {}), **(info or {})}, summary.get("runs", {})
    n_samples = int(camp.get("samples", len({r.get("sample") for r in rows})))
    total = {s: sum(f[s] for f in fails.values()) for s in FAILURES}
    n_sims = sum(int(per_run.get(name, {}).get("samples", 0)) for name, _ in runs) or len(rows)
    lost = sum(total.values())
    failed = (
        f"{lost} of the {n_sims} simulations failed: {_failure_clause(total, None)}."
        if lost
        else f"All {n_sims} simulations ran to the end."
    )
    if isinstance(camp.get("saturated_out"), int | float):
        failed += (
            " A simulation saturated out when a joint spent more than "
            f"{camp['saturated_out']:.0%} of it at its effort limit."
        )
    name = _campaign_name(camp)
    out = [
        "# Monte-Carlo campaign" + (f": {md_text(name)}" if name else ""),
        "",
        f"Each of the {_plural(len(runs), 'run')} below was simulated on the same "
        f"{n_samples} sampled plants (seed {md_text(camp.get('seed', 'not recorded'))}). Sampled "
        f"parameters: {_parameters_text(rows)}. {failed} Statistics are over the samples "
        f"with a result (those that ran to the end or saturated out). {RULE} The largest "
        "errors are taken after the first 10 % of each run: before, the sampled initial "
        "offset alone can decide them (the table's `max_position_error_m` and "
        "`max_orientation_error_rad` hold the whole-run values).",
        "",
    ]
    skip = ("samples", "seed", "runs", "name", "saturated_out")
    extra = [
        [md_text(_KEYS.get(k, k)), md_text(v)]
        for k, v in camp.items()
        if k not in skip and isinstance(v, str | int | float)
    ]
    return out + ([_table(["what", "value"], extra), ""] if extra else [])


def _percentile_tables(summary, rows, runs, scales) -> list[str]:
    """One table per metric: a row per run, its percentiles in the metric's display unit."""
    per_run = summary.get("runs", {})
    out = ["## Statistics per metric", "", RULE, ""]
    for key, spec in METRICS.items():
        factor, unit = scales[key]
        short = f" [{unit}]" if len(unit) <= 10 else ""
        header = ["run", "n (with a result)", *(f"{title}{short}" for _, title in STATS)]
        table = []
        for name, label in runs:
            mine = [r for r in rows if r.get("run") == name]
            stats = _stats(per_run.get(name, {}), mine, key)
            cells = [number(stats[s] * factor) if stats and s in stats else "–" for s, _ in STATS]
            table.append(
                [md_text(label), f"{run_values(rows, name, key).size} of {len(mine)}", *cells]
            )
        title = spec.title[0].upper() + spec.title[1:]
        out += [f"### {title} [{md_text(unit)}]", "", _table(header, table, numeric_from=1), ""]
    return out


def _message(row: Row) -> str:
    text = " ".join(str(row.get("message", "")).split())
    sample, status = md_text(row.get("sample")), md_text(row.get("status"))
    return f"- sample {sample} ({status}): {md_code(text[:300])}"


def _examples(mine: Sequence[Row], most: int = 3) -> list[Row]:
    """Up to ``most`` failed rows with distinct messages, one of each class first."""
    bad = [r for r in mine if r.get("status", "ok") != "ok" and r.get("message")]
    firsts = {r.get("status"): r for r in reversed(bad)}  # the first row of each class
    picked: dict[str, Row] = {}
    for r in [*reversed(firsts.values()), *bad]:
        picked.setdefault(str(r["message"]), r)
    return sorted(list(picked.values())[:most], key=lambda r: value(r, "sample"))


def _failures_section(summary, rows, runs, fails) -> list[str]:
    """Counts by class per run, then up to 3 example messages of each run."""
    per_run = summary.get("runs", {})
    table = []
    for name, label in runs:
        n = per_run.get(name, {}).get("samples", sum(r.get("run") == name for r in rows))
        table.append([md_text(label), md_text(n), *(str(fails[name][s]) for s in FAILURES)])
    out = ["## Failures", "", _table(["run", "samples", *FAILURES], table, numeric_from=1), ""]
    for name, label in runs:
        examples = _examples([r for r in rows if r.get("run") == name])
        if examples:
            out += [f"Examples from {md_text(label)}:", "", *map(_message, examples), ""]
    return out


def build_markdown(
    summary: dict[str, Any],
    rows: Sequence[Row],
    runs: Sequence[tuple[str, str]],
    figures: Sequence[tuple[str, str]],
    info: dict[str, Any] | None = None,
    folder: Path | None = None,
) -> str:
    """The report's Markdown (see :func:`write_report`); ``folder``: the campaign's folder,
    where the figures are (each image sized by its file)."""
    per_run = summary.get("runs", {})
    fails = {
        name: _failures(per_run.get(name, {}), [r for r in rows if r.get("run") == name])
        for name, _ in runs
    }
    scales = {
        key: display_unit(
            key, np.concatenate([np.zeros(0), *(run_values(rows, n, key) for n, _ in runs)])
        )
        for key in METRICS
    }
    out = _intro(summary, rows, runs, fails, info)
    out += ["## Findings per run", ""]
    for name, label in runs:
        sentences = run_findings(name, rows, per_run.get(name, {}), scales["rms_position_error_m"])
        out += [f"### {md_text(label)} ({md_code(name)})", "", " ".join(sentences), ""]
    out += _percentile_tables(summary, rows, runs, scales)
    out += _failures_section(summary, rows, runs, fails)
    out += ["## Figures", ""]
    for k, (file, caption) in enumerate(figures, 1):
        image = figure_image(quote(file), f"Figure {k}", None if folder is None else folder / file)
        out += [image, "", f"**Figure {k}.** {md_text(caption)}", ""]
    return "\n".join(out)


def write_report(
    folder: str | Path,
    summary: dict[str, Any],
    rows: Sequence[Row],
    runs: Sequence[tuple[str, str]],
    figures: Sequence[tuple[str, str]],
    info: dict[str, Any] | None = None,
) -> tuple[Path, Path]:
    """Write ``folder/report.md`` and its rendering ``folder/report.html`` (atomically).

    Args:
        folder: the campaign's output folder (figure files are relative to it).
        summary: ``{"campaign": {"samples", "seed", "runs", ...}, "runs": {name: {"samples",
            "failures": {class: count}, metric: {"p5", "p50", "p95", "p99", "worst"}}}}``.
        rows: the campaign's table, one dict per (sample, run).
        runs: (name, label) of each run, in display order.
        figures: (file relative to ``folder``, caption), as
            :func:`scara.campaign.figures.campaign_figures` returns them.
        info: more (what, value) pairs for the campaign's table, e.g. the campaign file.

    Returns:
        The paths of report.md and report.html.
    """
    import markdown

    folder = Path(folder)
    md = build_markdown(summary, rows, runs, figures, info, folder)
    body = markdown.markdown(md, extensions=["tables"])
    name = _campaign_name({**summary.get("campaign", {}), **(info or {})})
    page = html_page("SCARA campaign" + (f": {name}" if name else ""), body, _CSS)
    return write_text(folder / "report.md", md), write_text(folder / "report.html", page)
