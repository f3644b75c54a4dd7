"""Uncertain-plant sampling of Monte-Carlo campaigns (scara.campaign.uncertainty)."""

from __future__ import annotations

import numpy as np
import pytest
from scara.campaign import Uncertainty, perturbed_plant
from scara.campaign.uncertainty import Dist
from scara.errors import InputError, ScenarioError

from scara import dynamics

TABLE = {
    "mass_scale": {"dist": "truncnormal", "mean": 1.0, "std": 0.2, "low": 0.7, "high": 1.3},
    "payload": {"dist": "uniform", "low": 0.0, "high": 2.0},
    "viscous_scale": {"dist": "uniform", "low": 0.5, "high": 1.5},
    "coulomb_scale": 1.2,
    "q0_offset": {"dist": "normal", "mean": 0.0, "std": 0.01},
    "noise_seed": True,
}
Q = np.array([0.3, -0.7, 0.05, 0.4])


def total_mass(robot) -> float:
    return sum(robot.model.inertias[j].mass for j in range(robot.model.njoints))


def test_draw_is_independent_of_order():
    u = Uncertainty.from_dict(TABLE)
    first = u.draw(7, 3)
    assert first == u.draw(7, 3)
    for i in range(3):
        u.draw(7, i)
    assert u.draw(7, 3) == first
    assert u.draw(7, 4) != first and u.draw(8, 3) != first
    names = ["mass_scale", "payload_kg", "viscous_scale", "coulomb_scale"]
    assert list(first) == [*names, "q0_offset_1", "q0_offset_2", "q0_offset_3", "q0_offset_4"] + [
        "noise_seed"
    ]
    assert all(isinstance(v, float) for v in first.values())
    with pytest.raises(InputError, match="seed"):
        u.draw(-1, 0)
    assert first["coulomb_scale"] == 1.2 and float(first["noise_seed"]).is_integer()


def test_distributions_stay_in_their_support():
    u = Uncertainty.from_dict(TABLE)
    draws = [u.draw(1, i) for i in range(400)]
    ms = np.array([d["mass_scale"] for d in draws])
    pl = np.array([d["payload_kg"] for d in draws])
    assert ms.min() >= 0.7 and ms.max() <= 1.3 and abs(ms.mean() - 1.0) < 0.03
    assert pl.min() >= 0.0 and pl.max() <= 2.0 and abs(pl.mean() - 1.0) < 0.1
    q0 = np.array([[d[f"q0_offset_{k}"] for k in range(1, 5)] for d in draws])
    assert abs(q0.std() - 0.01) < 0.001 and not np.allclose(q0[:, 0], q0[:, 1])


def test_mass_scale_table_per_link():
    u = Uncertainty.from_dict(
        {"mass_scale": {"link1": 1.1, "motor3": {"dist": "uniform", "low": 0.9, "high": 1.0}}}
    )
    d = u.draw(0, 0)
    assert set(d) == {"mass_scale_link1", "mass_scale_motor3"} and d["mass_scale_link1"] == 1.1


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"payload": {"dist": "uniform", "low": 2.0, "high": 1.0}}, r"^uncertainty\.payload: low"),
        (
            {"payload": {"dist": "normal", "mean": 1.0, "std": 0.1}},
            r"^uncertainty\.payload: .*truncnormal",
        ),
        ({"payload": -1.0}, r"^uncertainty\.payload: must be >= 0"),
        (
            {"mass_scale": {"dist": "uniform", "low": 0.0, "high": 1.0}},
            r"mass_scale: .*truncnormal",
        ),
        (
            {"mass_scale": {"dist": "truncnormal", "mean": 1, "std": 0.1, "low": -1, "high": 2}},
            "low > 0",
        ),
        (
            {"mass_scale": {"link1": {"dist": "normal", "mean": 1, "std": 0.1}}},
            r"mass_scale\.link1: ",
        ),
        ({"viscous_scale": 0.0}, r"viscous_scale: must be > 0"),
        ({"q0_offset": {"dist": "normal", "mean": 0, "std": -1}}, r"q0_offset: std must be >= 0"),
        ({"q0_offset": {"dist": "gamma"}}, "dist must be one of uniform, normal, truncnormal"),
        (
            {"q0_offset": {"dist": "uniform", "low": 0, "high": 1, "mu": 2}},
            "unknown key 'mu'; a uniform takes dist, low, high",
        ),
        ({"q0_offset": {"dist": "uniform", "low": 0}}, "missing key 'high'"),
        (
            {"q0_offset": {"dist": "uniform", "low": 0, "high": float("inf")}},
            r"q0_offset\.high: must be a finite",
        ),
        ({"q0_offset": True}, "must be a finite number"),
        ({"noise_seed": 1}, r"noise_seed: must be true or false"),
        ({"friction": 1.0}, "unknown key 'friction'; allowed: mass_scale, payload"),
    ],
)
def test_bad_tables_are_refused_in_one_line(table, match):
    with pytest.raises(ScenarioError, match=match) as info:
        Uncertainty.from_dict(table)
    assert "\n" not in str(info.value)


def test_positive_normal_is_accepted_when_fixed_or_truncated():
    assert Uncertainty.from_dict({"mass_scale": {"dist": "normal", "mean": 1.0, "std": 0.0}}).draw(
        0, 0
    ) == {"mass_scale": 1.0}
    d = Dist.parse(
        {"dist": "truncnormal", "mean": 0.0, "std": 1.0, "low": 0.0, "high": 3.0}, "x", "nonneg"
    )
    rng = np.random.default_rng(0)
    assert min(d.sample(rng) for _ in range(200)) >= 0.0


def test_perturbed_plant_scales_mass_and_inertia(robot):
    before = total_mass(robot)
    B0, g0 = dynamics.mass_matrix(robot, Q), dynamics.gravity(robot, Q)
    plant = perturbed_plant(robot, {"mass_scale": 1.3, "viscous_scale": 0.5, "coulomb_scale": 2.0})
    assert total_mass(plant) == pytest.approx(1.3 * before, abs=1e-12)
    arm = np.diag(robot.armature)
    np.testing.assert_allclose(
        dynamics.mass_matrix(plant, Q), 1.3 * (B0 - arm) + arm, rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(dynamics.gravity(plant, Q), 1.3 * g0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        plant.viscous_friction, 0.5 * robot.viscous_friction, rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(
        np.asarray(plant.model.damping), 0.5 * robot.viscous_friction, atol=1e-15
    )
    np.testing.assert_allclose(
        np.asarray(plant.model.friction), 2.0 * robot.coulomb_friction, atol=1e-15
    )
    for j in range(robot.model.njoints):  # the centre of mass of each joint's body stays put
        np.testing.assert_allclose(
            plant.model.inertias[j].lever, robot.model.inertias[j].lever, atol=1e-12
        )
    # the original robot is unchanged
    assert total_mass(robot) == before
    np.testing.assert_array_equal(dynamics.mass_matrix(robot, Q), B0)
    assert np.asarray(robot.model.damping).tolist() == robot.viscous_friction.tolist()


def test_perturbed_plant_adds_the_payload_as_load_robot_does(robot):
    import scara

    loaded = scara.load_robot(payload=1.5)
    plant = perturbed_plant(robot, {"payload_kg": 1.5})
    assert total_mass(plant) == pytest.approx(total_mass(robot) + 1.5, abs=1e-12)
    assert plant.payload == 1.5 and robot.payload == 0.0
    np.testing.assert_allclose(
        dynamics.mass_matrix(plant, Q), dynamics.mass_matrix(loaded, Q), atol=1e-12
    )
    np.testing.assert_allclose(dynamics.gravity(plant, Q), dynamics.gravity(loaded, Q), atol=1e-12)
    scaled = perturbed_plant(robot, {"mass_scale": 0.8, "payload_kg": 1.5})
    assert total_mass(scaled) == pytest.approx(0.8 * total_mass(robot) + 1.5, abs=1e-12)
    # a payload the robot carries is not scaled
    again = perturbed_plant(loaded, {"mass_scale": 0.8})
    assert total_mass(again) == pytest.approx(total_mass(scaled), abs=1e-12)
    np.testing.assert_allclose(
        dynamics.mass_matrix(again, Q), dynamics.mass_matrix(scaled, Q), atol=1e-12
    )


def test_perturbed_plant_per_link_scales(robot):
    plant = perturbed_plant(robot, {"mass_scale_motor3": 2.0, "mass_scale_link2": 0.5})
    m = robot.link_masses
    expected = total_mass(robot) + m["motor3"] - 0.5 * m["link2"]
    assert total_mass(plant) == pytest.approx(expected, abs=1e-12)
    assert (
        plant.link_masses["motor3"] == 2 * m["motor3"]
        and robot.link_masses["motor3"] == m["motor3"]
    )
    assert plant.model.inertias[2].mass == pytest.approx(
        0.5 * m["link2"] + 2 * m["motor3"] + m["motor4"], abs=1e-12
    )
    with pytest.raises(InputError, match="no link 'link9'; links: base_link, link1"):
        perturbed_plant(robot, {"mass_scale_link9": 1.0})
    with pytest.raises(InputError, match="'viscous_scale': must be finite and > 0"):
        perturbed_plant(robot, {"viscous_scale": 0.0})
    with pytest.raises(InputError, match="'payload_kg': must be finite and >= 0"):
        perturbed_plant(robot, {"payload_kg": float("nan")})


def test_sampled_plants_are_physical(robot):
    u = Uncertainty.from_dict(TABLE)
    for i in range(5):
        d = u.draw(3, i)
        plant = perturbed_plant(robot, d)
        assert total_mass(plant) == pytest.approx(
            d["mass_scale"] * total_mass(robot) + d["payload_kg"], abs=1e-12
        )
        assert np.all(np.linalg.eigvalsh(dynamics.mass_matrix(plant, Q)) > 0)
