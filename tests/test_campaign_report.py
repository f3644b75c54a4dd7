"""The campaign's figures and report (scara.campaign.figures, scara.campaign.report) on
synthetic rows with a known dependence: the RMS error grows with the payload, the mass
scale has no effect, the Coulomb scale is fixed. Percentiles and rank correlations are
recomputed here with NumPy and SciPy; nothing is simulated, so the file takes a few seconds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.image import imread
from scara.campaign.figures import METRICS, campaign_figures, most_influential, run_values
from scara.campaign.report import number, write_report
from scipy.stats import spearmanr

N = 60  # samples
RUNS = [
    ("robust_eps_0.005", "robust, ε = 0.005"),
    ("pd_gravity", "PD with gravity compensation"),
    ("broken", "a run that always fails"),
    ("short", "a run with two rows"),
]
DIVERGED = (3, 17, 41)  # samples of robust_eps_0.005 that diverge
SATURATED = (5, 22)  # samples of pd_gravity that saturate out (they keep their metrics)


def _metrics(rms: float) -> dict[str, float]:
    return {
        "rms_position_error_m": rms,
        "max_position_error_m": 3.0 * rms,
        "max_orientation_error_rad": 2.0 * rms,
        "peak_torque_fraction": min(1.0, 200.0 * rms),
        "saturated_fraction": 0.0,
        "settled_max_position_error_m": 2.0 * rms,
        "settled_max_orientation_error_rad": 1.5 * rms,
        "normalized_effort_s": 2.0e5 * (1.0 + 1e3 * rms),
        "boundary_layer_fraction": 0.5,  # a controller's own column: ignored
    }


def make_rows(seed: int = 7, n: int = N) -> list[dict]:
    """rms = scale * (1 + payload_kg) + small noise; mass_scale varies without effect."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        params = {
            "mass_scale": float(rng.uniform(0.9, 1.1)),
            "payload_kg": float(rng.uniform(0.0, 4.0)),
            "coulomb_scale": 1.2,
            "q0_offset_1": float(rng.normal(0.0, 0.01)),
            "noise_seed": float(rng.integers(0, 2**31)),
        }
        for name, scale in (("robust_eps_0.005", 1e-3), ("pd_gravity", 2e-2)):
            rms = scale * (1.0 + params["payload_kg"]) + float(rng.normal(0.0, 0.02 * scale))
            row = {"sample": i, "run": name, **params, "status": "ok", "message": ""}
            if name == "robust_eps_0.005" and i in DIVERGED:
                row.update(status="diverged", message=f"state not finite at t = {i / 10} s")
            else:
                row.update(_metrics(rms))
                if name == "pd_gravity" and i in SATURATED:
                    row.update(
                        status="saturated-out", message="joint 2 at its limit 40% of the time"
                    )
            rows.append(row)
        if i < 5:
            rows.append(
                {
                    "sample": i,
                    "run": "broken",
                    **params,
                    "status": "error",
                    "message": "reference outside the joint range",
                }
            )
        if i < 2:
            rows.append(
                {
                    "sample": i,
                    "run": "short",
                    **params,
                    "status": "ok",
                    "message": "",
                    **_metrics(1e-3 * (1 + i)),
                }
            )
    return rows


def make_summary(rows: list[dict]) -> dict:
    """The summary as the runner writes it, recomputed here with numpy.percentile."""
    out = {}
    for name, _ in RUNS:
        mine = [r for r in rows if r["run"] == name]
        entry = {
            "samples": len(mine),
            "failures": {
                s: sum(r["status"] == s for r in mine)
                for s in ("diverged", "saturated-out", "error")
            },
        }
        for key in METRICS:
            v = np.array([r[key] for r in mine if r.get(key) is not None])
            if v.size:
                p5, p50, p95, p99 = np.percentile(v, [5, 50, 95, 99])
                entry[key] = {"p5": p5, "p50": p50, "p95": p95, "p99": p99, "worst": v.max()}
        out[name] = entry
    camp = {"samples": N, "seed": 7, "runs": [n for n, _ in RUNS], "saturated_out": 0.25}
    return {"campaign": camp, "runs": out}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    folder = tmp_path_factory.mktemp("campaign")
    rows = make_rows()
    figures = campaign_figures(rows, RUNS, folder)
    summary = make_summary(rows)
    write_report(folder, summary, rows, RUNS, figures, info={"config": "campaign.toml"})
    md = (folder / "report.md").read_text(encoding="utf-8")
    html = (folder / "report.html").read_text(encoding="utf-8")
    return folder, rows, figures, md, html


def _rms(rows, run):
    mine = [r for r in rows if r["run"] == run and r.get("rms_position_error_m") is not None]
    return mine, np.array([r["rms_position_error_m"] for r in mine])


def test_most_influential_is_the_payload_with_the_rank_correlation_scipy_gives():
    rows = make_rows()
    for run in ("robust_eps_0.005", "pd_gravity"):
        best = most_influential(rows, run)
        mine, rms = _rms(rows, run)
        expected = spearmanr([r["payload_kg"] for r in mine], rms).statistic
        assert best is not None and best.parameter == "payload_kg"
        assert best.rho > 0.95, f"{run}: rho {best.rho:.3f} for a near-linear dependence"
        assert abs(best.rho - expected) < 1e-12


def test_noise_seed_is_never_ranked_even_when_it_correlates_perfectly():
    rows = make_rows()
    mine, rms = _rms(rows, "robust_eps_0.005")
    for rank, k in enumerate(np.argsort(rms)):
        mine[k]["noise_seed"] = float(rank)  # rank correlation 1 with the error
    best = most_influential(rows, "robust_eps_0.005")
    assert best is not None and best.parameter == "payload_kg"


def test_most_influential_is_none_without_ten_results_or_a_varying_parameter():
    rows = make_rows()
    nine = [r for r in rows if r["sample"] < 9]
    assert most_influential(nine, "pd_gravity") is None  # 9 pairs: too few
    assert most_influential([r for r in rows if r["sample"] < 10], "pd_gravity") is not None
    assert most_influential(rows, "broken") is None  # only failed rows
    assert most_influential(rows, "short") is None  # two rows
    assert most_influential(rows, "no such run") is None
    fixed = [{**r, "mass_scale": 1.0, "payload_kg": 1.0, "q0_offset_1": 0.0} for r in rows]
    assert most_influential(fixed, "robust_eps_0.005") is None  # noise_seed alone varies
    nan = [{**r, "rms_position_error_m": math.nan} for r in rows]
    assert most_influential(nan, "robust_eps_0.005") is None


def test_every_figure_is_a_nontrivial_png_under_figures(campaign):
    folder, _, figures, _, _ = campaign
    assert len(figures) == len(METRICS) + 2
    assert len({f.file for f in figures}) == len(figures)
    for file, caption in figures:
        path = folder / file
        assert file.startswith("figures/") and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        image = imread(path)
        assert image.shape[0] > 300 and image.shape[1] > 600, f"{file}: {image.shape}"
        assert image[..., :3].std() > 0.05, f"{file} is nearly blank"
        assert len(caption) > 40


def test_failed_rows_are_left_out_of_the_figures_and_counted_in_the_captions(campaign):
    _, rows, figures, _, _ = campaign
    assert run_values(rows, "robust_eps_0.005", "rms_position_error_m").size == N - len(DIVERGED)
    assert run_values(rows, "pd_gravity", "rms_position_error_m").size == N  # saturated-out kept
    by_file = dict(figures)
    for key in METRICS:
        caption = by_file[f"figures/{key}.png"]
        assert f"{len(DIVERGED)} of robust_eps_0.005" in caption
        assert "5 of broken" in caption and "pd_gravity" not in caption
        assert "saturated out" in caption


def test_report_tables_hold_the_percentiles_of_the_rows(campaign):
    _, rows, _, md, _ = campaign
    assert "### RMS position error [mm]" in md and "median [mm]" in md
    for run, _ in RUNS[:2]:
        _, rms = _rms(rows, run)
        table = md.split("### RMS position error [mm]")[1].split("###")[0]
        row = next(line for line in table.splitlines() if line.startswith(f"| {dict(RUNS)[run]} |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        # n, min, p5, median, p95, p99, max: N = 60 supports p5 and p95 (20), not p99 (100)
        expected = [rms.min(), *np.percentile(rms, [5, 50, 95])]
        assert cells[2:6] == [number(v * 1e3) for v in expected], run
        assert cells[6] == "–" and cells[7] == number(rms.max() * 1e3), run
        assert cells[1] == f"{rms.size} of {len([r for r in rows if r['run'] == run])}"
    effort = [
        r["normalized_effort_s"]
        for r in rows
        if r["run"] == "pd_gravity" and "normalized_effort_s" in r
    ]
    assert f" {number(float(np.percentile(effort, 50)))} |" in md
    assert "× 10⁵" in md  # the effort, about 2 × 10^5 s
    assert "p99 from 100" in md  # the rule is stated


def test_report_tables_fall_back_on_the_rows_without_a_summary(campaign, tmp_path):
    _, rows, figures, md, _ = campaign
    write_report(tmp_path, {"campaign": {"samples": N, "seed": 7}}, rows, RUNS, figures)
    mine = (tmp_path / "report.md").read_text(encoding="utf-8")
    section = lambda text: text.split("## Statistics per metric")[1].split("## Figures")[0]  # noqa: E731
    assert section(mine) == section(md)  # (the figures are sized from files in their folder)


def test_report_sentences_come_from_the_rows(campaign):
    _, rows, _, md, _ = campaign
    mine, rms = _rms(rows, "robust_eps_0.005")
    rho = spearmanr([r["payload_kg"] for r in mine], rms).statistic
    n = len(rms)
    half = 1.959964 * math.sqrt(1.06 / (n - 3))  # Fisher's z, Fieller-Hartley-Pearson
    low, high = math.tanh(math.atanh(rho) - half), math.tanh(math.atanh(rho) + half)
    assert (
        f"depends most on the payload (`payload_kg`, Spearman ρ = {rho:.2f} (n = {n}, "
        f"95 % CI {low:.2f} to {high:.2f}))"
    ) in md
    worst = mine[int(np.argmax(rms))]
    assert (
        f"On {N} samples ({N - len(DIVERGED)} with a result) the median RMS position error was "
        f"{number(np.percentile(rms, 50) * 1e3)} mm (between {number(rms.min() * 1e3)} mm and "
        f"{number(rms.max() * 1e3)} mm; too few samples for a 99th percentile); the worst "
        f"sample (sample {worst['sample']}, "
        f"payload = {number(worst['payload_kg'])} kg) reached {number(rms.max() * 1e3)} mm."
    ) in md
    assert f"; {len(DIVERGED)} samples diverged." in md
    assert f"; {len(SATURATED)} samples saturated out." in md
    assert "scara replay worst/pd_gravity.npz --html worst/pd_gravity.html" in md
    assert "None of the 5 samples gave a result" in md  # the run that always fails
    assert "scara replay worst/broken.npz" not in md


def test_report_counts_the_failures_and_quotes_their_messages(campaign):
    _, _, _, md, _ = campaign
    n_failed = len(DIVERGED) + len(SATURATED) + 5
    assert f"{n_failed} of the {2 * N + 5 + 2} simulations failed" in md
    assert "| a run that always fails | 5 | 0 | 0 | 5 |" in md
    assert f"| robust, ε = 0.005 | {N} | {len(DIVERGED)} | 0 | 0 |" in md
    assert "`reference outside the joint range`" in md
    assert "`coulomb_scale` (fixed at 1.20)" in md and "noise_seed" in md


def test_report_html_shows_every_figure(campaign):
    folder, _, figures, _, html = campaign
    assert html.count("<img") == len(figures)
    for file, _ in figures:
        assert f'src="{file}"' in html
    assert "<table>" in html and "max-width:1100px" in html
    assert not [p.name for p in folder.iterdir() if p.name.startswith(".")]  # atomic writes


def test_a_campaign_where_everything_failed_still_gets_figures_and_a_report(tmp_path):
    rows = [
        {"sample": i, "run": n, "payload_kg": 1.0 + i, "status": "diverged", "message": "x"}
        for i in range(3)
        for n, _ in RUNS[:2]
    ]
    figures = campaign_figures(rows, RUNS[:2], tmp_path)
    write_report(tmp_path, {"campaign": {"samples": 3, "seed": 0}}, rows, RUNS[:2], figures)
    assert all((tmp_path / f).stat().st_size > 5000 for f, _ in figures)
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "None of the 3 samples gave a result" in md and "6 of the 6 simulations failed" in md


def test_a_three_sample_campaign_claims_no_tail_percentile_no_correlation_and_no_box(tmp_path):
    """At 3 samples: min, median and max with the count, no p5/p95/p99, no rank correlation
    (with the reason and the rule), medians instead of boxes, no 99th-percentile line."""
    rows = [r for r in make_rows() if r["sample"] < 3 and r["run"] in ("pd_gravity",)]
    runs = [RUNS[1]]
    figures = campaign_figures(rows, runs, tmp_path)
    write_report(tmp_path, {"campaign": {"samples": 3, "seed": 7}}, rows, runs, figures)
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    _, rms = _rms(rows, "pd_gravity")
    table = md.split("### RMS position error [mm]")[1].split("###")[0]
    row = next(line for line in table.splitlines() if line.startswith("| PD with gravity"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1:] == ["3 of 3", number(rms.min() * 1e3), "–",
                         number(float(np.median(rms)) * 1e3), "–", "–",
                         number(rms.max() * 1e3)]  # fmt: skip
    assert "99th percentile" not in md.split("## Statistics per metric")[0].replace(
        "too few samples for a 99th percentile", ""
    )
    assert "Spearman" not in md.split("## Figures")[0]
    assert "3 samples with a result are too few for a rank correlation (it needs 10)" in md
    captions = dict(figures)
    assert "no box: too few for quartiles" in captions["figures/rms_position_error_m.png"]
    assert "whiskers" not in " ".join(captions.values())
    assert (
        "the 99th percentile needs 100 samples" in captions["figures/rms_position_error_m_cdf.png"]
    )
    assert "figures/rms_position_error_m_vs_parameter.png" not in captions  # nothing to rank
    assert "max_orientation_error_rad" in md  # named for what it is: the whole-run value


def test_a_200_sample_campaign_gives_every_percentile_boxes_and_intervals(tmp_path):
    """At 200 samples: p5, p95 and p99 as NumPy computes them, boxes with whiskers, the
    99th-percentile line, and the rank correlation with n and its interval."""
    rows = [r for r in make_rows(n=200) if r["run"] == "pd_gravity"]
    runs = [RUNS[1]]
    figures = campaign_figures(rows, runs, tmp_path)
    write_report(tmp_path, {"campaign": {"samples": 200, "seed": 7}}, rows, runs, figures)
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    _, rms = _rms(rows, "pd_gravity")
    table = md.split("### RMS position error [mm]")[1].split("###")[0]
    row = next(line for line in table.splitlines() if line.startswith("| PD with gravity"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    expected = [rms.min(), *np.percentile(rms, [5, 50, 95, 99]), rms.max()]
    assert cells[1:] == ["200 of 200", *(number(v * 1e3) for v in expected)]
    assert f"and the 99th percentile {number(np.percentile(rms, 99) * 1e3)} mm" in md
    assert "Spearman ρ = " in md and "(n = 200, 95 % CI " in md
    captions = dict(figures)
    assert "whiskers reach the furthest sample" in captions["figures/rms_position_error_m.png"]
    assert "and the 99th percentile)" in captions["figures/rms_position_error_m_cdf.png"]
    assert "figures/rms_position_error_m_vs_parameter.png" in captions


def test_numbers_are_formatted_for_people():
    assert number(2.09e5) == "2.09 × 10⁵"
    assert number(-4.561e-5) == "-4.56 × 10⁻⁵"
    assert number(0.00123456) == "0.00123"
    assert number(1234.0) == "1230"
    assert number(45.0) == "45.0"
    assert number(0.99996) == "1.00"
    assert number(9999.6) == "1.00 × 10⁴"
    assert number(0.0) == "0" and number(math.nan) == "n/a"
