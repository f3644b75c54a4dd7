"""Deviations from the seed: the rotor coupling against a hand computation, the report
section's rows and numbers, and the README's section against the function (no drift)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import scara
from scara import deviations, dynamics
from tests.conftest import SHORT_PATH

ROOT = Path(__file__).resolve().parents[1]

#: A small summary by hand, shaped like summary.json (the seed study's gains).
SUMMARY = {
    "study": {"dt": 0.001},
    "dynamics": {"n_base_parameters": 15},
    "clik": {
        "inverse": {"mean_manipulability_reduced": 0.5134},
        "pseudoinverse": {
            "gains": {"K": 1.0, "k0": 1.0},
            "mean_manipulability_reduced": 0.675,
            "max_relaxed_x_deviation_m": 0.496,
            "joint_limit_samples": [0, 24567, 0, 0],
            "n_samples": 60001,
        },
    },
    "control": {
        "robust_eps_0.005": {
            "controller": "robust",
            "gains": {"KP": [50.0] * 4, "KD": [150.0] * 4, "rho": 10.0, "eps": 0.005, "P": 20.0},
        },
        "adaptive": {"controller": "adaptive", "gains": {"KD": [1250.0] * 4, "K_pi_inv": 10.0}},
        "operational_space_integral": {
            "controller": "operational_space",
            "gains": {"KP": [300.0] * 4, "KD": [30.0] * 4, "KI": [1000.0] * 4},
        },
    },
}


@pytest.fixture(scope="module")
def seed_path() -> scara.trajectory.Trajectory:
    return scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))


@pytest.fixture(scope="module")
def table(robot, seed_path) -> dict[str, deviations.Deviation]:
    return {r.key: r for r in deviations.rows(robot, seed_path, SUMMARY)}


def test_rotor_coupling_by_hand(robot):
    """The reference URDF: k_r = (100, 80, 2 pi / 0.02, 50), I_m = (1e-3, 5e-4, 2e-5, 5e-4)
    kg m^2, axes along z: +1, +1, -1, -1. Rotor 2 rides on link 1, rotors 3 and 4 on link 2."""
    k3, i2, i3, i4 = 2 * math.pi / 0.02, 5e-4, 2e-5, 5e-4
    c12 = 80 * i2 + i3 + i4  # rotor 2's coupling, rotors 3 and 4 carried by links 1 and 2
    expected = np.array(
        [
            [i2 + i3 + i4, c12, -k3 * i3, -50 * i4],
            [c12, i3 + i4, -k3 * i3, -50 * i4],
            [-k3 * i3, -k3 * i3, 0.0, 0.0],
            [-50 * i4, -50 * i4, 0.0, 0.0],
        ]
    )
    np.testing.assert_allclose(deviations.rotor_coupling(robot), expected, rtol=1e-12, atol=1e-15)
    # the figures: B14 = B24 = -0.025 kg m^2 neglected against -0.0008 modelled
    B = dynamics.mass_matrix(robot, np.array([0.3, 1.0, 0.7, 0.2]))
    assert deviations.rotor_coupling(robot)[0, 3] == pytest.approx(-0.025)
    assert B[0, 3] == pytest.approx(-0.0008) and B[1, 3] == pytest.approx(-0.0008)


def test_rotor_coupling_is_the_rotors_kinetic_energy(robot, rng):
    """1/2 dq^T (diag(k_r^2 I_m) + dB) dq = sum_i 1/2 I_mi w_mi^2, with w_mi the carrier link's
    angular velocity from Pinocchio plus k_ri dq_i about joint i's world axis."""
    m, d = robot.model, robot.model.createData()
    dB = deviations.rotor_coupling(robot)
    for _ in range(5):
        q = rng.uniform(robot.q_lower, robot.q_upper)
        dq = rng.normal(size=4)
        pin.forwardKinematics(m, d, q, dq)
        energy = 0.0
        for i in range(4):
            carrier = d.oMi[i].rotation @ d.v[i].angular if i else np.zeros(3)  # world frame
            S = m.joints[i + 1].shortname()
            local = np.eye(3)["XYZ".index(S[-1])] if S[-1] in "XYZ" else np.zeros(3)
            axis = d.oMi[i + 1].rotation @ local  # the rotor's spin axis = joint i's axis
            w = carrier + robot.gear_ratio[i] * dq[i] * axis
            energy += 0.5 * robot.rotor_inertia[i] * w[2] ** 2
            assert np.allclose(w[:2], 0.0)  # vertical: no gyroscopic term
        model_energy = 0.5 * dq @ (np.diag(robot.armature) + dB) @ dq
        assert model_energy == pytest.approx(energy, rel=1e-12)


def test_section_rows_and_numbers(robot, seed_path, table):
    lines = deviations.section(robot, seed_path, SUMMARY)
    assert lines[0] == "## Deviations from the seed"
    body = [ln for ln in lines if ln.startswith("| `")]
    assert len(body) == len(deviations.TEXT) == len(table)
    assert all(ln.count(" | ") == 5 for ln in body)  # six cells, no stray pipe
    assert not any("{" in getattr(r, f) for r in table.values() for f in ("toolkit", "number"))
    assert deviations.MISSING not in "\n".join(lines)
    geo = scara.kinematics.geometry(robot)
    det45 = geo.a1 * geo.a2 * math.sin(math.pi / 4)
    assert f"det J_A = {det45:.4g} m^2, a1 a2 = {geo.a1 * geo.a2:.4g}" in table["det_ja"].number
    assert f"toolkit {len(dynamics.parameters(robot))}," in table["parameters"].number
    assert "seed 14" in table["parameters"].number
    assert "lines fill 5->6, 16->17" in table["segments"].toolkit
    assert "moves 4->5 twice" in table["segments"].number
    assert "centre [0.46, 0.175, 0.4]" in table["arc"].toolkit
    assert "seed radii 0.4001 m and 0.4501 m" in table["arc"].number
    assert "waypoints [4, 12, 21], overlapping the windows by 0.3, 0.3, 0.3 s" in (
        table["via_times"].toolkit
    )
    assert "seed 0, toolkit" in table["lyapunov_h"].number  # the seed's H: no Lyapunov solution
    assert "z = 0.2 e + 0.068 de per joint at p = 20" in table["robust_p"].number
    assert "(KD + F_v3) / (2 gamma g^2) = 0.649 s" in table["adaptive_kpi"].number
    assert "[-10.0]" in table["opspace_gains"].number  # the triple pole at -10 rad/s
    assert "-0.025 kg m^2 neglected" in table["rotor_coupling"].number


def test_missing_summary_keys_give_text(robot, tmp_path):
    """A missing or malformed summary never crashes; a short path without an arc neither.
    The rows still say what is missing; the section leaves out each row whose premise does
    not hold (the path's rows off the seed path, a row on a run the study did not have) and
    names them."""
    (tmp_path / "short.toml").write_text(SHORT_PATH)
    short = scara.trajectory.load(tmp_path / "short.toml")
    assert not deviations.is_seed_path(short)
    for summary in ({}, {"control": None, "clik": [1], "dynamics": {"n_base_parameters": 15}}):
        table = deviations.rows(robot, short, summary)
        assert len(table) == len(deviations.TEXT)
        assert any(deviations.MISSING in r.number for r in table)
        assert "no arc" in next(r.toolkit for r in table if r.key == "arc")
        lines = deviations.section(robot, short, summary)
        text = "\n".join(lines)
        body = [ln for ln in lines if ln.startswith("| `")]
        assert deviations.MISSING not in text and "no arc" not in text
        assert not any(f"| `{k}` |" in ln for ln in body for k in deviations.PATH_ROWS)
        left = text.split("Left out, their premise does not hold here:")[1].split("\n")[0]
        for key in deviations.PATH_ROWS:
            assert f"`{key}`" in left
        assert "this study's path is not the seed's" in left
        kept = {ln.split("`")[1] for ln in body}
        assert kept | {k for k in deviations.TEXT if f"`{k}`" in left} == set(deviations.TEXT)


def test_the_seed_path_is_recognised_and_keeps_every_path_row(robot, seed_path):
    assert deviations.is_seed_path(seed_path)
    kept, left = deviations.applicable(robot, seed_path, SUMMARY)
    assert left == [] and len(kept) == len(deviations.TEXT)


def _readme_section(path: Path, title: str) -> str:
    text = path.read_text()
    start = text.index(f"\n{title}\n")
    end = text.index("\n## ", start + 1)
    return text[start:end]


def test_readme_lists_every_deviation(table):
    text = (ROOT / "README.md").read_text()
    assert text.index("\n## Deviations from the seed\n") < text.index("\n## Benchmarks\n")
    section = _readme_section(ROOT / "README.md", "## Deviations from the seed")
    keys = re.findall(r"^\| `([a-z0-9_]+)` \|", section, flags=re.MULTILINE)
    assert keys == list(table), "README.md's deviations differ from scara.deviations.rows"


def test_robot_readme_states_the_coupling(robot):
    """robots/scara/README.md gives the neglected terms with the numbers the code computes."""
    text = (ROOT / "robots" / "scara" / "README.md").read_text()
    assert "gyroscopic coupling is neglected" not in text
    dB = deviations.rotor_coupling(robot)
    for value in (dB[0, 3], dB[0, 1], dB[0, 2], dB[0, 0], dB[1, 1]):
        assert f"{value:.3g}" in text
