"""The demanding scenario (scenarios/fast_cycle.toml) and the comparison table.

The cycle must demand what the issue asks of it, measured on its joint reference (the
second-order CLIK result) with the plant's inverse dynamics: one joint above 60 % of its
effort limit and above 50 % of its velocity limit. Its study runs every registered
controller on one plant with saturation, hard stops, sensors and Coulomb friction the
controllers do not know, and its comparison table marks the best value of each column.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scara.control import CONTROLLERS
from scara.simulation import SimResult
from scara.study_config import load_study

import scara
from scara import clik, comparison
from scara import dynamics as dyn
from scara.cli import main

FAST = scara.data_path("scenarios/fast_cycle.toml")


@pytest.fixture(scope="module")
def cfg():
    return load_study(FAST)


def test_the_cycle_needs_over_60_percent_effort_and_50_percent_velocity(cfg) -> None:
    model = scara.load_robot(cfg.urdf)
    plant = scara.load_robot(cfg.urdf, payload=cfg.payload)
    ref = clik.solve(model, scara.trajectory.load(cfg.path_file), "second_order", dt=cfg.dt)
    speed = np.abs(ref.dq).max(axis=0) / model.velocity_limit
    tau = np.array([dyn.inverse_dynamics(plant, q, v, a)
                    for q, v, a in zip(ref.q[::2], ref.dq[::2], ref.ddq[::2])])  # fmt: skip
    effort = np.abs(tau).max(axis=0) / model.effort_limit
    demanding = (effort > 0.6) & (speed > 0.5)
    assert demanding.any(), (effort.round(3).tolist(), speed.round(3).tolist())
    assert np.all(speed <= 1.0)  # and the reference itself stays within the velocity limits


def test_every_registered_controller_runs_on_one_realistic_plant(cfg) -> None:
    controllers = {r.controller for r in cfg.runs}
    assert controllers == set(CONTROLLERS)
    assert {r.name for r in cfg.runs if r.controller == "robust"} == {
        "robust_eps_0.005", "robust_eps_0.001", "robust_eps_0.01"
    }  # fmt: skip
    plant = scara.load_robot(cfg.urdf)
    assert np.all(plant.coulomb_friction > 0)  # the plant's; the controllers compensate none
    for run in cfg.runs:
        opts, sensors = run.plant_options(), run.sensor_options()
        assert opts.saturation and opts.hard_stops, run.name
        assert sensors.active and sensors.counts and sensors.delay >= 1, run.name
        assert run.sensors == cfg.runs[0].sensors and run.payload == cfg.payload  # the same


@pytest.fixture(scope="module")
def fast_study(tmp_path_factory):
    """The demanding cycle's study without figures: (its folder, its summary)."""
    out = tmp_path_factory.mktemp("fast") / "fast"
    argv = ["study", "--scenario", str(FAST), "--out", str(out), "--no-figures", "--quiet"]
    assert main(argv) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_the_fast_cycle_study_writes_measured_and_applied_torques(fast_study) -> None:
    out, summary = fast_study
    assert list(summary["control"]) == [r.name for r in load_study(FAST).runs]
    saturated = [max(m["saturated_fraction"]) for m in summary["control"].values()]
    assert max(saturated) > 0  # the plant said no at least once
    run = SimResult.load(out / "control" / "robust_eps_0.001.npz")
    assert run.q_meas is not None and run.tau_cmd is not None
    assert np.all(np.abs(run.tau) <= run.effort_limit)
    assert run.sensors["delay"] == 1 and run.plant_options["hard_stops"]
    table = summary["comparison"]["runs"]
    assert set(table) == set(summary["control"])


def test_the_fast_cycle_compares_each_run_with_the_rotors_coupling(fast_study, cfg) -> None:
    """study.rotor_coupling_row: every run again on the plant with B_c (its matrix the model's),
    each twin's errors recorded beside the run's own, different (the plant changed) and within
    5 % (B_c is 2 % of B44); the report's comparison section has the table, a row per run."""
    from scara.model.rotors import coupling_matrix
    from scara.views.report import build_markdown

    _, summary = fast_study
    assert cfg.rotor_coupling_row
    row = summary["rotor_coupling"]
    model = scara.load_robot(cfg.urdf)
    np.testing.assert_array_equal(row["coupling_matrix"], coupling_matrix(model))
    assert list(row["runs"]) == [r.name for r in cfg.runs]
    for name, r in row["runs"].items():
        assert r["off"]["rms_position_error_m"] == summary["control"][name]["rms_position_error_m"]
        for key, off in r["off"].items():
            assert off != r["on"][key] and abs(r["on"][key] - off) < 0.05 * off, (name, key)
    section = build_markdown(summary, cfg, {}).split("## 7.")[1].split("\n## ")[0]
    section = section.split("**With the seed's gains")[0]  # its own table follows
    assert "**The rotors' coupling.**" in section and "B14 = -0.0250" in section
    for name in row["runs"]:
        assert sum(line.startswith(f"| {name} |") for line in section.splitlines()) == 2


def test_the_fast_cycle_compares_each_run_with_the_seeds_gains(fast_study, cfg) -> None:
    """study.seed_gains_row: each run the seed study has again with the seed's gains on the
    same plant, sensors and path. The seed side of computed_torque is checked against a run
    of its own here (the seed file's kp = 50, kd = 150, written out); the seed gains that
    the delay makes sampled-data unstable (robust eps = 0.001 at P = 20, the seed's adaptive
    KD) are refused with their reason; adaptive_projected has no seed run. The report's table
    shows both sides' numbers as the summary has them, a row per run."""
    import dataclasses

    from scara.apps.study_runs import ControlTask
    from scara.core.numbers import quantity
    from scara.views.report import build_markdown

    out, summary = fast_study
    assert cfg.seed_gains_row
    row = summary["seed_gains"]["runs"]
    assert list(row) == [r.name for r in cfg.runs]
    assert set(cfg.seed_gains_refused) == {"robust_eps_0.001", "adaptive"}
    for name, r in row.items():
        for key, value in r["common"].items():
            assert value == summary["control"][name][key], (name, key)
        if name == "adaptive_projected":
            assert r["seed"] is None and r["refused"] is None and r["seed_gains"] is None
        elif name in cfg.seed_gains_refused:
            assert r["seed"] is None and "sampled-data stability" in r["refused"]
        else:
            assert r["refused"] is None and r["seed"] is not None
    spec = next(r for r in cfg.runs if r.name == "computed_torque")
    twin = dataclasses.replace(spec, gains={"kp": 50.0, "kd": 150.0})
    ref = str(out / "clik" / f"{spec.reference}.npz")
    own = ControlTask(None if cfg.urdf is None else str(cfg.urdf), cfg.path_task(), cfg.dt,
                      twin, ref)().metrics()  # fmt: skip
    seed_ct = row["computed_torque"]["seed"]
    for key in ("rms_position_error_m", "max_position_error_m"):
        assert seed_ct[key] == pytest.approx(own[key], rel=1e-12), key
    assert (
        seed_ct["rms_position_error_m"]
        > 5 * row["computed_torque"]["common"]["rms_position_error_m"]
    )  # the seed's 1.1 Hz loop against the common 8 Hz

    section = build_markdown(summary, cfg, {}).split("## 7.")[1].split("\n## ")[0]
    seed_part = section.split("**With the seed's gains / with the common tuning.**")[1]
    lines = {ln.split(" | ")[0][2:]: ln.strip("| ").split(" | ") for ln in
             seed_part.split("\n\n")[1].splitlines()[2:]}  # fmt: skip
    assert list(lines) == list(row)
    for name, r in row.items():
        cells = lines[name]
        common = r["common"]
        for cell, key in zip(cells[1:3], ("rms_position_error_m", "max_position_error_m")):
            seed_side = "-" if r["seed"] is None else quantity(r["seed"][key])
            assert cell == f"{seed_side} / {quantity(common[key])}", (name, key)
        changes = max(common["torque_sign_changes_per_s"])
        assert cells[3].split(" / ")[1].split(" (")[0] == quantity(changes), name
        if r["seed"] is not None:
            changes = max(r["seed"]["torque_sign_changes_per_s"])
            assert cells[3].split(" / ")[0].split(" (")[0] == quantity(changes), name
        if r["refused"]:
            note = cells[-1].removeprefix("refused (note ").removesuffix(")")
            assert note.isdigit(), (name, cells[-1])
            reason = seed_part.split(f"\n{note}. {name}: ")[1].split("\n")[0]
            assert "sampled-data" in reason, name
    assert lines["robust_eps_0.005"][5] == "chatters / -"  # the seed's P = 20 layer chatters


def _metrics(err: float, sat: float, chatter: float) -> dict:
    return {
        "rms_position_error_m": err, "max_position_error_m": 2 * err,
        "final_position_error_m": err / 2, "max_orientation_error_rad": 0.01,
        "peak_torque_fraction_of_limit": [0.2, 0.9, 0.1, 0.3], "saturated_fraction": [0, sat, 0, 0],
        "normalized_effort_s": 1.0, "torque_variation_per_s": [chatter, 1.0, 1.0, 1.0],
        "effort_limit": [2.0, 1.0, 1.0, 1.0],
    }  # fmt: skip


def test_the_comparison_table_marks_the_best_of_each_column_ties_included() -> None:
    control = {
        "a": _metrics(0.01, 0.0, 5.0),
        "b": {**_metrics(0.002, 0.3, 50.0), "outside_boundary_layer_fraction": 0.4},
        "c": _metrics(0.02, 0.0, 1.0),
    }
    table = comparison.rows(control)
    assert table["a"]["peak_torque_fraction"] == 0.9  # the largest over the joints
    assert table["b"]["torque_variation_per_s"] == 28.0  # sum of each joint's per its limit
    assert table["a"]["outside_boundary_layer_fraction"] is None
    top = comparison.best(table)
    assert top["rms_position_error_m"] == ["b"] and top["saturated_fraction"] == ["a", "c"]
    assert top["torque_variation_per_s"] == ["c"] and "outside_boundary_layer_fraction" not in top
    lines = comparison.markdown(control)
    row_b = next(line for line in lines if line.startswith("| b |"))
    assert "**0.002**" in row_b and "| 0.4 |" in row_b
    row_a = next(line for line in lines if line.startswith("| a |"))
    assert row_a.count("**0**") == 1  # a tie on time saturated is marked for both a and c


def test_the_fast_cycle_report_says_what_its_plant_had_and_no_seed_path_row(
    fast_study, cfg
) -> None:
    """The introduction and the model section name the Coulomb friction, the encoder counts,
    the noise, the delay, the stops and the saturation with their values, read here from the
    URDF and the study file; the seed path's rows (an arc it does not have) are left out."""
    from scara.views.report import build_markdown
    from scara.views.report_blocks import quantity_list

    _, summary = fast_study
    md = build_markdown(summary, cfg, {})
    intro = md.split("## 1. Introduction")[1].split("\n## ")[0]
    model_section = md.split("### 6.1 Dynamic model")[1].split("###")[0]
    plant = scara.load_robot(cfg.urdf)
    coulomb = quantity_list(list(plant.coulomb_friction), ["N m", "N m", "N", "N m"])
    run = cfg.runs[0]
    sensors, opts = run.sensor_options(), run.plant_options()
    for text in (intro, model_section):
        assert f"Coulomb friction F_c = {coulomb}" in text
        assert "the controllers do not compensate it" in text
    assert f"encoders of {sensors.counts} counts per motor revolution" in intro
    res = [2 * np.pi / (sensors.counts * abs(k)) for k in plant.gear_ratio]
    assert quantity_list(res, ["rad", "rad", "m", "rad"]) in intro
    assert (
        f"a delay of {sensors.delay} control period ({sensors.delay * cfg.dt * 1e3:g} ms)" in intro
    )
    assert f"first-order filter at {sensors.velocity_cutoff:g} Hz" in intro
    assert "white noise of standard deviation" in intro and f"(seed {sensors.seed})" in intro
    assert (
        f"hard stops at the joint limits (spring-damper, {opts.stop_frequency:g} rad/s, "
        f"damping ratio {opts.stop_damping_ratio:g})"
    ) in intro
    assert "torques saturated at the URDF effort limits" in intro
    assert f"a {cfg.payload:g} kg payload" in intro and cfg.path_file.name in intro
    assert "0 circular arcs" in intro  # the cycle has none, and says so
    deviations = md.split("## Deviations from the seed")[1]
    assert "| `arc` |" not in deviations and "waypoint 7" not in md and "no arc" not in md
    assert "blends at waypoints []" not in md and "by none s" not in md
    assert "this study's path is not the seed's" in deviations
