"""The identification's report: :func:`write_report` writes ``report.md`` and its rendering
``report.html`` (atomically, as the campaign's report does), every number from the
identification's summary: the key results, then the sections of
:mod:`~scara.views.identification.experiment_sections` and
:mod:`~scara.views.identification.result_sections`, the computing time and the provenance,
with the figures :func:`~scara.views.identification.figures.write_figures` wrote.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from scara.core.io import write_text
from scara.core.numbers import number
from scara.motion.identification.estimation import WELL_EXCITED
from scara.views.campaign_report import _table
from scara.views.identification.experiment_sections import (
    _estimation_section,
    _excitation_section,
    _measurement_section,
)
from scara.views.identification.result_sections import (
    _consistency_section,
    _payload_section,
    _provenance_section,
    _tracking_section,
    _validation_section,
)
from scara.views.identification.words import (
    TRACKING_RUNS,
    _mm,
    _normalised_error,
    _percent,
    _share,
    path_label,
    payload_text,
)
from scara.views.text import _CSS, figure_image, html_page, md_text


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
        image = figure_image(quote(file), f"Figure {self.k}", self.folder / file)
        return [image, "", f"**Figure {self.k}.** {md_text(caption)}", ""]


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
