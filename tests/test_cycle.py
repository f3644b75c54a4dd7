"""``scara cycle``: the standard cycle's geometry, its bad inputs (one line, exit 2, nothing
written), an edited URDF moving the cycle time the expected way, the drive sizing's motor
model, and the whole command with short options (slow)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from utils import edited_urdf

from scara.apps.cycle import sizing, tracking
from scara.apps.cycle.config import CycleSpec, cycle_path, default_place
from scara.apps.cycle.pipeline import CycleOptions, cycle
from scara.cli import main
from scara.model.robot import load_robot
from scara.model.urdf import example_robot_urdf, write_variant
from scara.motion.timing_optimal import JointPath

QUICK = dict(controllers=False, sizing=False, grid_step=2e-3)


def test_the_standard_cycle_is_25_305_25_mm_with_rounded_corners() -> None:
    robot = load_robot()
    spec = CycleSpec()
    prims = cycle_path(robot, spec)
    path = JointPath(robot, prims)
    r = spec.corner_radius
    half = 2 * (spec.stroke - r) + (spec.travel - 2 * r) + 2 * (np.pi * r / 2)
    assert path.length == pytest.approx(2 * half, rel=1e-12)
    assert path.corners() == [5]  # the arm stops only at the place, where the path turns back
    pick, place = prims[0].start[:3], prims[4].end[:3]
    assert np.linalg.norm(place - pick) == pytest.approx(spec.travel, abs=1e-12)
    top = max(p.end[2] for p in prims)
    assert top - pick[2] == pytest.approx(spec.stroke, abs=1e-12)
    centre, z = default_place(robot, spec)
    assert np.linalg.norm(centre) == pytest.approx(np.hypot(0.5, 0.5), abs=1e-9)  # elbow at 90
    assert np.allclose(0.5 * (pick + place), [*centre, z], atol=1e-12)
    assert prims[-1].end == pytest.approx(prims[0].start, abs=1e-12)  # back where it started


def test_at_moves_the_cycle_and_stroke_and_travel_change_it() -> None:
    robot = load_robot()
    spec = CycleSpec().with_options(at=(0.6, 0.2), stroke=0.05, travel=0.2)
    prims = cycle_path(robot, spec)
    pick, place = prims[0].start[:3], prims[4].end[:3]
    assert np.allclose(0.5 * (pick + place)[:2], [0.6, 0.2], atol=1e-12)
    assert np.linalg.norm(place - pick) == pytest.approx(0.2, abs=1e-12)
    radial = np.array([0.6, 0.2]) / np.hypot(0.6, 0.2)
    assert abs((place - pick)[:2] @ radial) < 1e-12  # across: square to the reach
    assert max(p.end[2] for p in prims) - pick[2] == pytest.approx(0.05, abs=1e-12)


def _refused(capsys, tmp_path: Path, *args: str, match: str) -> None:
    out = tmp_path / "out"
    status = main(["cycle", "-q", "--out", str(out), *args])
    err = capsys.readouterr().err.strip()
    assert status == 2, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("scara: error: ") and match in err, err
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--stroke", "0"], "stroke must be a length in (0, 10] m, got 0 m"),
        (["--stroke", "-0.01"], "stroke must be a length in (0, 10] m"),
        (["--travel", "0"], "travel must be a length"),
        (["--at", "1.5", "0"], "outside the annulus"),
        (["--payload", "40"], "'joint3' needs"),
        (["--payload", "-1"], "payload must be >= 0 kg"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_nothing_written(capsys, tmp_path, args, match) -> None:
    _refused(capsys, tmp_path, *args, match=match)


def test_unbounded_limits_in_the_urdf_are_refused(capsys, tmp_path) -> None:
    urdf = edited_urdf(tmp_path, 'effort="100" velocity="3.0"', 'effort="inf" velocity="3.0"')
    _refused(capsys, tmp_path, "--urdf", str(urdf), match="inf is not a finite number")


def test_an_arm_that_is_not_a_scara_is_refused(capsys, tmp_path) -> None:
    ur5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    _refused(capsys, tmp_path, "--urdf", str(ur5), match="not a SCARA")


def test_a_toppra_failure_is_one_line(capsys, tmp_path, monkeypatch) -> None:
    import toppra

    monkeypatch.setattr(toppra.algorithm.TOPPRA, "compute_parameterization",
                        lambda self, a, b, return_data=False: (None, None, None))  # fmt: skip
    _refused(capsys, tmp_path, "--no-controllers", "--no-sizing", match="no feasible timing")


def test_an_edited_urdf_moves_the_cycle_time_the_expected_way(tmp_path) -> None:
    base = cycle(CycleOptions(**QUICK)).timing.duration
    weak = edited_urdf(tmp_path, 'effort="200" velocity="3.0"', 'effort="100" velocity="3.0"')
    slower = cycle(CycleOptions(urdf=str(weak), **QUICK)).timing.duration
    assert slower > 1.05 * base  # joint 1 limits the cycle: half its torque costs time
    heavier = write_variant(tmp_path / "heavy.urdf", masses={"link2": 22.5})  # link 2 + 50 %
    assert cycle(CycleOptions(urdf=str(heavier), **QUICK)).timing.duration > base


def test_a_reduction_changes_the_joint_as_a_held_motor_would() -> None:
    robot = load_robot(payload=2.0)
    other = sizing.with_reduction(robot, 0, 1.5)
    assert other.effort_limit[0] / other.gear_ratio[0] == pytest.approx(
        robot.effort_limit[0] / robot.gear_ratio[0])  # fmt: skip
    assert other.velocity_limit[0] * other.gear_ratio[0] == pytest.approx(
        robot.velocity_limit[0] * robot.gear_ratio[0])  # fmt: skip
    assert other.model.armature[0] == pytest.approx(
        other.gear_ratio[0] ** 2 * robot.rotor_inertia[0]
    )
    assert other.viscous_friction[0] == pytest.approx(
        other.gear_ratio[0] ** 2 * robot.motor_friction[0]
    )
    assert robot.model.armature[0] == pytest.approx(100.0**2 * 1e-3)  # the original is untouched
    assert np.array_equal(other.effort_limit[1:], robot.effort_limit[1:])


def test_first_to_reach_takes_the_fastest_timing_that_holds_the_error() -> None:
    rows = {"a": [{"slowdown": 1.0, "max_position_error_m": 2e-3},
                  {"slowdown": 1.5, "max_position_error_m": 5e-4}],
            "b": [{"slowdown": 1.0, "max_position_error_m": 9e-4},
                  {"slowdown": 1.5, "max_position_error_m": 8e-5}]}  # fmt: skip
    first = tracking.first_to(rows)
    assert first["0.001"] == {"run": "b", "slowdown": 1.0, "max_position_error_m": 9e-4}
    assert first["0.0001"]["run"] == "b" and first["0.0001"]["slowdown"] == 1.5


@pytest.mark.slow
def test_the_command_writes_its_json_run_file_figures_and_report(capsys, tmp_path) -> None:
    from scara.motion.clik import ClikResult

    out = tmp_path / "cycle"
    status = main(["cycle", "-q", "--out", str(out), "--sweep-points", "3", "--slowdowns", "1",
                   "1.5", "--grid-step", "2e-3"])  # fmt: skip
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert captured.out.strip().splitlines()[-1] == f"report: {out}/report.html"
    s = json.loads((out / "cycle.json").read_text())
    assert 0.5 < s["cycle_time_s"] < 2.0
    assert {r["joint"] for r in s["joints"]} == {"joint1", "joint2", "joint3", "joint4"}
    assert all(r["limit"] in ("torque", "velocity", None) for r in s["segments"])
    assert len(s["gear_sweep"]["joints"]) == 4
    assert set(s["controllers"]["runs"]) >= {"computed_torque", "adaptive"}
    assert s["provenance"]["urdf"]["sha256"]
    ref = ClikResult.load(out / "trajectory.npz")
    assert ref.t[-1] == pytest.approx(s["cycle_time_s"], abs=1e-3)
    assert ref.metrics()["max_position_error_m"] < 1e-9  # the exact joint path
    for f in s["figures"]:
        assert (out / f).is_file()
    assert "Cycle time" in (out / "report.md").read_text()


def test_a_study_file_can_name_the_time_optimal_trajectory(tmp_path) -> None:
    from scara.apps.study_config import load_study
    from scara.motion.trajectory import scenario_text

    timing = cycle(CycleOptions(**QUICK)).timing
    path = timing.path
    (tmp_path / "optimal.toml").write_text(scenario_text("optimal", path.primitives,
                                                         timing.profile()))  # fmt: skip
    study = tmp_path / "study.toml"
    study.write_text('[study]\nname = "on_the_optimal_cycle"\npath = "optimal.toml"\n'
                     'payload = 2.0\n\n[[runs]]\nname = "computed_torque"\n'
                     'controller = "computed_torque"\ngains = { kp = 50.0, kd = 150.0 }\n')  # fmt: skip
    cfg = load_study(study)
    assert cfg.duration == pytest.approx(timing.duration, rel=1e-12)
    assert [r.name for r in cfg.runs] == ["computed_torque"]
