"""The study report as a person reads it: the contents link every section, the figures are
numbered once, every quantity column states its unit, numbers are written without exponent
notation, and the key results repeat the summary's numbers as the sections format them.

The report is built from the short study's saved summary.json (the session's ``short_study``)
with :func:`scara.report.write_report`, not by running the study again.
"""

from __future__ import annotations

import copy
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest
from scara.report import build_markdown, quantity, write_report
from scara.study import groups
from scara.study_config import load_study

from scara import comparison

#: Table headers that name or count things rather than hold a quantity: no unit.
NOT_QUANTITIES = {
    "what", "path or version", "SHA-256",  # provenance
    "link",  # DH table
    "waypoints", "segments", "blended waypoints",  # trajectory
    "scheme", "gains", "samples outside the joint limits",  # CLIK
    "run",  # control, comparison
    "base parameter", "status", "body", "flag",  # adaptive estimates
    "key", "topic", "the seed says", "the toolkit", "why", "number",  # deviations
}  # fmt: skip
#: A number in exponent notation: 1.1e-16, 2.09e+05, 3E4.
EXPONENT = re.compile(r"(?<![\w.#-])\d+(?:\.\d+)?[eE][+-]?\d+(?!\w)")


class Page(HTMLParser):
    """The parts of report.html the tests read: headings with their ids, the contents' links,
    figures with their images and captions, table header cells, and the body's visible text
    outside code."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.headings: list[tuple[str, str | None, str]] = []  # (tag, id, text)
        self.toc_links: list[str] = []
        self.figures: list[dict] = []
        self.images_outside_figures = 0
        self.th: list[str] = []
        self.text: list[str] = []
        self._open: list[str] = []
        self._buf: list[str] | None = None
        self._in_toc = self._in_figure = False
        self._code = 0
        self.feed(text)

    def handle_starttag(self, tag: str, attrs: list) -> None:
        a = dict(attrs)
        if tag in ("h1", "h2", "h3", "th", "figcaption"):
            self._open.append(a.get("id") or "")
            self._buf = []
        if tag == "nav" and "toc" in (a.get("class") or ""):
            self._in_toc = True
        if tag == "a" and self._in_toc:
            self.toc_links.append(a.get("href", ""))
        if tag == "figure":
            self._in_figure = True
            self.figures.append({"id": a.get("id"), "images": [], "captions": []})
        if tag == "img":
            if self._in_figure:
                self.figures[-1]["images"].append(a)
            else:
                self.images_outside_figures += 1
        if tag in ("code", "pre", "head"):
            self._code += 1

    def handle_endtag(self, tag: str) -> None:
        if tag in ("h1", "h2", "h3", "th", "figcaption") and self._buf is not None:
            text, ident = "".join(self._buf).strip(), self._open.pop()
            if tag == "th":
                self.th.append(text)
            elif tag == "figcaption":
                self.figures[-1]["captions"].append(text)
            else:
                self.headings.append((tag, ident or None, text))
            self._buf = None
        if tag == "nav":
            self._in_toc = False
        if tag == "figure":
            self._in_figure = False
        if tag in ("code", "pre", "head"):
            self._code -= 1

    def handle_data(self, data: str) -> None:
        if self._buf is not None:
            self._buf.append(data)
        if not self._code:
            self.text.append(data)


@pytest.fixture(scope="module")
def study(short_study):
    """(summary, cfg, captions): the short study's saved summary, its configuration, and one
    caption per controller figure, as the study passes them."""
    out, _, scenario = short_study
    summary = json.loads((out / "summary.json").read_text())
    cfg = load_study(scenario)
    specs = {r.name: r for r in cfg.runs}
    captions = {
        c: [(f"{c}_errors.png", f"{specs[n[0]].controller_class().title}: position errors"),
            (f"{c}_torques.png", f"{specs[n[0]].controller_class().title}: joint torques")]
        for c, n in groups(cfg).items()
    }  # fmt: skip
    return summary, cfg, captions


@pytest.fixture(scope="module")
def built(study, tmp_path_factory) -> tuple[str, Page]:
    """report.md and the parsed report.html, written from the saved summary."""
    summary, cfg, captions = study
    out = tmp_path_factory.mktemp("report")
    write_report(summary, out, cfg, captions)
    return (out / "report.md").read_text(), Page((out / "report.html").read_text())


def _section(md: str, heading: str) -> str:
    """The Markdown of the ``## heading`` section, up to the next ``## ``."""
    return md.split(f"\n## {heading}\n", 1)[1].split("\n## ", 1)[0]


def test_quantity_writes_numbers_for_people() -> None:
    assert quantity(2.09e5) == "2.09 × 10⁵" and quantity(2.09e5, "times") == "2.09 × 10⁵ times"
    assert quantity(1.1e-16, "m") == "below 10⁻¹² m"  # round-off
    assert quantity(-1.1e-16, "m") == "below 10⁻¹² m"
    assert quantity(1.82e-6, "m") == "1.82 × 10⁻⁶ m" and quantity(0.00823, "m") == "0.00823 m"
    assert quantity(0.0, "m") == "0 m" and quantity(1.1e-16, floor=0.0) == "1.10 × 10⁻¹⁶"
    assert quantity(float("nan")) == "n/a"


def test_the_contents_link_every_section(built) -> None:
    md, page = built
    h2 = [(ident, text) for tag, ident, text in page.headings if tag == "h2"]
    assert len(h2) >= 10 and all(ident for ident, _ in h2), h2
    links = set(page.toc_links)
    assert {f"#{ident}" for ident, _ in h2} <= links, "sections missing from the contents"
    targets = {f"#{ident}" for _, ident, _ in page.headings if ident}
    assert links <= targets, f"links to no heading: {sorted(links - targets)}"
    assert md.index('<nav class="toc"') < md.index("\n## ")  # before the first section


def test_every_figure_has_one_numbered_caption(built, study) -> None:
    md, page = built
    _, _, captions = study
    figs = page.figures
    assert len(figs) == 9 + 2 + sum(len(c) for c in captions.values())  # + the comparison's
    assert page.images_outside_figures == 0
    text = "".join(page.text)
    for n, f in enumerate(figs, start=1):
        assert len(f["images"]) == 1 and len(f["captions"]) == 1, f
        assert f["captions"][0].startswith(f"Figure {n}. "), (n, f["captions"])
        assert text.count(f"Figure {n}. ") == 1  # the caption, never repeated
        caption = f["captions"][0].removeprefix(f"Figure {n}. ").rstrip(".")
        assert caption not in f["images"][0].get("alt", "")  # the alt text does not repeat it
        assert md.count(caption) == 1, caption
    assert f"Figure {len(figs) + 1}." not in text


def test_no_number_in_exponent_notation(built) -> None:
    """Outside code (paths, hashes), no 1.1e-16 nor 2.09e+05: superscripts instead."""
    _, page = built
    text = "".join(page.text)
    assert EXPONENT.findall(text) == [], [
        text[max(0, m.start() - 40) : m.end() + 10] for m in EXPONENT.finditer(text)
    ]
    assert "\u00a0×\u00a010" in text  # small and large numbers, unbroken (no-break spaces)


def test_a_round_off_offset_reads_below_the_threshold(study, tmp_path) -> None:
    """The integral operational-space law's z offset at round-off level (1.1e-16 m in the seed
    study) reads "below 10⁻¹² m"; the CLIK lag ratio reads "… × 10⁵ times"."""
    summary, cfg, captions = study
    s = copy.deepcopy(summary)
    s["control"]["operational_space_integral"]["z_error_last_10pct_max_m"] = 1.1e-16
    s["clik"]["transpose"]["max_position_error_m"] = 0.38
    s["clik"]["inverse"]["max_position_error_m"] = 1.82e-6
    md = build_markdown(s, cfg, captions)
    assert "with integral action it is below 10⁻¹² m." in md
    assert "(2.09 × 10⁵ times the inverse scheme's error)" in md
    assert not EXPONENT.search(_section(md, "Key results"))


def test_every_quantity_column_states_its_unit(built) -> None:
    _, page = built
    assert page.th
    bare = [h for h in page.th if h not in NOT_QUANTITIES and not re.search(r"\[[^\]]+\]", h)]
    assert bare == [], f"table columns without a unit: {bare}"
    for h in ("max error, joint 3 [m]", "peak torque, joint 1 [N m]", "peak torque, joint 3 [N]"):
        assert h in page.th  # units per joint kind (R R P R)


def test_joint_units_follow_the_joint_kinds(built, study) -> None:
    md, _ = built
    summary, _, _ = study
    dyn = summary["dynamics"]
    assert f"k_r^2 I_m = {quantity(dyn['armature'][0], 'kg m^2')}, " in md
    assert f"{quantity(dyn['armature'][2], 'kg')}, " in md  # the quill: kg, not kg m^2
    assert f"F_v = {quantity(dyn['viscous_friction'][0], 'N m s/rad')}, " in md
    assert f"{quantity(dyn['viscous_friction'][2], 'N s/m')}, " in md


def test_key_results_follow_provenance_and_repeat_the_summary(built, study) -> None:
    md, page = built
    summary, cfg, _ = study
    h2 = [text for tag, _, text in page.headings if tag == "h2"]
    assert h2[:2] == ["Provenance", "Key results"]
    key = _section(md, "Key results")
    lines = [ln for ln in key.splitlines() if ln.startswith("- **")]
    # sections, a line per controller, the comparison, the ranking (and the tuning, if any)
    tuned = any("bandwidth_hz" in m.get("gains", {}) for m in summary["control"].values())
    assert len(lines) == 4 + len(groups(cfg)) + 2 + tuned
    k, ck, ct = summary["kinematics"], summary["clik"], summary["control"]
    ell = k["ellipsoids"]
    assert f"falls from {quantity(ell[0]['manipulability'], 'm^2')} at" in key
    assert f"to {quantity(ell[-1]['manipulability'], 'm^2')} at" in key
    best = min(ck, key=lambda n: ck[n]["max_position_error_m"])
    assert f"{quantity(ck[best]['max_position_error_m'], 'm')} ({best})" in key
    dyn = summary["dynamics"]
    assert f"{dyn['n_base_parameters']} of the {dyn['n_parameters']} parameters" in key
    assert quantity(dyn["g_at_start_plant"][2], "N") in key
    for names in groups(cfg).values():
        run = min(names, key=lambda n: ct[n]["max_position_error_m"])
        assert quantity(ct[run]["max_position_error_m"], "m") in key, run
    from scara.study_config import run_labels

    words = dict(run_labels(tuple(cfg.runs)))  # runs named in words, never by identifier
    top, table = summary["comparison"]["best"], summary["comparison"]["runs"]
    for column, *_ in comparison.COLUMNS[:3]:
        run = top[column][0]
        assert f"{quantity(table[run][column], 'm')} ({words[run]}" in key, column
    for run in ct:
        if words[run] != run:
            assert f"({run}" not in key, run
    # the ranking: by RMS error, a run over the chatter or limit thresholds after the others
    from scara.views.chatter import AT_LIMIT_FRACTION, CHATTER_PER_S

    def flagged(m: dict) -> bool:
        return (max(m["torque_sign_changes_per_s"]) > CHATTER_PER_S
                or max(m["time_at_limit_fraction"]) > AT_LIMIT_FRACTION)  # fmt: skip

    ranking = next(ln for ln in lines if ln.startswith("- **Ranking**"))
    first = min(ct, key=lambda n: (flagged(ct[n]), ct[n]["rms_position_error_m"]))
    assert f"): 1. {words[first]}" in ranking
    assert all(words[n] in ranking for n in ct)


def test_the_study_writes_the_same_report(short_study) -> None:
    """The study's own report.html (its figures' real captions) passes the same checks."""
    out, _, _ = short_study
    page = Page((out / "report.html").read_text())
    text = "".join(page.text)
    assert not EXPONENT.search(text)
    for n, f in enumerate(page.figures, start=1):
        assert f["captions"][0].startswith(f"Figure {n}. ") and len(f["captions"]) == 1
        assert (Path(out) / f["images"][0]["src"]).is_file(), f["images"][0]["src"]
    h2 = {f"#{ident}" for tag, ident, _ in page.headings if tag == "h2"}
    assert h2 <= set(page.toc_links)


def test_a_report_without_figures_has_the_same_text_and_tables(short_study) -> None:
    """``--no-figures``: the report of the same summary without its figures and the replays'
    section, its note at the top, every other line as in the full report."""
    import re

    from scara.study_config import load_study

    from scara.views.report import NO_FIGURES, build_markdown

    _, summary, scenario = short_study
    cfg = load_study(scenario)
    full = build_markdown(summary, cfg)
    bare = build_markdown(summary, cfg, figures=False)
    assert "<img" in full and "<img" not in bare and "<figure" not in bare
    assert "## Replays" in full and "## Replays" not in bare and "replay/" not in bare
    assert bare.count(NO_FIGURES) == 1 and NO_FIGURES not in full
    stripped = re.sub(r'\n<figure id="figure-\d+">.*?</figure>\n', "", full, flags=re.S)
    stripped = re.sub(r"\n## Replays\n.*?(?=\n## |\Z)", "\n", stripped, flags=re.S)
    drop = {"- [Replays](#replays)", NO_FIGURES}
    lines = lambda text: [ln for ln in text.splitlines() if ln.strip() and ln not in drop]  # noqa: E731
    assert lines(bare) == lines(stripped)
    assert sum("|" in ln for ln in lines(bare)) > 20  # the tables are there


def test_every_figure_links_its_full_size_file_and_is_shown_at_its_print_size(short_study):
    """Each image is inside a link to its own PNG, its width the PNG's pixels at 96 CSS px
    per 120 px of the figure (its print size, read here from the PNG's header): a figure
    that holds more is shown wider, and no cap below the page's width."""
    import re
    import struct

    out, _, _ = short_study
    html = (out / "report.html").read_text()
    images = re.findall(r'<a href="([^"]+)"[^>]*><img src="([^"]+)"[^>]*width="(\d+)"', html)
    assert len(images) == html.count("<img") > 5
    widths = set()
    for href, src, width in images:
        assert href == src
        head = (out / src).read_bytes()[:24]
        px = struct.unpack(">II", head[16:24])[0]
        assert int(width) == round(px * 96 / 120), src
        widths.add(int(width))
    assert len(widths) > 1  # sized by what they hold, not one size for all
    assert "960px" not in html
