"""study.seed_gains_row: each run the seed study has, again with the seed study's gains.

The option is a boolean, off in the seed study; a run is matched by its name and controller
with the seed study's (the gains compared against scenarios/seed_study.toml's, written out
here), and a seed gain that the controller's own checks refuse on the study's sensors is
not run and keeps its one-line reason. The full row on the demanding cycle is checked in
tests/test_fast_cycle.py (on the study it runs once).
"""

from __future__ import annotations

import pytest
from scara.study_config import load_study

from scara.core.errors import ScenarioError


def test_the_option_is_off_in_the_seed_study_and_a_boolean(tmp_path) -> None:
    seed = load_study()
    assert not seed.seed_gains_row and seed.seed_gain_runs() == {} and seed.seed_gains == {}
    assert len(seed.all_runs(sweep=False)) == len(seed.runs)
    study = tmp_path / "s.toml"
    for bad in ("1", '"yes"', "[true]"):
        study.write_text(f"[study]\nseed_gains_row = {bad}\n")
        with pytest.raises(ScenarioError, match="study.seed_gains_row must be true or false"):
            load_study(study)


def test_runs_are_matched_by_name_and_controller(tmp_path) -> None:
    """A run of the seed's name and controller gets the seed's gains; the same name with
    another controller, or a name the seed does not have, gets none."""
    study = tmp_path / "s.toml"
    study.write_text(
        "[study]\nseed_gains_row = true\n"
        '[[runs]]\nname = "computed_torque"\ncontroller = "computed_torque"\n'
        "gains = { bandwidth_hz = 8.0, damping = 1.0 }\n"
        '[[runs]]\nname = "pd_gravity"\ncontroller = "computed_torque"\n'
        "gains = { bandwidth_hz = 8.0, damping = 1.0 }\n"
        '[[runs]]\nname = "mine"\ncontroller = "computed_torque"\n'
        "gains = { bandwidth_hz = 8.0, damping = 1.0 }\n"
    )
    cfg = load_study(study)
    assert cfg.seed_gains == {"computed_torque": {"kp": 50.0, "kd": 150.0}}
    twins = cfg.seed_gain_runs()
    assert list(twins) == ["computed_torque"] and cfg.seed_gains_refused == {}
    twin, run = twins["computed_torque"], cfg.runs[0]
    assert twin.name == "computed_torque: seed gains" and twin.gains == {"kp": 50.0, "kd": 150.0}
    assert (twin.plant, twin.sensors, twin.reference, twin.payload) == (
        run.plant, run.sensors, run.reference, run.payload)  # fmt: skip
    assert [r.name for r in cfg.all_runs(sweep=False)] == [
        "computed_torque", "pd_gravity", "mine", "computed_torque: seed gains"]  # fmt: skip


def test_seed_gains_refused_on_the_studys_sensors_are_not_run(tmp_path) -> None:
    """The seed's robust eps = 0.001 (P = 20) is beyond the sampled-data bound with one period
    of delay and the filtered velocity: refused with its reason, the study itself loads."""
    study = tmp_path / "s.toml"
    study.write_text(
        "[study]\nseed_gains_row = true\n"
        "[sensors]\ncounts = 4096\nvelocity_cutoff = 100.0\ndelay = 1\n"
        '[[runs]]\nname = "robust_eps_0.001"\ncontroller = "robust"\n'
        "gains = { bandwidth_hz = 8.0, damping = 1.0, rho = 10.0, eps = 0.001, p = 5.0 }\n"
    )
    cfg = load_study(study)
    assert list(cfg.seed_gains) == ["robust_eps_0.001"]
    reason = cfg.seed_gains_refused["robust_eps_0.001"]
    assert "sampled-data stability" in reason and "\n" not in reason
    assert cfg.seed_gain_runs() == {} and len(cfg.all_runs(sweep=False)) == 1
    assert list(cfg.seed_gain_runs(include_refused=True)) == ["robust_eps_0.001"]
