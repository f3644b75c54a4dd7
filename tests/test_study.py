"""`scara study` end to end on a shortened scenario, and the CLI's error paths."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scara.clik import ClikResult
from scara.simulation import SimResult
from scara.study import control_metrics

from scara.cli import main

CLIK_RUNS = ["inverse", "transpose", "pseudoinverse", "second_order", "pseudoinverse_joint_range"]
CONTROL_RUNS = [
    "robust_eps_0.005",
    "robust_eps_0.001",
    "robust_eps_0.01",
    "adaptive",
    "operational_space_integral",
    "operational_space_plain",
    "computed_torque",
    "pd_gravity",
]
FIGURES = [
    "ellipsoids_th2_90deg.png",
    "ellipsoids_th2_45deg.png",
    "ellipsoids_th2_20deg.png",
    "ellipsoids_th2_5deg.png",
    "manipulability_vs_th2.png",
    "trajectory_3d.png",
    "trajectory_time.png",
    "clik_errors.png",
    "clik_manipulability.png",
    "robust_errors.png",
    "robust_torques.png",
    "robust_accelerations.png",
    "robust_eps_0.005_p_sweep.png",
    "adaptive_errors.png",
    "adaptive_parameters.png",
    "osc_errors.png",
    "osc_torques.png",
    "computed_torque_errors.png",
    "computed_torque_torques.png",
    "computed_torque_accelerations.png",
    "pd_gravity_errors.png",
    "pd_gravity_torques.png",
    "pd_gravity_accelerations.png",
]


def test_study_writes_every_file(short_study) -> None:
    out, _, _ = short_study
    expected = ["summary.json", "report.md", "report.html"]
    expected += [f"clik/{n}.npz" for n in CLIK_RUNS] + [f"control/{n}.npz" for n in CONTROL_RUNS]
    expected += [f"replay/{n}.html" for n in CONTROL_RUNS] + [f"figures/{f}" for f in FIGURES]
    missing = [p for p in expected if not (out / p).is_file() or (out / p).stat().st_size == 0]
    assert missing == []
    leftovers = [p.name for p in out.parent.iterdir() if p.name.startswith(".")]
    assert leftovers == []  # the temporary build folder is gone
    report = (out / "report.md").read_text()
    for section in (
        "## 2. Kinematics",
        "## 4. Trajectory planning",
        "## 5. Inverse kinematics",
        "### 6.4 Operational-space inverse dynamics",
        "### 6.5 Computed-torque control",
        "### 6.6 PD control with gravity compensation",
    ):
        assert section in report
    assert report.count("**Conclusion.**") >= 6
    for f in FIGURES:
        assert f"figures/{f}" in report


def test_summary_agrees_with_metrics_recomputed_from_the_run_files(short_study) -> None:
    out, _, _ = short_study
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary["clik"]) == sorted(CLIK_RUNS)
    assert sorted(summary["control"]) == sorted(CONTROL_RUNS)
    for name in CLIK_RUNS:
        recomputed = ClikResult.load(out / "clik" / f"{name}.npz").metrics()
        for key, value in recomputed.items():
            assert summary["clik"][name][key] == pytest.approx(value, rel=1e-12, abs=1e-15), (
                name,
                key,
            )
    for name in CONTROL_RUNS:
        run = SimResult.load(out / "control" / f"{name}.npz")
        recomputed = control_metrics(run)
        for key in (
            "max_position_error_m",
            "rms_position_error_m",
            "max_orientation_error_rad",
            "peak_torque",
        ):
            np.testing.assert_allclose(summary["control"][name][key], recomputed[key], rtol=1e-12)
        with np.load(out / "control" / f"{name}.npz") as npz:
            for key in ("t", "q", "dq", "ddq", "tau", "x", "x_ref"):
                assert key in npz.files
                assert npz[key].shape[0] == npz["t"].shape[0]


def test_existing_output_folder_is_not_mixed_with_a_new_run(short_study, capsys) -> None:
    out, _, scenario = short_study
    before = sorted(p.name for p in out.rglob("*"))
    assert (
        main(["study", "--scenario", str(scenario), "--out", str(out), "--no-figures", "--quiet"])
        == 2
    )
    assert "exists and is not empty; pass --overwrite" in capsys.readouterr().err
    assert sorted(p.name for p in out.rglob("*")) == before


def test_no_figures_writes_runs_summary_and_a_report_without_figures(short_study, tmp_path):
    _, _, scenario = short_study
    out = tmp_path / "bench"
    assert (
        main(["study", "--scenario", str(scenario), "--out", str(out), "--no-figures", "--quiet"])
        == 0
    )
    assert (out / "summary.json").is_file() and (out / "control" / "adaptive.npz").is_file()
    assert not (out / "figures").exists() and (out / "report.md").is_file()
    assert "<img" not in (out / "report.md").read_text()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["study", "--scenario", "no/such/file.toml", "--quiet"], "scenario file not found"),
        (["replay", "missing.npz", "--html", "x.html"], "file not found"),
    ],
)
def test_cli_errors_are_one_line_with_nonzero_status(argv, message, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_malformed_scenario_is_one_line_error(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("waypoints = [[0.3, 0.2, 0.0]]\n")
    assert main(["study", "--scenario", str(bad), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.toml" in err and len(err.splitlines()) == 1


def test_npz_that_is_not_a_run_is_refused(tmp_path: Path, capsys) -> None:
    np.savez(tmp_path / "x.npz", a=np.zeros(3))
    assert main(["replay", str(tmp_path / "x.npz"), "--html", str(tmp_path / "x.html")]) == 2
    assert "not a run of this package" in capsys.readouterr().err


def test_unwritable_output_folder_is_one_line_error(short_study, tmp_path: Path, capsys) -> None:
    _, _, scenario = short_study
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert (
        main(["study", "--scenario", str(scenario), "--out", str(blocker / "out"), "--quiet"]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert "cannot write the output folder" in err and len(err.splitlines()) == 1
