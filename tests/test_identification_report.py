"""The identification's figures and report (scara.identification.report) on a short
identification: one excitation period, a few optimiser iterations, the seed path alone."""

from __future__ import annotations

import dataclasses

import pytest
from scara.campaign.report import number
from scara.identification import pipeline, report

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def identification(tmp_path_factory):
    out = tmp_path_factory.mktemp("identify")
    options = pipeline.IdentifyOptions(periods=1, max_iterations=20, validation=("seed_path",))
    return pipeline.identify(options, out=out), out


@pytest.fixture(scope="module")
def written(identification):
    result, out = identification
    figures = report.write_figures(result, out)
    result.summary["figures"] = figures
    report.write_report(result, out)
    return result, out, figures


def test_figures_are_png_files(written):
    _, out, figures = written
    assert figures == [
        "figures/excitation.png",
        "figures/base_parameters.png",
        "figures/validation_seed_path.png",
        "figures/tracking.png",
    ]
    for rel in figures:
        data = (out / rel).read_bytes()
        assert len(data) > 10_000 and data.startswith(PNG), rel


def test_report_holds_the_key_numbers(written):
    result, out, figures = written
    md = (out / "report.md").read_text(encoding="utf-8")
    s = result.summary
    key = md.split("## Excitation")[0]
    assert "## Key results" in key
    assert number(s["condition_number"]["optimised"]) in key
    assert number(s["condition_number"]["seed_path"]) in key
    p = s["payload_kg"]
    assert report.payload_text(p) in key
    assert abs(float(report.to_std(p["estimate"], p["std"])) - p["estimate"]) < p["std"]
    for label in ("nominal", "identified", "true"):
        assert report._mm(s["tracking"][label]["rms_position_error_m"]) in key
    for section in ("## Excitation", "## Measurement", "## Estimation", "## Physical consistency",
                    "## Payload", "## Validation", "## Tracking"):  # fmt: skip
        assert section in md
    for row in s["base_parameters"]:
        assert f"`{row['name']}`" in md
    for k, rel in enumerate(figures, 1):
        assert (
            f'<a href="{rel}" title="open the full-size figure"><img src="{rel}" alt="Figure {k}"'
            in md
        )
        assert f"**Figure {k}.**" in md
    assert "[identified.urdf](identified.urdf)" in md
    html = (out / "report.html").read_text(encoding="utf-8")
    assert html.startswith("<!doctype html>") and "<table>" in html
    assert 'src="figures/excitation.png"' in html


def test_report_without_figures_payload_or_provenance(identification, tmp_path):
    result, _ = identification
    summary = {**result.summary, "payload_kg": None, "tracking": None}
    summary.pop("figures", None)
    summary.pop("provenance", None)
    bare = dataclasses.replace(result, summary=summary)
    report.write_report(bare, tmp_path)
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "![Figure" not in md  # no figure written into this folder: none embedded
    assert "No payload experiment" in md and "## Tracking" not in md
    assert "## Provenance" not in md
    assert (tmp_path / "report.html").is_file()


def test_units_and_numbers(identification):
    model = identification[0].model
    unit = report.parameter_unit
    assert unit("joint3.m + joint4.m", model) == "kg"
    assert unit("joint2.mcy - joint3.mcy", model) == "kg m"
    assert unit("joint1.armature + 0.25 joint2.m + joint1.Izz", model) == "kg m²"
    assert unit("joint3.armature", model) == "kg"
    assert unit("joint3.Fv", model) == "N s/m" and unit("joint1.Fv", model) == "N m s/rad"
    assert unit("joint3.Fc", model) == "N" and unit("joint4.Fc", model) == "N m"
    assert report.to_std(17.62054, 0.002) == "17.621"
    assert report.to_std(17.6, 0.5) == "17.6"
    assert report.to_std(0.0, 1e-3) == "0"
    assert report.to_std(2.99950371, 5.9e-4) == "2.9995"


def test_report_without_a_consistent_parameter_set(identification, tmp_path):
    """When no physical parameter set reproduces the estimate, the pipeline writes no
    identified.urdf and runs no identified model: the report says so instead of failing."""
    import copy

    result, _ = identification
    broken = copy.copy(result)
    s = copy.deepcopy(result.summary)
    s["consistency"]["reconstruction"]["consistent"] = False
    s["tracking"].pop("identified")
    broken.summary = s
    broken.runs = {k: v for k, v in result.runs.items() if k != "tracking_identified"}
    broken.identified_urdf = None
    figures = report.write_figures(broken, tmp_path)
    broken.summary["figures"] = figures
    report.write_report(broken, tmp_path)
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "no identified.urdf is written" in md
    tracking = md.split("## Tracking")[1]
    assert "nominal" in tracking and "| identified" not in tracking
