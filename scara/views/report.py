"""The study report: Markdown following the seed report's sections, rendered to HTML.

Every number and every conclusion sentence is computed from the summary of the run. The
report opens with its contents (a link to each section), the provenance and the key results
(the headline numbers of each section); its figures are numbered ("Figure 3.", the caption
once, under the image), every table column holding a quantity states its unit, and numbers
are written for people (:func:`quantity`: ``2.09 × 10⁵``, ``below 10⁻¹² m``).

The sections are written by one module per subject: :mod:`scara.views.report_overview`
(provenance, key results), :mod:`scara.views.report_plant` (the introduction: what the runs
had), :mod:`scara.views.report_kinematics` (kinematics, ellipsoids, trajectory),
:mod:`scara.views.report_clik` (inverse kinematics),
:mod:`scara.views.report_control` (dynamic model, the controllers, side by side, replays) and
:mod:`scara.views.deviations`, with the pieces of :mod:`scara.views.report_blocks`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from scara.core.io import write_text
from scara.core.numbers import ROUND_OFF, SUPERSCRIPT, number, quantity  # noqa: F401
from scara.views import report_control as control
from scara.views import report_kinematics as arm
from scara.views import report_plant
from scara.views.report_blocks import Figures, contents, joint_units
from scara.views.report_clik import clik
from scara.views.report_control import GAIN_UNITS  # noqa: F401 (scara.report.GAIN_UNITS)
from scara.views.report_overview import key_results, provenance
from scara.views.text import html_page, md_text

_CSS = (
    "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
    "line-height:1.5;color:#222}h2{border-bottom:1px solid #ddd;padding-bottom:.2em;"
    "margin-top:2em}table{border-collapse:collapse;font-size:.88em;margin:1em 0}"
    "td,th{border:1px solid #ccc;padding:3px 7px;vertical-align:top}th{background:#f0f2f5}"
    "tr:nth-child(even) td{background:#fafafa}figure{margin:1.8em auto;text-align:center}"
    "figure{position:relative;left:50%;transform:translateX(-50%);width:max-content;"
    "max-width:calc(100vw - 2em)}figure img{max-width:100%;height:auto}"
    "figcaption{max-width:900px;"
    "margin:.5em auto 0;font-size:.92em;color:#333}nav.toc{background:#f6f8fa;"
    "border:1px solid #ddd;border-radius:4px;padding:.4em 1.2em;margin:1em 0;columns:2}"
    "nav.toc ul{margin:.2em 0;padding-left:1.2em}nav.toc li{break-inside:avoid}"
    "nav.toc p{margin:.3em 0}blockquote{border-left:4px solid #d55e00;margin:1em 0;"
    "padding:.1em 1em;background:#fff6f0}code{font-size:.9em}"
    'td[style*="right"]{white-space:nowrap}'
)


NO_FIGURES = (
    "*Written without figures or replays (`scara study --no-figures`): the tables and the "
    "text are those of the full report.*"
)


def build_markdown(
    s: dict[str, Any],
    cfg,
    captions: dict[str, list[tuple[str, str]]] | None = None,
    model=None,
    figures: bool = True,
    folder: Path | None = None,
) -> str:
    """The report's Markdown from the study's summary ``s`` and its configuration ``cfg``
    (:class:`scara.apps.study_spec.StudyConfig`: its path as read with the study file);
    ``captions``: each controller's figures, [(file name, caption)]; ``model``: the study's
    arm (default: loaded from ``cfg.urdf``); ``figures=False``: a study run without figures
    and replays (``--no-figures``), its report the same text and tables without them;
    ``folder``: the folder of the PNGs (each image is sized by its file:
    :func:`scara.views.text.figure_image`)."""
    from scara.views import deviations

    if model is None:
        from scara.model.robot import load_robot

        model = load_robot(cfg.urdf)
    units = joint_units(model)
    fig = Figures(figures, folder)  # numbers the figures in the order the sections place them
    out = [
        *provenance(s["provenance"]),
        *key_results(s, cfg),
        *report_plant.introduction(s, cfg, model),
        *arm.kinematics(s["kinematics"]),
        *arm.ellipsoids(s["kinematics"], fig),
        *arm.trajectory(s["trajectory"], fig),
        *clik(s["clik"], cfg, units.position, fig),
        *control.dynamic_model(s, units, model),
        *control.controllers(s, cfg, captions or {}, fig),
        *control.side_by_side(s["control"], fig, s.get("rotor_coupling"), s.get("seed_gains")),
        *(control.replays(s["control"]) if figures else []),
        *deviations.section(model, cfg.path_trajectory(), s),
    ]
    title = [f"# Analysis and control of a SCARA robot: {md_text(s['study']['name'])} study", ""]
    if not figures:
        title += [NO_FIGURES, ""]
    return "\n".join(title + contents(title + out) + out) + "\n"


def write_report(
    summary: dict[str, Any],
    out: Path,
    cfg,
    captions: dict[str, list[tuple[str, str]]] | None = None,
    model=None,
    figures: bool = True,
) -> None:
    """Write ``report.md`` and its rendering ``report.html`` under ``out``; ``captions``:
    each controller's figures, [(file name, caption)]; ``model`` and ``figures`` as in
    :func:`build_markdown`."""
    import markdown

    md = build_markdown(summary, cfg, captions, model, figures, out / "figures")
    write_text(out / "report.md", md)
    body = markdown.markdown(md, extensions=["tables", "toc", "md_in_html"])
    body = body.replace(" × ", "\u00a0×\u00a0")  # 2.09 × 10⁵ never breaks across lines
    title = f"SCARA study: {summary['study']['name']}"
    write_text(out / "report.html", html_page(title, body, _CSS))
