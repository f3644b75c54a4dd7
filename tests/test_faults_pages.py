"""A data file is data (issue 31, items 2 and 7): every page the package writes shows what a
user wrote as text, and no figure reads it as mathtext.

Names, paths and titles holding markup (``<script>``, quotes, ``&``, Markdown's ``*``, ``_``,
backticks, ``[``, ``|``) and mathtext (``pick $\\frac{1}$ place``) go through a whole short
study (its study name, path file, URDF path and a plug-in controller's title), a campaign
report, an identification report and a standalone replay. Each HTML page is parsed with
``html.parser``: no ``<script>`` element carries user text (a report has none at all), the
text reads exactly as written, and the page's Content-Security-Policy admits only the page's
own inline scripts, whose SHA-256 are recomputed here. Headless Chromium, where installed,
runs the replay under its policy and refuses a script slipped into it.
"""

from __future__ import annotations

import base64
import dataclasses
import hashlib
import io
import json
import re
import shutil
import subprocess
import warnings
from html.parser import HTMLParser
from pathlib import Path

import markdown
import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text
from scara.campaign.report import md_code, md_text

from scara import plots
from tests.conftest import SHORT_PATH

#: A name a user could write: an element, both quotes, an ampersand, mathtext and Markdown.
HOSTILE = '<script>alert(1)</script> "q" \'s & pick $\\frac{1}$ place *b* _i_ `c` [l](u) | p'
#: A plug-in controller's title (code the user wrote, shown as text all the same).
TITLE = 'Joint PD <script>alert(3)</script> "q" \'s & $\\frac{1}$ *b* __s__ [l](u)'
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=800,600"]  # fmt: skip
PLUGIN = f"""
import pinocchio as pin

from scara.control import JointSpaceController


class JointPD(JointSpaceController):
    name = "joint_pd"
    title = {TITLE!r}

    def __init__(self, model, kp=1000.0, kd=200.0):
        super().__init__(model)
        self.kp, self.kd = float(kp), float(kd)

    def torque(self, k, q, dq):
        g = pin.computeGeneralizedGravity(self.model.model, self.data, q)
        return self.kp * (self.q_d[k] - q) + self.kd * (self.dq_d[k] - dq) + g

    def gains(self):
        return {{"KP": self.kp, "KD": self.kd}}
"""


def _toml(text: str) -> str:
    return json.dumps(text)  # a JSON string is a TOML basic string


def _hostile_folder(root: Path) -> Path:
    """A folder whose path holds ``<script>alert(1)</script>``, quotes, ``&`` and mathtext."""
    folder = root / "<script>alert(1)<" / 'script> "q" \'s & $x$ *b*'
    folder.mkdir(parents=True)
    return folder


class Page(HTMLParser):
    """An HTML page as a browser's parser reads it: its elements, the text outside scripts
    and styles, each inline script's text and the Content-Security-Policy of its <meta>."""

    def __init__(self, source: str) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[str] = []
        self.attributes: list[str] = []
        self.ids: set[str] = set()
        self.text: list[str] = []
        self.scripts: list[str] = []
        self.policy: str | None = None
        self._in: str | None = None
        self.feed(source)
        self.close()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        self.attributes += [v for v in a.values() if v]
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "meta" and (a.get("http-equiv") or "").lower() == "content-security-policy":
            self.policy = a["content"]
        if tag in ("script", "style"):
            self._in = tag
            if tag == "script":
                self.scripts.append("")

    def handle_endtag(self, tag):
        if tag == self._in:
            self._in = None

    def handle_data(self, data):
        if self._in == "script":
            self.scripts[-1] += data
        elif self._in is None:
            self.text.append(data)

    @property
    def plain(self) -> str:
        return "".join(self.text)

    def directives(self) -> dict[str, list[str]]:
        assert self.policy is not None, "the page has no Content-Security-Policy"
        out = {}
        for part in self.policy.split(";"):
            name, *sources = part.split()
            out[name] = sources
        return out


def _sha256(script: str) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(script.encode()).digest()).decode() + "'"


def assert_report_page(path: Path, *texts: str) -> Page:
    """report.html shows each of ``texts`` verbatim as text, holds no script at all, no
    attribute carries user text, and its policy forbids every script."""
    page = Page(path.read_text(encoding="utf-8"))
    assert "script" not in page.tags
    for text in texts:
        assert text in page.plain, (text, path)
    assert not [a for a in page.attributes if "alert(" in a or "$x$" in a]
    d = page.directives()
    assert d["default-src"] == ["'none'"] and "script-src" not in d  # no script may run
    assert d["img-src"] == ["'self'", "file:"]  # its own images: no other site, no data:
    return page


# --- the one Markdown helper -------------------------------------------------------------------

SAMPLES = [HOSTILE, TITLE, "a__b__c", "__x__", "k_p", "*_x_*", "# head", "tail #", "1. item",
           "- dash", "---", "&lt;already&gt;", "&#x27;", "<!-- c -->", "<http://a>", "![i](x.png)",
           "[x]: http://y", "a\\`b", "x\\", "`start", "end`", "``two`` x", "line\nbreak\r\n",
           "pipe | in | cell"]  # fmt: skip


@pytest.mark.parametrize("value", SAMPLES)
@pytest.mark.parametrize("helper", [md_text, md_code])
def test_markdown_helpers_render_user_text_as_written_wherever_it_stands(helper, value) -> None:
    """In a table cell, a heading, a paragraph and a line of its own, the rendered HTML holds
    no element of the text and reads exactly as it (line breaks as spaces)."""
    expected = " ".join(value.split())
    for where in ("| h |\n|---|\n| {} |", "## T {} T", "para {} end", "{}", "### {}"):
        out = markdown.markdown(where.format(helper(value)), extensions=["tables", "toc"])
        page = Page(out)
        extra = set(page.tags) - {"table", "thead", "tbody", "tr", "th", "td", "h2", "h3", "p"}
        assert extra <= ({"code"} if helper is md_code else set()), (where, out)
        assert expected in " ".join(page.plain.split()), (where, out)


def test_md_text_keeps_ordinary_names_readable_in_the_markdown() -> None:
    """Underscores between letters, dots, dashes and brackets stay as they are in report.md."""
    for name in ("robust_eps_0.005", "Robust control, ε = 0.001", "k_i = 1000", "a-b (c)"):
        assert md_text(name) == name


# --- figures: no mathtext from user text -------------------------------------------------------


def _pixels(draw) -> np.ndarray:
    fig = Figure(figsize=(4, 1), dpi=80)
    draw(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    buf.seek(0)
    return matplotlib.image.imread(buf)


@pytest.mark.parametrize("text", ["pick $\\frac{1}$ place", "$x$ and $y$", "a $ b", "\\$5", "$"])
def test_literal_draws_the_text_as_written(text) -> None:
    """Drawn through plots.literal, a text looks exactly as Matplotlib draws it with math
    parsing off (its characters, ``$`` included)."""
    mine = _pixels(lambda fig: fig.text(0.05, 0.4, plots.literal(text)))
    raw = _pixels(lambda fig: fig.text(0.05, 0.4, text, parse_math=False))
    np.testing.assert_array_equal(mine, raw)


def test_user_text_as_mathtext_fails_to_draw() -> None:
    """The failure plots.literal prevents (a title read as mathtext)."""
    fig = Figure()
    fig.suptitle("pick $\\frac{1}$ place")
    with pytest.raises(ValueError):
        fig.savefig(io.BytesIO(), format="png")


def assert_draws_literally(fig: Figure, *needles: str) -> None:
    """``fig`` renders, and every text of it that holds one of ``needles`` (what a user
    wrote) has each of its ``$`` escaped."""
    fig.savefig(io.BytesIO(), format="png")
    found = [t.get_text() for t in fig.findobj(Text) if any(n in t.get_text() for n in needles)]
    assert found, needles
    for text in found:
        assert text.count("$") == text.count("\\$"), text


def test_plot_figures_draw_user_names_literally(tmp_path) -> None:
    from scara.trajectory import load

    from scara import comparison

    name = "pick $\\frac{1}$ place"
    path = tmp_path / "path.toml"
    path.write_text(SHORT_PATH.replace('name = "short"', f"name = {_toml(name)}"))
    traj = load(path)
    assert_draws_literally(plots.trajectory_3d_figure(traj, dt=0.05), "frac")
    assert_draws_literally(plots.trajectory_time_figure(traj, dt=0.05), "frac")
    t = np.linspace(0.0, 1.0, 50)
    series = {name: np.column_stack([t, t**2])}
    assert_draws_literally(plots.time_series_figure(t, series, [name, "y"], name), "frac")

    @dataclasses.dataclass
    class Run:  # what the figures read of a run; its controller is not a known one
        t: np.ndarray
        controller: str = "no such controller"
        gains: dict = dataclasses.field(default_factory=dict)

        def error(self) -> np.ndarray:
            return np.column_stack([1e-3 * (1 + self.t)] * 4)

    runs = {"run_$x$": Run(t), "other": Run(t)}  # a run's name in words: its own
    assert_draws_literally(comparison.error_figure(runs, title=name), "frac", "$x")
    metrics = {"rms_position_error_m": 1e-3, "max_position_error_m": 2e-3,
               "peak_torque_fraction_of_limit": [0.5], "torque_variation_per_s": [1.0],
               "controller": "no such controller", "gains": {}}  # fmt: skip
    assert_draws_literally(comparison.bar_figure({"run_$x$": metrics, "b": metrics}), "$x")


def _campaign_rows(parameter: str) -> list[dict]:
    """Rows of two runs whose RMS error grows with ``parameter``; one failure of each run,
    its message holding markup and backticks."""
    rng = np.random.default_rng(3)
    rows = []
    for i in range(12):
        p = float(rng.uniform(0.9, 1.1))
        for run in ("a__b__c", "pd"):
            row = {"sample": i, "run": run, parameter: p, "status": "ok", "message": ""}
            if i == 4:
                row.update(status="error", message=f"{HOSTILE} ``x`` in `{run}`")
            else:
                rms = 1e-3 * p + 1e-6 * i
                row.update(rms_position_error_m=rms, max_position_error_m=3 * rms,
                           max_orientation_error_rad=rms, peak_torque_fraction=0.4,
                           saturated_fraction=0.0, normalized_effort_s=5.0)  # fmt: skip
            rows.append(row)
    return rows


def test_campaign_report_and_figures_show_user_text_as_written(tmp_path) -> None:
    from scara.campaign.figures import campaign_figures
    from scara.campaign.report import write_report

    parameter = "mass_scale_<img src=x onerror=alert(2)> $x$"  # a link's name, from the data
    rows = _campaign_rows(parameter)
    runs = [("a__b__c", TITLE), ("pd", "PD & co")]
    figures = campaign_figures(rows, runs, tmp_path)
    config = str(_hostile_folder(tmp_path) / "campaign.toml")
    info = {"name": HOSTILE, "config": config}
    summary = {"campaign": {"samples": 12, "seed": 3}, "runs": {}}
    _, html_path = write_report(tmp_path, summary, rows, runs, figures, info=info)
    page = assert_report_page(html_path, HOSTILE, TITLE, config, f"{HOSTILE} ``x`` in `a__b__c`")
    assert f"mass scale of {parameter[len('mass_scale_') :]}" in page.plain  # as text
    assert page.tags.count("img") == len(figures)  # the figures' images, no other
    assert "scara replay worst/a__b__c.npz --html worst/a__b__c.html" in page.plain
    for fig in figures:
        assert (tmp_path / fig.file).stat().st_size > 10_000


# --- the study: report, replays and figures ----------------------------------------------------


@pytest.fixture(scope="module")
def hostile_study(tmp_path_factory):
    """A short study whose name, path file, path name, URDF path and plug-in controller
    title hold markup and mathtext (a run's name is a file name: only _ . + = - in it)."""
    from scara.study import run_study

    root = tmp_path_factory.mktemp("hostile")
    folder = _hostile_folder(root)
    urdf = folder / "arm <i>x $y$.urdf"
    shutil.copy(Path(__file__).resolve().parents[1] / "robots" / "scara" / "scara.urdf", urdf)
    (folder / "hostile_ctrl.py").write_text(PLUGIN)
    path_file = folder / "path <b>p & $z$.toml"
    path_file.write_text(SHORT_PATH.replace('name = "short"', f"name = {_toml(HOSTILE)}"))
    study = folder / "study.toml"
    study.write_text(
        f"urdf = {_toml(urdf.name)}\n\n[study]\nname = {_toml(HOSTILE)}\n"
        f"path = {_toml(path_file.name)}\n\n"
        '[[runs]]\nname = "a__b__c"\ncontroller = "hostile_ctrl:JointPD"\n'
        "gains = { kp = 1500.0, kd = 250.0 }\nsweep = { kp = [1000.0, 1500.0] }\n\n"
        '[[runs]]\nname = "pd_gravity_1"\ncontroller = "pd_gravity"\n'
        "gains = { kp = 100.0, kd = 40.0 }\n"
    )
    out = root / "out"
    summary = run_study(scenario=study, out=out, progress=False, jobs=1)
    return out, summary, urdf, path_file


def test_study_report_shows_names_paths_and_titles_as_written(hostile_study) -> None:
    out, summary, urdf, path_file = hostile_study
    page = assert_report_page(out / "report.html", HOSTILE, TITLE, str(urdf), str(path_file))
    assert page.plain.count(f"Analysis and control of a SCARA robot: {HOSTILE} study") == 1
    assert page.plain.count(f"SCARA study: {HOSTILE}") == 1  # the page's <title>
    assert "i" not in page.tags  # the URDF's "<i>x" is text
    hrefs = re.findall(r'href="#([^"]+)"', (out / "report.html").read_text())
    assert hrefs and all(h in page.ids for h in hrefs)  # the contents' anchors resolve
    assert f"6.2 {TITLE}" in page.plain  # the controller's heading
    assert re.search(r"Figure \d+\. " + re.escape(TITLE), page.plain)  # its captions
    replays = [a for a in page.attributes if a.startswith("replay/")]
    assert sorted(replays) == ["replay/a__b__c.html", "replay/pd_gravity_1.html"]


def test_study_figures_with_mathtext_in_names_are_written(hostile_study) -> None:
    """The path's name (with $...$) titles the trajectory figures and the plug-in's title the
    controller's figures: all written."""
    out, _, _, _ = hostile_study
    names = ["trajectory_3d.png", "trajectory_time.png", "joint_pd_errors.png",
             "joint_pd_torques.png", "comparison_errors.png", "comparison_bars.png"]  # fmt: skip
    names += [p.name for p in (out / "figures").glob("*_sweep.png")]  # the plug-in run's sweep
    assert len(names) == 7
    for name in names:
        data = (out / "figures" / name).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 10_000, name


def assert_replay_page(path: Path, *texts: str) -> Page:
    """A replay page: its policy admits exactly its own inline scripts (by the SHA-256 of
    each, recomputed here), none of which holds user text; the texts show as text."""
    page = Page(path.read_text(encoding="utf-8"))
    for text in texts:
        assert text in page.plain, text
    assert page.tags.count("script") == len(page.scripts) == 4  # viewer, scene, JSON, clock
    for script in page.scripts:
        assert "alert(1)" not in script and "alert(3)" not in script
    d = page.directives()
    assert d["default-src"] == ["'none'"]
    assert set(d["script-src"]) == {_sha256(s) for s in page.scripts if s}
    assert "'unsafe-inline'" not in d["script-src"] and "'unsafe-eval'" not in d["script-src"]
    assert d["connect-src"] == ["data:"]  # the scene's commands, from data: URLs only
    return page


def test_study_replays_show_the_plug_in_title_as_text_under_their_policy(hostile_study) -> None:
    out, _, _, _ = hostile_study
    assert_replay_page(out / "replay" / "a__b__c.html", TITLE, "run a__b__c")
    assert_replay_page(out / "replay" / "pd_gravity_1.html", "PD control with gravity")


# --- the standalone replay ---------------------------------------------------------------------


def _sweep_run(robot) -> dict:
    t = np.linspace(0.0, 4.0, 201)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    q = lo + (hi - lo) * (0.5 + 0.45 * np.sin(np.outer(t, [1.6, 2.0, 3.0, 4.0])))
    x = np.column_stack([0.3 + 0.1 * np.cos(t), 0.2 + 0.1 * np.sin(t), 0.1 * t / 4, t])
    meta = json.dumps({"name": HOSTILE, "controller": "x:Y", "title": TITLE})
    return {"t": t, "q": q, "x": x, "x_ref": x, "meta": np.array(meta)}


@pytest.fixture(scope="module")
def replay_page(robot, tmp_path_factory):
    """The replay of a run file whose meta holds a hostile name and title."""
    from scara.replay import run_name, standalone_html

    run = _sweep_run(robot)
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    path.write_text(standalone_html(robot, run, run_name(run, "x.npz")), encoding="utf-8")
    return path


def test_standalone_replay_escapes_the_run_files_name_and_title(replay_page) -> None:
    page = assert_replay_page(replay_page, TITLE, f"run {HOSTILE}", HOSTILE)
    assert "b" not in page.tags and "i" not in page.tags


def _chromium(page: Path, profile: Path) -> tuple[str, str]:
    """(the DOM after 3 s of the page's time, the console's messages) in headless Chromium."""
    cmd = [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
           "--virtual-time-budget=3000", "--dump-dom", page.as_uri()]  # fmt: skip
    done = subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=180)
    console = "\n".join(ln for ln in done.stderr.splitlines() if "CONSOLE" in ln)
    return done.stdout, console


def _clock(dom: str) -> float:
    shown = re.search(r'id="scara-time"[^>]*>t = ([0-9.]+) s of 4\.00 s<', dom)
    assert shown, dom[-1500:]
    return float(shown.group(1))


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium not installed (apt-get install chromium)")
def test_chromium_runs_the_replay_under_its_policy_and_refuses_a_slipped_in_script(
    replay_page, tmp_path
) -> None:
    """The page's own scripts run (the viewer plays: its clock advances) with no policy
    violation; a script added after the page was built (as unescaped markup would be) does
    not run, and the console says the policy refused it."""
    dom, console = _chromium(replay_page, tmp_path / "p1")
    assert _clock(dom) > 0.5  # the viewer, its scene and the clock script ran
    assert "Content Security Policy" not in console, console
    html = replay_page.read_text(encoding="utf-8")
    at = html.rindex("</body>")
    slipped = '<pre id="slipped"></pre><script>document.getElementById("slipped")' \
              '.textContent = "ran";</script>'  # fmt: skip
    bad = tmp_path / "slipped.html"
    bad.write_text(html[:at] + slipped + html[at:], encoding="utf-8")
    dom, console = _chromium(bad, tmp_path / "p2")
    assert '<pre id="slipped"></pre>' in dom and ">ran<" not in dom
    assert "Content Security Policy" in console
    assert _clock(dom) > 0.5  # the page's own scripts still run


# --- the identification report -----------------------------------------------------------------


@pytest.fixture(scope="module")
def hostile_identification(tmp_path_factory):
    """A short identification of the arm from a URDF whose path holds markup and mathtext;
    its base parameters' and validation path's names then made hostile too (they come from
    the URDF's joints and the options)."""
    from scara.identification import pipeline

    root = tmp_path_factory.mktemp("identify")
    urdf = _hostile_folder(root) / "arm <i>x $y$.urdf"
    shutil.copy(Path(__file__).resolve().parents[1] / "robots" / "scara" / "scara.urdf", urdf)
    options = pipeline.IdentifyOptions(urdf=str(urdf), periods=1, max_iterations=10,
                                       validation=("seed_path",), tracking=False, payload=0.0)  # fmt: skip
    out = root / "out"
    out.mkdir()
    with warnings.catch_warnings():  # too short to be consistent: not the point here
        warnings.simplefilter("ignore", UserWarning)
        result = pipeline.identify(options, out=out)
    s = json.loads(json.dumps(result.summary))
    rename = {
        r["name"]: f"{r['name']} <b>{i}</b> $x_{i}$" for i, r in enumerate(s["base_parameters"])
    }
    for r in s["base_parameters"]:
        r["name"] = rename[r["name"]]
    for ck in s["consistency"]["checks"]:
        ck["parameter"] = rename.get(ck["parameter"], ck["parameter"])
    key = "path <b>$p$</b> *k*"
    s["validation"] = {key: s["validation"]["seed_path"]}
    hostile = dataclasses.replace(result, summary=s,
                                  validations={key: result.validations["seed_path"]})  # fmt: skip
    return hostile, out, urdf, key, list(rename.values())


def test_identification_report_and_figures_show_user_text_as_written(hostile_identification):
    from scara.identification import report

    result, out, urdf, key, names = hostile_identification
    figures = report.write_figures(result, out)
    result.summary["figures"] = figures
    report.write_report(result, out)
    page = assert_report_page(out / "report.html", urdf.name, f"The path {key}", *names)
    assert "i" not in page.tags and page.tags.count("b") == 0
    for rel in figures:
        assert (out / rel).read_bytes().startswith(b"\x89PNG"), rel
    assert_draws_literally(report.base_parameter_figure(result), "$x_")
    assert_draws_literally(report.torque_validation_figure(result, key), "path <b>")


# --- the adaptive run's paragraph ---------------------------------------------------------------


def test_estimate_paragraph_shows_the_urdfs_parameter_names_as_written() -> None:
    """The base parameters' names (from the URDF's joints) in the adaptive run's table and
    sentences."""
    from scara.estimates_report import estimate_paragraph

    name = "j<b>1</b>.m + *j*_2_.m $x$"
    m = {"pi_parameters": 10, "pi_base_parameters": 1, "pi_free_parameters": 9,
         "pi_converged_fraction": 0.1, "pi_shown_fraction": 0.05, "pi_base_path_identifiable": 1,
         "pi_path_rank": 1, "pi_path_samples": 100, "pi_base_fast": 1, "pi_duration_s": 3.0,
         "pi_base_started_wrong": 1, "pi_base_converged": 1, "pi_shown": 0, "pi_free_moved": 0}  # fmt: skip
    fields = {"true": 2.0, "initial_error": 0.5, "final_error": 0.01, "payload": 1.0,
              "converged": 1.0, "tau_predicted_s": 0.2, "initial_relative_error": 0.25,
              "final_relative_error": 0.005, "tau_measured_s": 0.3}  # fmt: skip
    m.update({f"pi_base:{name}:kg:{k}": v for k, v in fields.items()})
    lines, _ = estimate_paragraph(m, 3.0, "")
    page = Page(markdown.markdown("\n".join(lines), extensions=["tables"]))
    assert "b" not in page.tags and "em" not in page.tags and "strong" in page.tags
    assert page.plain.count(name) >= 3  # the table's row, what converged, the payload
