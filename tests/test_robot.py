"""The URDF loader: parameters, payload, example robots and every error path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scara.errors import FrameNotFoundError, MotorDataError, ScaraError, UrdfError
from scara.robot import DEFAULT_URDF
from scara.urdf import example_robot_urdf

import scara
from tests.utils import edited_urdf


def test_motor_data_sets_armature_and_viscous_friction(robot: scara.Robot) -> None:
    k_r = np.array([100.0, 80.0, 2 * np.pi / 0.02, 50.0])
    I_m = np.array([1.0e-3, 5.0e-4, 2.0e-5, 5.0e-4])
    f_m = np.array([1.0e-4, 1.0e-4, 1.0e-5, 1.0e-4])
    np.testing.assert_allclose(robot.gear_ratio, k_r, rtol=1e-12)
    np.testing.assert_allclose(robot.model.armature, k_r**2 * I_m, rtol=1e-12)
    np.testing.assert_allclose(robot.model.damping, k_r**2 * f_m, rtol=1e-12)
    np.testing.assert_allclose(robot.armature, [10.0, 3.2, 1.9739, 1.25], atol=1e-4)


def test_limits_follow_the_reference_parameter_set(robot: scara.Robot) -> None:
    deg = np.pi / 180
    np.testing.assert_allclose(robot.q_lower, [-170 * deg, -165 * deg, 0.5, -360 * deg], atol=1e-9)
    np.testing.assert_allclose(robot.q_upper, [170 * deg, 165 * deg, 1.05, 360 * deg], atol=1e-9)
    np.testing.assert_allclose(robot.effort_limit, [200, 100, 300, 20])
    np.testing.assert_allclose(robot.velocity_limit, [3, 3, 1, 6])


def test_pinocchio_merges_motor_stators_into_their_links(robot: scara.Robot) -> None:
    masses = [robot.model.inertias[j].mass for j in range(1, 5)]
    np.testing.assert_allclose(masses, [25 + 4, 15 + 2 + 1, 5, 1], rtol=1e-12)


def test_payload_is_a_point_mass_at_the_flange(robot: scara.Robot) -> None:
    loaded = scara.load_robot(payload=3.0)
    j = robot.model.frames[robot.ee_frame_id].parentJoint
    before, after = robot.model.inertias[j], loaded.model.inertias[j]
    assert after.mass == pytest.approx(before.mass + 3.0, abs=1e-12)
    # the flange frame is the joint-4 frame: the mass sits at its origin
    com = (before.mass * before.lever + 3.0 * np.zeros(3)) / (before.mass + 3.0)
    np.testing.assert_allclose(after.lever, com, atol=1e-12)


def test_copy_is_independent(robot: scara.Robot) -> None:
    other = robot.copy()
    other.model.inertias[1] = pin.Inertia.Random()
    assert robot.model.inertias[1].mass == pytest.approx(29.0)


def test_example_robot_data_arm_gives_spd_mass_matrix(rng: np.random.Generator) -> None:
    ur5 = scara.load_robot(
        example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), ee_frame="tool0", strict=False
    )
    assert ur5.nq == 6
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, ur5.nq)
        B = pin.crba(ur5.model, ur5.data, q)
        B = np.triu(B) + np.triu(B, 1).T
        np.testing.assert_allclose(B, B.T, atol=1e-12)
        assert np.linalg.eigvalsh(B).min() > 0.0


def test_missing_file_is_reported(tmp_path: Path) -> None:
    with pytest.raises(UrdfError, match="file not found"):
        scara.load_robot(tmp_path / "nope.urdf")


def test_malformed_xml_is_reported(tmp_path: Path) -> None:
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(UrdfError, match="malformed XML"):
        scara.load_robot(bad)


def test_non_urdf_xml_is_reported(tmp_path: Path) -> None:
    bad = tmp_path / "svg.urdf"
    bad.write_text("<svg><rect/></svg>")
    with pytest.raises(UrdfError, match="not a URDF.*<svg>"):
        scara.load_robot(bad)


def test_missing_flange_lists_valid_frames(tmp_path: Path) -> None:
    with pytest.raises(FrameNotFoundError, match="'tool'.*valid frames: .*flange"):
        scara.load_robot(ee_frame="tool")


def test_non_positive_mass_is_reported(tmp_path: Path) -> None:
    path = edited_urdf(tmp_path, '<mass value="15.0"/>', '<mass value="-1.0"/>')
    with pytest.raises(UrdfError, match="link 'link2': mass must be > 0"):
        scara.load_robot(path)


def test_inertia_not_positive_definite_is_reported(tmp_path: Path) -> None:
    path = edited_urdf(tmp_path, 'izz="0.325"', 'izz="-0.325"')
    with pytest.raises(UrdfError, match="link 'link2': inertia is not positive definite"):
        scara.load_robot(path)


def test_triangle_inequality_violation_is_reported(tmp_path: Path) -> None:
    path = edited_urdf(tmp_path, 'izz="0.325"', 'izz="0.5"')  # 0.0205 + 0.3205 < 0.5
    with pytest.raises(UrdfError, match="link 'link2'.*triangle inequality"):
        scara.load_robot(path)


def test_missing_motor_data_is_reported(tmp_path: Path) -> None:
    path = edited_urdf(tmp_path, "<rotorInertia>5.0e-4</rotorInertia>", "")
    with pytest.raises(MotorDataError, match="joint 'joint2'.*no <rotorInertia>"):
        scara.load_robot(path)


def test_transmission_naming_an_unknown_joint_is_reported(tmp_path: Path) -> None:
    path = edited_urdf(
        tmp_path, '<joint name="joint4"><hardware', '<joint name="joint3x"><hardware'
    )
    with pytest.raises(MotorDataError, match="unknown joint 'joint3x'"):
        scara.load_robot(path)


def test_joint_without_transmission_is_reported(tmp_path: Path) -> None:
    text = DEFAULT_URDF.read_text()
    start = text.index('<transmission name="transmission4">')
    end = text.index("</transmission>", start) + len("</transmission>")
    path = tmp_path / "no_motor4.urdf"
    path.write_text(text[:start] + text[end:])
    with pytest.raises(MotorDataError, match="joint 'joint4' has no <transmission>"):
        scara.load_robot(path)


def test_negative_motor_data_is_reported(tmp_path: Path) -> None:
    path = edited_urdf(
        tmp_path,
        "<viscousFriction>1.0e-5</viscousFriction>",
        "<viscousFriction>-1</viscousFriction>",
    )
    with pytest.raises(MotorDataError, match="joint 'joint3'.*viscousFriction.*>= 0"):
        scara.load_robot(path)


def test_damping_contradicting_motor_friction_is_reported(tmp_path: Path) -> None:
    old = '<limit lower="-2.8797932658"'
    path = edited_urdf(tmp_path, old, '<dynamics damping="5.0"/>\n    ' + old)
    with pytest.raises(MotorDataError, match="joint 'joint2'.*damping=5.0.*contradicts.*0.64"):
        scara.load_robot(path)


def test_damping_agreeing_with_motor_friction_is_accepted(tmp_path: Path) -> None:
    old = '<limit lower="-2.8797932658"'
    path = edited_urdf(tmp_path, old, '<dynamics damping="0.64"/>\n    ' + old)
    assert scara.load_robot(path).viscous_friction[1] == pytest.approx(0.64)


def test_negative_payload_is_refused() -> None:
    with pytest.raises(ScaraError, match="payload must be .* >= 0 kg, got -1"):
        scara.load_robot(payload=-1.0)


def test_a_copy_shares_no_array_with_its_original(robot) -> None:
    """Robot.copy(): the model, data, every array (friction, limits, motor data) and the
    link masses are the copy's own; editing them leaves the original unchanged."""
    other = robot.copy()
    before = (robot.viscous_friction.copy(), robot.q_upper.copy(), dict(robot.link_masses))
    other.viscous_friction[0] = 99.0
    other.q_upper[1] = 0.0
    other.link_masses[next(iter(other.link_masses))] = -1.0
    other.model.armature[0] = 123.0
    assert robot.viscous_friction.tolist() == before[0].tolist()
    assert robot.q_upper.tolist() == before[1].tolist()
    assert robot.link_masses == before[2]
    assert robot.model.armature[0] != 123.0
