"""The study report's building blocks: Markdown tables, numbered figures, the contents, units.

Shared by every section of :mod:`scara.views.report`: a table whose quantity columns are
right-aligned (:func:`table`), values with their units (:func:`quantity_list`), figures
numbered in the order they are placed (:class:`Figures`), the linked contents of the
headings (:func:`contents`) and each joint's units from its kind (:func:`joint_units`).
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import NamedTuple
from urllib.parse import quote

from scara.core.numbers import quantity


def table(header: list[str], rows: list[list[str]], numeric_from: int | None = None) -> str:
    """A Markdown table; the columns from ``numeric_from`` on are right-aligned."""
    n = len(header) if numeric_from is None else numeric_from
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * n + "--:|" * (len(header) - n)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def quantity_list(values: list[float], units: list[str] | None = None) -> str:
    """``0.00823, 1.82 × 10⁻⁶`` or, with units, ``10.0 kg m^2, 1.97 kg``."""
    units = units or [""] * len(values)
    return ", ".join(quantity(v, u) for v, u in zip(values, units))


class Figures:
    """The report's figures, numbered in the order they are placed: the image (alt text
    "Figure 3") and under it, once, its caption "Figure 3. ...". ``enabled=False`` (a study
    without figures, ``--no-figures``): no figure is placed, the text and tables stay."""

    def __init__(self, enabled: bool = True, folder=None) -> None:
        self.count = 0
        self.enabled = enabled
        self.folder = None if folder is None else Path(folder)  # the PNGs, to size them

    def __call__(self, name: str, caption: str) -> str:
        from scara.views.text import figure_image

        if not self.enabled:
            return ""
        self.count += 1
        n, text = self.count, html.escape(" ".join(caption.split()), quote=False)
        text += "" if text.endswith((".", "?", "!")) else "."
        path = None if self.folder is None else self.folder / name
        image = figure_image(f"figures/{quote(name)}", f"Figure {n}", path)
        return (
            f'\n<figure id="figure-{n}">\n{image}\n<figcaption><b>Figure {n}.</b> {text}'
            "</figcaption>\n</figure>\n"
        )


def contents(lines: list[str]) -> list[str]:
    """The linked contents: every ``##`` section, its ``###`` subsections nested, with the
    anchors Python-Markdown's ``toc`` extension gives the headings (in
    :func:`scara.views.report.write_report`): the headings alone, rendered by it in document
    order, get the same ones."""
    import markdown

    heads = []
    for line in lines:
        level = len(line) - len(line.lstrip("#"))
        if 1 <= level <= 3 and line[level:].startswith(" "):
            heads.append((level, line[level:].strip()))
    toc = markdown.Markdown(extensions=["toc"])
    toc.convert("\n\n".join("#" * level + " " + text for level, text in heads))
    anchors, todo = [], list(toc.toc_tokens)
    while todo:
        token = todo.pop(0)
        anchors.append(token["id"])
        todo[:0] = token["children"]
    out = ['<nav class="toc" markdown="1">', "", "**Contents**", ""]
    for (level, text), anchor in zip(heads, anchors):
        if level > 1:
            out.append("    " * (level - 2) + f"- [{text}](#{anchor})")
    return out + ["", "</nav>", ""]


class JointUnits(NamedTuple):
    """Per joint, the units of its quantities, from its kind (R or P)."""

    position: list[str]  # rad or m
    effort: list[str]  # N m or N
    viscous: list[str]  # viscous friction: N m s/rad or N s/m
    inertia: list[str]  # reflected inertia: kg m^2 or kg


def joint_units(model) -> JointUnits:
    """Per joint, from its kind (R or P): position, effort, viscous friction and reflected
    inertia units (``rad, N m, N m s/rad, kg m^2`` or ``m, N, N s/m, kg``)."""
    kinds = [str(c) for c in model.joint_kind_array()]
    pick = lambda r, p: [r if c == "R" else p for c in kinds]  # noqa: E731
    return JointUnits(
        pick("rad", "m"), pick("N m", "N"), pick("N m s/rad", "N s/m"), pick("kg m^2", "kg")
    )
