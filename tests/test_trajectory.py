"""Trajectory planner: continuity, exact waypoints, derivatives, arcs, blends, validation."""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import numpy as np
import pytest
from scara.errors import ScenarioError
from scara.trajectory import Arc, build, load, parse_angle

import scara
from tests.utils import assert_close

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SEED = Path(__file__).resolve().parent.parent / "scenarios" / "seed_path.toml"


@pytest.fixture(scope="module")
def seed_data() -> dict:
    return tomllib.loads(SEED.read_text())


@pytest.fixture(scope="module")
def seed() -> scara.trajectory.Trajectory:
    return load(SEED)


def test_seed_path_has_the_reports_waypoints(seed) -> None:
    wps = seed.waypoints
    assert wps.shape == (25, 4)
    assert_close(wps[7], [0.45, 0.10, 0.4, 2 * np.pi / 3], 1e-15, "waypoint 8")
    assert_close(wps[19], [0.30, 0.18, 0.0, np.pi / 8], 1e-15, "waypoint 20")
    assert_close(wps[-1], [0.35, 0.20, 0.0, np.pi], 1e-15, "waypoint 25")


def test_seed_path_lasts_60_s_and_is_feasible(seed, robot) -> None:
    assert seed.duration == 60.0
    report = seed.check_feasible(robot, dt=0.01)
    assert report.n_samples == 6001
    assert report.min_singularity_distance > 0.1  # far from th2 = 0: sigma_min in m/rad
    assert 0.0 < report.min_abs_sin_th2 < 1.0


def test_position_and_velocity_are_continuous_at_every_junction(seed) -> None:
    h = 1e-7
    for tk in seed.knot_times[1:-1]:
        a, b = seed.sample(tk - h), seed.sample(tk + h)
        assert_close(a.x, b.x, 1e-6, f"x across t = {tk:.3f}")  # 2 h |xdot|max ~ 1e-7
        assert_close(a.xdot, b.xdot, 1e-5, f"xdot across t = {tk:.3f}")  # 2 h |xddot|max ~ 4e-7


def test_unblended_waypoints_are_reached_exactly_at_their_knot_times(seed) -> None:
    wps = seed.waypoints
    for k, tk in enumerate(seed.knot_times):
        if k in seed.blended:
            continue
        assert_close(seed.sample(tk).x, wps[k], 1e-12, f"waypoint {k + 1} at t = {tk:.3f}")


def test_blended_waypoints_are_passed_near_without_stopping(seed) -> None:
    for k in seed.blended:
        s = seed.sample(seed.knot_times[k])
        assert np.linalg.norm(s.x[:3] - seed.waypoints[k][:3]) < 0.01
        assert np.linalg.norm(s.xdot) > 1e-3


def test_start_and_end_at_rest(seed) -> None:
    for t in (0.0, seed.duration):
        assert_close(seed.sample(t).xdot, np.zeros(4), 1e-15, f"xdot at t = {t}")


def test_derivatives_match_finite_differences(seed, rng) -> None:
    h = 1e-5
    times = rng.uniform(0.0, seed.duration, 300)
    window_edges = np.array([[law.t0, law.t1] for law in seed.laws]).ravel()
    times = times[np.min(np.abs(times[:, None] - window_edges[None, :]), axis=1) > 10 * h]
    plus, minus, mid = seed.sample(times + h), seed.sample(times - h), seed.sample(times)
    assert_close(mid.xdot, (plus.x - minus.x) / (2 * h), 1e-8, "xdot vs central differences")
    assert_close(mid.xddot, (plus.xdot - minus.xdot) / (2 * h), 1e-7, "xddot vs differences")


def test_scalar_and_array_sampling_agree(seed) -> None:
    t = np.array([0.5, 17.0, 42.0])
    arr = seed.sample(t)
    for i, ti in enumerate(t):
        assert_close(seed.sample(float(ti)).x, arr.x[i], 0.0, "scalar vs array sample")


def test_arc_stays_on_its_circle(seed) -> None:
    arc = seed.primitives[5]
    assert isinstance(arc, Arc)
    law = seed.laws[5]
    x = seed.sample(np.linspace(law.t0, law.t1, 500)).x
    r = np.linalg.norm(x[:, :3] - arc.center, axis=1)
    assert_close(r, np.full(500, arc.radius), 1e-12, "distance to the arc centre")
    assert_close(x[:, 2], np.full(500, 0.4), 1e-12, "arc in the plane z = 0.4")
    assert x[:, 0].min() == pytest.approx(arc.center[0] - arc.radius, abs=1e-5)


def test_seed_arc_centre_from_the_report_is_rejected(seed_data) -> None:
    data = copy.deepcopy(seed_data)
    data["segments"][5]["center"] = [0.46, 0.6, 0.4]
    with pytest.raises(ScenarioError, match=r"segment 6.*radii 0.400125 m and 0.450111 m"):
        build(data)


def test_blend_leaves_the_lines_only_near_the_via_point_and_stays_in_their_plane(seed) -> None:
    k = 11  # waypoint 12: line 11 -> 12 (down along z) then 12 -> 13 (along -x), plane y = 0.05
    via = seed.waypoints[k][:3]
    a, b = seed.waypoints[k - 1][:3], seed.waypoints[k + 1][:3]
    t = np.linspace(seed.laws[k - 1].t0, seed.laws[k].t1, 4000)
    x = seed.sample(t).x[:, :3]
    assert_close(x[:, 1], np.full(len(t), 0.05), 1e-12, "blend stays in the plane y = 0.05")

    def dist_to_segment(p: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
        d = s1 - s0
        u = np.clip((p - s0) @ d / (d @ d), 0, 1)
        return np.linalg.norm(p - (s0 + u[:, None] * d), axis=1)

    off = np.minimum(dist_to_segment(x, a, via), dist_to_segment(x, via, b))
    blend_window = (t > seed.laws[k].t0) & (t < seed.laws[k - 1].t1)
    assert off[~blend_window].max() < 1e-12
    assert off[blend_window].max() > 1e-4  # it really cuts the corner
    assert np.linalg.norm(x[blend_window] - via, axis=1).max() < 0.05


def _small(**overrides) -> dict:
    data = {
        "duration": 4.0,
        "waypoints": [[0.5, 0.2, 0.1, 0.0], [0.6, 0.2, 0.1, "pi/4"], [0.6, 0.3, 0.1, "pi/2"]],
    }
    data.update(overrides)
    return data


def test_global_timing_keeps_moving_through_tangent_continuous_waypoints() -> None:
    data = _small(waypoints=[[0.5, 0.2, 0.1, 0.0], [0.6, 0.2, 0.1, 0.1], [0.7, 0.2, 0.1, 0.2]])
    per_segment, global_ = build(data), build({**data, "timing": "global"})
    tk = per_segment.knot_times[1]
    assert np.linalg.norm(per_segment.sample(tk).xdot) < 1e-15
    assert np.linalg.norm(global_.sample(global_.knot_times[1]).xdot) > 0.05
    for traj in (per_segment, global_):
        for k, t in enumerate(traj.knot_times):
            assert_close(traj.sample(t).x, traj.waypoints[k], 1e-12, f"waypoint {k + 1}")


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"speed": 1.0}, r"unknown keys \['speed'\]"),
        (
            {"waypoints": [[0.5, 0.2, 0.1], [0.6, 0.2, 0.1, 0.0]]},
            "waypoint 1: expected 4 numbers, got 3",
        ),
        (
            {"waypoints": [[0.5, float("nan"), 0.1, 0.0], [0.6, 0.2, 0.1, 0.0]]},
            r"waypoint 1\[1\] must be a finite number, got nan",
        ),
        ({"duration": 0.0}, "duration must be > 0"),
        ({"duration": -3.0}, "duration must be > 0"),
        (
            {"waypoints": [[0.5, 0.2, 0.1, 0.0], [0.5, 0.2, 0.1, 0.0]]},
            "waypoints 1 and 2 are identical",
        ),
        ({"blends": [{"at": 1, "dt": 0.1}]}, "cannot blend at the first waypoint"),
        ({"blends": [{"at": 3, "dt": 0.1}]}, "cannot blend at the last waypoint"),
        ({"blends": [{"at": 2, "dt": 1.5}]}, "blend at waypoint 2: dt = 1.5 s is too long"),
        ({"blends": [{"at": 2, "dt": 0.1, "shape": "x"}]}, r"blend 1: unknown keys \['shape'\]"),
        (
            {
                "segments": [
                    {"type": "line", "from": 1, "to": 2},
                    {"type": "spline", "from": 2, "to": 3},
                ]
            },
            "segment 2: type must be",
        ),
        (
            {"segments": [{"type": "line", "from": 1, "to": 2}]},
            "segments end at waypoint 2, but there are 3",
        ),
        ({"segments": [{"type": "line", "from": 2, "to": 3}]}, "expected 1 -> 2"),
        (
            {"waypoints": [[0.5, 0.2, 0.1, "tau/2"], [0.6, 0.2, 0.1, 0.0]]},
            "cannot read angle 'tau/2'",
        ),
    ],
)
def test_validation_errors_name_what_is_wrong(overrides, message) -> None:
    with pytest.raises(ScenarioError, match=message):
        build(_small(**overrides))


def test_errors_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = -1\nwaypoints = [[0,0,0,0],[1,0,0,0]]\n")
    with pytest.raises(ScenarioError, match=r"bad.toml: duration must be > 0"):
        load(bad)
    (tmp_path / "broken.toml").write_text("duration = = 3")
    with pytest.raises(ScenarioError, match="broken.toml: not valid TOML"):
        load(tmp_path / "broken.toml")
    with pytest.raises(ScenarioError, match="scenario file not found"):
        load(tmp_path / "none.toml")


def test_infeasible_path_names_time_and_segment(robot) -> None:
    traj = build(_small(waypoints=[[0.5, 0.2, 0.1, 0.0], [0.9, 0.6, 0.1, 0.0]]))
    with pytest.raises(ScenarioError, match=r"infeasible at t = .* s in segment 1 .*annulus"):
        traj.check_feasible(robot)


def test_parse_angle_reads_fractions_of_pi() -> None:
    assert parse_angle("2pi/3", "t") == pytest.approx(2 * np.pi / 3, abs=1e-15)
    assert parse_angle("-pi/4", "t") == pytest.approx(-np.pi / 4, abs=1e-15)
    assert parse_angle("pi", "t") == pytest.approx(np.pi, abs=1e-15)
    assert parse_angle(0.25, "t") == 0.25


def test_unsorted_times_sample_as_the_sorted_grid(seed, rng) -> None:
    """Sampling works on sorted times internally; any order gives the same rows, exactly."""
    t = np.linspace(-1.0, seed.duration + 1.0, 2001)
    perm = rng.permutation(t.size)
    a, b = seed.sample(t), seed.sample(t[perm])
    for u, v in zip(a, b):
        assert np.array_equal(u[perm], v)
