"""Fault injection: every bad input is a one-line ScaraError that names what was wrong.

Three sources of faults, one section each :

URDF:
    Fault injection on the URDF loader: every bad file is a UrdfError naming the element.

    Each case mutates the reference URDF (one exact text replacement) and asserts the exception
    type and that the message names the element (link or joint, tag) and the attribute. The
    property test mutates numeric attributes at random: the loader either builds a model that
    agrees with the file (checked here independently of the loader's own cross-check) or raises
    UrdfError, never anything else.

scenario, study and run files, strict JSON:
    Fault injection on the data the toolkit reads and writes (items 8, 9 and 11).

    Every case mutates a real input: the seed study (scenarios/seed_study.toml), the seed path
    (scenarios/seed_path.toml), or a run file written by ``ClikResult.save`` / ``SimResult.save``.
    Each asserts the exception type and that the message names the offending key or array;
    the CLI cases assert exit status 2, exactly one line on stderr and no traceback.

public API:
    Fault injection on the public API: every bad argument is a ScaraError naming it.

    Each case calls one public function with one wrong argument (a wrong shape, a wrong type,
    a non-finite number, an out-of-range gain, a run too large for memory) and asserts the
    exception type, that it is a :class:`~scara.errors.ScaraError` and no bare builtin or
    NumPy error, and that the message names the argument. Then the faults that used to pass
    silently: NaN through the dynamics, a plant that is not the controller's arm, and
    divergence messages that did not say which run failed.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import re
import shutil
import stat
import struct
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scara.control import (
    AdaptiveController,
    ConstantTorque,
    OperationalSpaceController,
    RobustController,
)
from scara.errors import (
    GainError,
    InputError,
    MotorDataError,
    NotScaraError,
    OutputError,
    ResourceError,
    RunFileError,
    ScaraError,
    ScenarioError,
    SimulationError,
    SingularityError,
    UrdfError,
)
from scara.io import json_safe, write_json
from scara.robot import DEFAULT_URDF
from scara.runfile import check_replay_frames, check_run_arrays
from scara.study_config import load_study, memory_estimate
from scara.trajectory import Trajectory, build, load
from scara.urdf import example_robot_urdf, parse_urdf
from scara.urdf_build import build_model, captured_output, cross_check
from scara.urdf_check import MAX_DEPTH, MAX_JOINTS, MAX_LINKS

import scara
from scara import clik, simulation
from scara import dynamics as dyn
from scara import kinematics as kin
from scara.cli import main
from tests.utils import edited_urdf

# =============================================================================================
# URDF
# =============================================================================================

TEXT = DEFAULT_URDF.read_text()
LINK2_ORIGIN = '<origin xyz="0.25 0 0"/>\n      <mass value="15.0"/>'
J3_LIMIT = 'lower="0.5" upper="1.05" effort="300" velocity="1.0"'
J1_LIMIT = 'lower="-2.9670597284" upper="2.9670597284" effort="200" velocity="3.0"'
J3_ORIGIN = '<origin xyz="0.5 0 0" rpy="3.141592653589793 0 0"/>'


def _inertial_origin(xyz: str) -> str:
    return LINK2_ORIGIN.replace('xyz="0.25 0 0"', f'xyz="{xyz}"')


# (id, old text, new text, exception type, regex the message must match)
NON_FINITE = [
    (
        "inertial_origin_nan",
        LINK2_ORIGIN,
        _inertial_origin("nan 0 0"),
        UrdfError,
        r"link 'link2' <inertial><origin> xyz='nan 0 0': nan is not a finite",
    ),
    (
        "joint_origin_inf",
        J3_ORIGIN,
        J3_ORIGIN.replace('xyz="0.5', 'xyz="inf'),
        UrdfError,
        r"joint 'joint3' <origin> xyz='inf 0 0': inf is not a finite",
    ),
    (
        "joint_rpy_nan",
        J3_ORIGIN,
        J3_ORIGIN.replace('rpy="3.141592653589793', 'rpy="nan'),
        UrdfError,
        r"joint 'joint3' <origin> rpy='nan 0 0'",
    ),
    (
        "mass_nan",
        '<mass value="15.0"/>',
        '<mass value="nan"/>',
        UrdfError,
        r"link 'link2' <inertial><mass> value='nan'",
    ),
    (
        "inertia_neg_inf",
        'ixx="0.0205"',
        'ixx="-inf"',
        UrdfError,
        r"link 'link2' <inertial><inertia> ixx='-inf'",
    ),
    (
        "limit_lower_nan",
        'lower="0.5"',
        'lower="NaN"',
        UrdfError,
        r"joint 'joint3' <limit> lower='NaN'",
    ),
    (
        "limit_effort_inf",
        'effort="200"',
        'effort="inf"',
        UrdfError,
        r"joint 'joint1' <limit> effort='inf'",
    ),
    (
        "limit_velocity_infinity",
        'velocity="1.0"',
        'velocity="Infinity"',
        UrdfError,
        r"joint 'joint3' <limit> velocity='Infinity'",
    ),
    (
        "axis_nan",
        '<axis xyz="0 0 1"/>',
        '<axis xyz="0 nan 1"/>',
        UrdfError,
        r"joint 'joint1' <axis> xyz='0 nan 1'",
    ),
    (
        "gear_ratio_nan",
        "<mechanicalReduction>80<",
        "<mechanicalReduction>nan<",
        MotorDataError,
        r"transmission 'transmission2' \(joint 'joint2'\) <mechanicalReduction>: nan",
    ),
    (
        "rotor_inertia_inf",
        "<rotorInertia>2.0e-5<",
        "<rotorInertia>inf<",
        MotorDataError,
        r"joint 'joint3'\) <rotorInertia>: inf is not a finite",
    ),
    (
        "color_nan",
        "0.55 0.57 0.60 1.0",
        "nan 0.57 0.60 1.0",
        UrdfError,
        r"material 'grey' <color> rgba='nan",
    ),
    (
        "visual_box_inf",
        '<box size="0.5 0.12 0.10"/>',
        '<box size="inf 0.12 0.10"/>',
        UrdfError,
        r"link 'link1' <visual>\[1\]<geometry><box> size='inf",
    ),
    (
        "overflow_1e309",
        'effort="100"',
        'effort="1e309"',
        UrdfError,
        r"joint 'joint2' <limit> effort='1e309': 1e309 overflows a double",
    ),
]
NOT_A_NUMBER = [
    (
        "effort_word",
        'effort="100"',
        'effort="abc"',
        UrdfError,
        r"joint 'joint2' <limit> effort='abc': 'abc' is not a number",
    ),
    (
        "mass_hex",
        '<mass value="15.0"/>',
        '<mass value="0x0F"/>',
        UrdfError,
        r"link 'link2' <inertial><mass> value='0x0F': '0x0F' is not a number",
    ),
    (
        "gear_ratio_underscore",
        "<mechanicalReduction>80<",
        "<mechanicalReduction>8_0<",
        MotorDataError,
        r"joint 'joint2'\) <mechanicalReduction>: '8_0' is not a number",
    ),
    (
        "xyz_two_values",
        J3_ORIGIN,
        J3_ORIGIN.replace('xyz="0.5 0 0"', 'xyz="0.5 0"'),
        UrdfError,
        r"joint 'joint3' <origin> xyz='0.5 0': expected 3 numbers, found 2",
    ),
]
PARSER_DISAGREEMENT = [  # values Python reads and urdfdom silently drops
    (
        "mass_spaces",
        '<mass value="15.0"/>',
        '<mass value=" 15.0 "/>',
        UrdfError,
        r"link 'link2' <inertial><mass> value=' 15.0 ': spaces around a number",
    ),
    (
        "mass_underflow",
        '<mass value="15.0"/>',
        '<mass value="1e-400"/>',
        UrdfError,
        r"link 'link2' <inertial><mass> value='1e-400': .*below the smallest normal double",
    ),
    (
        "inertia_subnormal",
        'ixy="0" ixz="0" iyy="0.3205"',
        'ixy="1e-310" ixz="0" iyy="0.3205"',
        UrdfError,
        r"link 'link2' <inertial><inertia> ixy='1e-310'",
    ),
    (
        "tab_in_vector",
        LINK2_ORIGIN,
        _inertial_origin("0.25\t0 0"),
        UrdfError,
        r"link 'link2' <inertial>: the model ignored it .*3 kg where the file gives 18 kg",
    ),
]
LIMITS = [
    (
        "lower_above_upper",
        J3_LIMIT,
        J3_LIMIT.replace('lower="0.5" upper="1.05"', 'lower="1.05" upper="0.5"'),
        UrdfError,
        r"joint 'joint3' <limit>: lower 1.05 >= upper 0.5",
    ),
    (
        "lower_equals_upper",
        J1_LIMIT,
        J1_LIMIT.replace('lower="-2.9670597284"', 'lower="2.9670597284"'),
        UrdfError,
        r"joint 'joint1' <limit>: lower 2.96706 >= upper",
    ),
    (
        "velocity_zero",
        J1_LIMIT,
        J1_LIMIT.replace('velocity="3.0"', 'velocity="0"'),
        UrdfError,
        r"joint 'joint1' <limit> velocity='0': must be > 0",
    ),
    (
        "velocity_negative",
        'velocity="6.0"',
        'velocity="-6.0"',
        UrdfError,
        r"joint 'joint4' <limit> velocity='-6.0': must be > 0",
    ),
    (
        "effort_zero",
        'effort="300"',
        'effort="0"',
        UrdfError,
        r"joint 'joint3' <limit> effort='0': must be > 0",
    ),
    (
        "effort_negative",
        'effort="20"',
        'effort="-20"',
        UrdfError,
        r"joint 'joint4' <limit> effort='-20': must be > 0",
    ),
    (
        "limit_missing",
        f"<limit {J3_LIMIT}/>",
        "",
        UrdfError,
        r"joint 'joint3' \(prismatic\) has no <limit>",
    ),
    (
        "effort_missing",
        'effort="100" velocity="3.0"',
        'velocity="3.0"',
        UrdfError,
        r"joint 'joint2' <limit> has no effort attribute",
    ),
    (
        "axis_zero",
        '<axis xyz="0 0 1"/>',
        '<axis xyz="0 0 0"/>',
        UrdfError,
        r"joint 'joint1' <axis> xyz='0 0 0': zero-length axis",
    ),
    (
        "axis_tiny",
        '<axis xyz="0 0 1"/>',
        '<axis xyz="0 0 1e-12"/>',
        UrdfError,
        r"joint 'joint1' <axis> xyz='0 0 1e-12': zero-length axis",
    ),
]
INERTIAL = [
    (
        "two_inertials",  # urdfdom keeps the first, yourdfpy the last
        '<mass value="25.0"/>',
        '<mass value="25.0"/></inertial><inertial><mass value="1.0"/>'
        '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>',
        UrdfError,
        r"link 'link1' has 2 <inertial> elements",
    ),
    (
        "two_masses",
        '<mass value="25.0"/>',
        '<mass value="25.0"/><mass value="1.0"/>',
        UrdfError,
        r"link 'link1' <inertial> has 2 <mass>",
    ),
    (
        "mass_negative",
        '<mass value="25.0"/>',
        '<mass value="-25.0"/>',
        UrdfError,
        r"link 'link1': mass must be > 0 kg, got -25.0",
    ),
    (
        "mass_huge",
        '<mass value="25.0"/>',
        '<mass value="1e300"/>',
        UrdfError,
        r"link 'link1' <inertial><mass> value='1e300': .*plausible range",
    ),
    (
        "inertia_not_pd",
        'izz="0.001"',
        'izz="-0.001"',
        UrdfError,
        r"link 'link3': inertia is not positive definite",
    ),
    (
        "inertia_triangle",
        'ixx="0.0004333333"',
        'ixx="0.01"',
        UrdfError,
        r"link 'flange'.*triangle inequality",
    ),
    (
        "mass_value_missing",
        '<mass value="5.0"/>',
        "<mass/>",
        UrdfError,
        r"link 'link3' <inertial> has no <mass value=...>",
    ),
    (
        "inertia_component_missing",
        'iyz="0" izz="0.0008"',
        'iyz="0"',
        UrdfError,
        r"link 'flange' <inertial><inertia> lacks izz",
    ),
    (
        "damping_negative",
        f"<limit {J1_LIMIT}/>",
        f'<dynamics damping="-1"/><limit {J1_LIMIT}/>',
        UrdfError,
        r"joint 'joint1' <dynamics> damping='-1': must be >= 0",
    ),
    (
        "cylinder_negative",
        '<cylinder radius="0.02" length="1.0"/>',
        '<cylinder radius="-0.02" length="1.0"/>',
        UrdfError,
        r"link 'link3' <visual><geometry><cylinder> radius='-0.02': must be >= 0",
    ),
]
XML_AND_TREE = [
    (
        "doctype_entity",
        '<robot name="scara">',
        '<!DOCTYPE robot [<!ENTITY a "0.5">]>\n<robot name="scara">',
        UrdfError,
        r"DOCTYPE declaration .* refused",
    ),
    (
        "external_entity",
        '<robot name="scara">',
        '<!DOCTYPE robot [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n<robot name="scara">',
        UrdfError,
        r"DOCTYPE declaration .* entities",
    ),
    (
        "unknown_parent",
        '<parent link="link1"/>',
        '<parent link="linkX"/>',
        UrdfError,
        r"joint 'motor2_mount' <parent>: no link named 'linkX'",
    ),
    (
        "cycle",
        '<parent link="base_link"/>',
        '<parent link="flange"/>',
        UrdfError,
        r"cycle: links (\w+) -> .*flange.* -> \1$",
    ),
    (
        "duplicate_link",
        '<link name="motor3">',
        '<link name="motor2">',
        UrdfError,
        r"two links are named 'motor2'",
    ),
    (
        "duplicate_joint",
        '<joint name="motor4_mount"',
        '<joint name="motor3_mount"',
        UrdfError,
        r"two joints are named 'motor3_mount'",
    ),
    (
        "joint_type",
        'type="prismatic"',
        'type="screw"',
        UrdfError,
        r"joint 'joint3': type 'screw' is not one of",
    ),
    (
        "self_joint",
        '<child link="link3"/>',
        '<child link="link2"/>',
        UrdfError,
        r"link 'link2' is the child of two joints|joins link 'link2' to itself",
    ),
    (
        "robot_unnamed",
        '<robot name="scara">',
        "<robot>",
        UrdfError,
        r"<robot> has no name attribute",
    ),
]
J4_TYPE = 'type="revolute">\n    <parent link="link3"/>'
BOX1 = '<geometry><box size="0.5 0.12 0.10"/></geometry>'
ELSEWHERE = [  # geometry, joint kinds, motors on the wrong joint, extension elements
    (
        "visual_without_geometry",
        BOX1,
        "",
        UrdfError,
        r"link 'link1' <visual>\[1\] needs a <geometry> with one of <box>.*found 0",
    ),
    (
        "cylinder_without_radius",
        '<cylinder radius="0.02" length="1.0"/>',
        '<cylinder length="1.0"/>',
        UrdfError,
        r"link 'link3' <visual><geometry><cylinder> has no radius attribute",
    ),
    (
        "mesh_without_filename",
        '<box size="0.5 0.12 0.10"/>',
        "<mesh/>",
        UrdfError,
        r"link 'link1' <visual>\[1\]<geometry><mesh> has no filename attribute",
    ),
    (
        "continuous_joint",
        J4_TYPE,
        J4_TYPE.replace("revolute", "continuous"),
        UrdfError,
        r"joint 'joint4' \(continuous\) has nq=2, nv=1: expected a fixed-base arm",
    ),
    (
        "floating_joint",
        J4_TYPE,
        J4_TYPE.replace("revolute", "floating"),
        UrdfError,
        r"joint 'joint4' \(floating\) has nq=7, nv=6",
    ),
    (
        "motor_on_fixed_joint",
        'type="prismatic"',
        'type="fixed"',
        MotorDataError,
        r"transmission 'transmission3' drives joint 'joint3', which is fixed",
    ),
    (
        "friction_nan",
        f"<limit {J1_LIMIT}/>",
        f'<dynamics friction="nan"/><limit {J1_LIMIT}/>',
        UrdfError,
        r"joint 'joint1' <dynamics> friction='nan': nan is not a finite",
    ),
    (
        "safety_controller_inf",
        f"<limit {J1_LIMIT}/>",
        f'<safety_controller soft_upper_limit="inf" k_velocity="1"/><limit {J1_LIMIT}/>',
        UrdfError,
        r"joint 'joint1' <safety_controller> soft_upper_limit='inf'",
    ),
    (
        "mimic_nan",
        f"<limit {J1_LIMIT}/>",
        f'<mimic joint="joint2" multiplier="nan"/><limit {J1_LIMIT}/>',
        UrdfError,
        r"joint 'joint1' <mimic> multiplier='nan'",
    ),
    (
        "gazebo_text_nan",
        "</robot>",
        '<gazebo reference="link1"><mu1>nan</mu1></gazebo></robot>',
        UrdfError,
        r"<gazebo reference='link1'> <mu1> = 'nan': nan is not a finite",
    ),
    (
        "xml_too_deep",
        "</robot>",
        "<a>" * 300 + "</a>" * 300 + "</robot>",
        UrdfError,
        r"malformed XML: Excessive depth",
    ),
]
J2_LIMIT = '<limit lower="-2.8797932658" upper="2.8797932658" effort="100" velocity="3.0"/>'
J2_ORIGIN_AXIS = '<origin xyz="0.5 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>\n    ' + J2_LIMIT
ONCE_PER_JOINT = [  # an element twice (urdfdom reads the first, yourdfpy the last), a limit
    # urdfdom would default without a word, ranges beyond plausible, names that name nothing
    (
        "two_limits",
        J2_LIMIT,
        J2_LIMIT + J2_LIMIT.replace('effort="100"', 'effort="10"'),
        UrdfError,
        r"joint 'joint2' has 2 <limit> elements; a joint has at most one",
    ),
    (
        "two_origins",
        J2_ORIGIN_AXIS,
        '<origin xyz="0.4 0 0" rpy="0 0 0"/>' + J2_ORIGIN_AXIS,
        UrdfError,
        r"joint 'joint2' has 2 <origin> elements",
    ),
    (
        "two_axes",
        J2_ORIGIN_AXIS,
        J2_ORIGIN_AXIS.replace("<axis", '<axis xyz="1 0 0"/><axis'),
        UrdfError,
        r"joint 'joint2' has 2 <axis> elements",
    ),
    (
        "two_dynamics",
        J2_LIMIT,
        '<dynamics damping="1"/><dynamics damping="9"/>' + J2_LIMIT,
        UrdfError,
        r"joint 'joint2' has 2 <dynamics> elements",
    ),
    (
        "limit_without_lower",
        J2_LIMIT,
        J2_LIMIT.replace('lower="-2.8797932658" ', ""),
        UrdfError,
        r"joint 'joint2' <limit> has no lower attribute \(urdfdom would take 0",
    ),
    (
        "limit_without_upper",
        J2_LIMIT,
        J2_LIMIT.replace('upper="2.8797932658" ', ""),
        UrdfError,
        r"joint 'joint2' <limit> has no upper attribute",
    ),
    (
        "upper_limit_1e300",
        J2_LIMIT,
        J2_LIMIT.replace('upper="2.8797932658"', 'upper="1e300"'),
        UrdfError,
        r"joint 'joint2' <limit> upper='1e300': 1e300 is beyond the plausible range",
    ),
    (
        "effort_limit_1e300",
        J2_LIMIT,
        J2_LIMIT.replace('effort="100"', 'effort="1e300"'),
        UrdfError,
        r"joint 'joint2' <limit> effort='1e300': 1e300 is beyond the plausible range",
    ),
    (
        "mimic_of_no_joint",
        J2_LIMIT,
        '<mimic joint="jointX"/>' + J2_LIMIT,
        UrdfError,
        r"joint 'joint2' <mimic joint='jointX'>: no joint of that name",
    ),
    (
        "fullwidth_digit_in_origin",
        J2_ORIGIN_AXIS,
        J2_ORIGIN_AXIS.replace('xyz="0.5 0 0"', 'xyz="\uff10.5 0 0"'),
        UrdfError,
        r"joint 'joint2' <origin> xyz=.*is not a number",
    ),
    (
        "fullwidth_digit_in_reduction",
        "<mechanicalReduction>",
        "<mechanicalReduction>\uff18",
        MotorDataError,
        r"transmission 'transmission1' \(joint 'joint1'\) <mechanicalReduction>: .* is not a number",
    ),
]
URDF_CASES = NON_FINITE + NOT_A_NUMBER + PARSER_DISAGREEMENT + LIMITS + INERTIAL + XML_AND_TREE
URDF_CASES += ELSEWHERE
URDF_CASES += ONCE_PER_JOINT


@pytest.mark.parametrize(
    ("old", "new", "error", "pattern"), [c[1:] for c in URDF_CASES], ids=[c[0] for c in URDF_CASES]
)
def test_bad_urdf_is_a_urdf_error_naming_the_element(
    tmp_path: Path, old: str, new: str, error: type, pattern: str
) -> None:
    path = edited_urdf(tmp_path, old, new)
    with pytest.raises(error, match=pattern) as info:
        scara.load_robot(path)
    assert isinstance(info.value, UrdfError)
    assert "\n" not in str(info.value), "the message must be one line"


CLI_CASES = ["inertial_origin_nan", "tab_in_vector", "doctype_entity", "lower_above_upper"]
CLI_CASES += ["mass_underflow", "continuous_joint", "cycle", "xml_too_deep", "gear_ratio_nan"]


@pytest.mark.parametrize("case", CLI_CASES)
def test_info_on_a_bad_urdf_exits_2_with_one_line(tmp_path: Path, capfd, case: str) -> None:
    _, old, new, _, pattern = next(c for c in URDF_CASES if c[0] == case)
    path = edited_urdf(tmp_path, old, new)
    assert main(["info", "--urdf", str(path)]) == 2
    out, err = capfd.readouterr()
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and "at line" not in err, err
    assert err.startswith("scara: error: ") and out == ""
    assert re.search(pattern, err), err


def _chain(n: int, kind: str = "revolute", star: bool = False) -> str:
    """A robot of ``n`` unit-mass links, in a chain (or all on the root with ``star``)."""
    inertial = (
        '<inertial><mass value="1"/>'
        '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'
    )
    parts = ['<robot name="big">', f'<link name="l0">{inertial}</link>']
    for i in range(1, n):
        parent = "l0" if star else f"l{i - 1}"
        parts.append(f'<link name="l{i}">{inertial}</link>')
        parts.append(
            f'<joint name="j{i}" type="{kind}"><parent link="{parent}"/><child link="l{i}"/>'
            '<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        )
    return "\n".join(parts + ["</robot>"])


@pytest.mark.parametrize(
    ("n", "kind", "star", "pattern"),
    [
        (5000, "revolute", False, rf"5000 links and 4999 joints; .* at most {MAX_LINKS} links"),
        (3000, "fixed", False, rf"3000 links and 2999 joints; .*{MAX_JOINTS} joints"),
        (MAX_LINKS + 1, "fixed", True, rf"{MAX_LINKS + 1} links and {MAX_LINKS} joints"),
        (MAX_DEPTH + 2, "revolute", False, rf"chain of {MAX_DEPTH + 1} joints.* {MAX_DEPTH}"),
    ],
    ids=["chain_5000", "fixed_chain_3000", "star_257", "chain_too_deep"],
)
def test_oversized_robot_is_refused_with_the_numbers(
    tmp_path: Path, n: int, kind: str, star: bool, pattern: str
) -> None:
    path = tmp_path / "big.urdf"
    path.write_text(_chain(n, kind, star))
    with pytest.raises(UrdfError, match=pattern):
        scara.load_robot(path, strict=False, ee_frame="universe")


def test_robot_at_the_depth_limit_loads(tmp_path: Path) -> None:
    path = tmp_path / "deep.urdf"
    path.write_text(_chain(MAX_DEPTH + 1))
    robot = scara.load_robot(path, strict=False, ee_frame="universe")
    assert robot.nq == MAX_DEPTH
    assert sum(Y.mass for Y in robot.model.inertias) == pytest.approx(MAX_DEPTH + 1)


@pytest.mark.parametrize(
    ("relative", "ee_frame", "nq"),
    [
        ("ur_description/urdf/ur5_robot.urdf", "tool0", 6),
        ("so_arm_description/urdf/so100.urdf", "universe", 6),
        ("centauro_description/urdf/centauro.urdf", "universe", 39),  # wheels: no lower/upper
        ("romeo_description/urdf/romeo.urdf", "universe", 55),  # fingers: effort 0 ("unknown")
        ("panda_description/urdf/panda.urdf", "panda_link8", 9),  # damping, no motor data
    ],
)
def test_example_robots_still_load_leniently(relative: str, ee_frame: str, nq: int) -> None:
    """The checks let published arms through with ``strict=False`` and refuse them strictly."""
    path = example_robot_urdf(relative)
    robot = scara.load_robot(path, ee_frame=ee_frame, strict=False)
    assert robot.nq == nq
    if "panda" in relative:  # its joints' damping, as the file gives it (no motor data)
        assert robot.model.damping.tolist() == [0.003] * 7 + [0.3] * 2
    with pytest.raises(UrdfError, match=r"joint '\w+'|link '\w+'|transmission"):
        scara.load_robot(path, ee_frame=ee_frame)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"payload": float("nan")}, r"payload must be a finite mass >= 0 kg, got nan"),
        ({"payload": float("inf")}, r"payload must be a finite mass >= 0 kg, got inf"),
        ({"payload": -1.0}, r"payload must be a finite mass >= 0 kg, got -1.0"),
        ({"payload": "3"}, r"payload must be .* got str '3'"),
        ({"payload": True}, r"payload must be .* got bool True"),
        ({"payload": [3.0]}, r"payload must be .* got list"),
        ({"payload": 1e12}, r"payload must be at most 1e\+09 kg, got 1e\+12"),
        ({"urdf": 3}, r"urdf must be a path .* got int 3"),
        ({"urdf": b"robots/scara/scara.urdf"}, r"urdf must be a path .* got bytes"),
        ({"ee_frame": 5}, r"ee_frame must be a frame name .* got int 5"),
        ({"ee_frame": None}, r"ee_frame must be a frame name .* got NoneType"),
        ({"strict": "yes"}, r"strict must be True or False, got str 'yes'"),
    ],
    ids=lambda v: str(v)[:30],
)
def test_wrong_arguments_are_an_input_error(kwargs: dict, pattern: str) -> None:
    with pytest.raises(InputError, match=pattern):
        scara.load_robot(**kwargs)


@pytest.mark.parametrize(
    ("name", "content", "pattern"),
    [
        ("folder", None, r"folder: is a folder, not a URDF file"),
        ("nul\0byte.urdf", None, r"cannot read the file: embedded null byte"),
        ("latin1.urdf", TEXT.replace("grey", "gr\xe9y").encode("latin-1"), r"not UTF-8 text"),
        ("utf16.urdf", TEXT.encode("utf-16"), r"not UTF-8 text"),
        ("empty.urdf", b"", r"malformed XML: Document is empty"),
        ("svg.urdf", b"<svg><rect/></svg>", r"not a URDF: the root element is <svg>"),
    ],
    ids=["folder", "nul_in_name", "latin1", "utf16", "empty", "svg"],
)
def test_unreadable_files_are_a_urdf_error(
    tmp_path: Path, name: str, content: bytes | None, pattern: str
) -> None:
    (tmp_path / "folder").mkdir()
    if content is not None:
        (tmp_path / name).write_bytes(content)
    with pytest.raises(UrdfError, match=pattern):
        scara.load_robot(tmp_path / name)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX named pipes")
def test_a_named_pipe_or_a_loop_of_links_is_refused_for_what_it_is(tmp_path: Path) -> None:
    """Neither is "file not found": a named pipe is never opened (reading one blocks until a
    writer comes), and a loop of symbolic links is named as one."""
    os.mkfifo(tmp_path / "pipe.urdf")
    with pytest.raises(UrdfError, match=r"pipe\.urdf: is a named pipe \(FIFO\), not a URDF file"):
        scara.load_robot(tmp_path / "pipe.urdf")
    (tmp_path / "a.urdf").symlink_to(tmp_path / "b.urdf")
    (tmp_path / "b.urdf").symlink_to(tmp_path / "a.urdf")
    with pytest.raises(UrdfError, match=r"a\.urdf: cannot read the file: Too many levels of symb"):
        scara.load_robot(tmp_path / "a.urdf")
    # the scenario and run-file readers, the same way (scara.io.file_kind)
    from scara.runfile import load_npz
    from scara.trajectory.scenario import read_toml

    with pytest.raises(ScenarioError, match=r"is a named pipe \(FIFO\), not a scenario file"):
        read_toml(tmp_path / "pipe.urdf")
    with pytest.raises(ScenarioError, match=r"cannot read the scenario file: Too many levels"):
        read_toml(tmp_path / "a.urdf")
    with pytest.raises(RunFileError, match=r"is a named pipe \(FIFO\), not a run file"):
        load_npz(tmp_path / "pipe.urdf", ())
    with pytest.raises(RunFileError, match=r"cannot read the run file: Too many levels"):
        load_npz(tmp_path / "a.urdf", ())


def test_cross_check_names_a_link_whose_inertia_urdfdom_dropped(tmp_path: Path) -> None:
    """Bypass the text checks: urdfdom ignores link2's <inertial> (nan origin), yourdfpy not."""
    _, doc = parse_urdf(DEFAULT_URDF)
    model, note = build_model(TEXT.replace(LINK2_ORIGIN, _inertial_origin("nan 0 0")), tmp_path)
    assert model.inertias[2].mass == pytest.approx(3.0)  # 15 kg link dropped, motors remain
    with pytest.raises(UrdfError, match=r"link 'link2' <inertial>: the model ignored it") as e:
        cross_check(model, doc, tmp_path, note)
    assert "Could not parse inertial element for Link [link2]" in str(e.value)


def test_cross_check_names_a_limit_the_model_got_wrong(tmp_path: Path) -> None:
    _, doc = parse_urdf(DEFAULT_URDF)
    model, _ = build_model(TEXT.replace('effort="300"', 'effort="30"'), tmp_path)
    with pytest.raises(UrdfError, match=r"joint 'joint3' <limit> effort: the model has 30"):
        cross_check(model, doc, tmp_path)


def test_cross_check_names_a_misplaced_joint(tmp_path: Path) -> None:
    _, doc = parse_urdf(DEFAULT_URDF)
    model, _ = build_model(TEXT.replace(J3_ORIGIN, J3_ORIGIN.replace("0.5", "0.6")), tmp_path)
    with pytest.raises(UrdfError, match=r"joint 'joint3' <origin>: the model places it at"):
        cross_check(model, doc, tmp_path)


def test_stderr_is_captured_and_restored_even_on_error(capfd) -> None:
    before = os.fstat(2)
    with pytest.raises(RuntimeError, match="inside"):
        with captured_output() as captured:
            os.write(2, b"from C++\n")
            raise RuntimeError("inside")
    after = os.fstat(2)
    assert (before.st_dev, before.st_ino) == (after.st_dev, after.st_ino)
    assert captured == ["from C++\n"]
    os.write(2, b"visible again\n")
    assert capfd.readouterr().err == "visible again\n"


def test_urdfdom_noise_is_dropped_when_the_load_succeeds(tmp_path: Path, capfd) -> None:
    path = edited_urdf(tmp_path, '<material name="orange"/>', '<material name="undefined"/>')
    assert scara.load_robot(path).nq == 4
    assert capfd.readouterr().err == ""


# --- motor data: bounded, so that k_r^2 I_m and k_r^2 f_m are finite -----------------------

MOTOR_CASES = [  # (id, old, new, exception type, regex the message must match)
    (
        "reduction_1e200",
        "<mechanicalReduction>100<",
        "<mechanicalReduction>1e200<",
        MotorDataError,
        r"transmission 'transmission1' \(joint 'joint1'\) <mechanicalReduction> = 1e\+200 is "
        r"outside the physical range \[1e-06, 1e\+06\]",
    ),
    (
        "reduction_1e160",
        "<mechanicalReduction>80<",
        "<mechanicalReduction>1e160<",
        MotorDataError,
        r"\(joint 'joint2'\) <mechanicalReduction> = 1e\+160 is outside",
    ),
    (
        "reduction_just_above",
        "<mechanicalReduction>80<",
        "<mechanicalReduction>1.000001e6<",
        MotorDataError,
        r"\(joint 'joint2'\) <mechanicalReduction> = 1e\+06 is outside",
    ),
    (
        "reduction_1e-300",
        "<mechanicalReduction>100<",
        "<mechanicalReduction>1e-300<",
        MotorDataError,
        r"\(joint 'joint1'\) <mechanicalReduction> = 1e-300 is outside",
    ),
    (
        "reduction_zero",
        "<mechanicalReduction>80<",
        "<mechanicalReduction>0<",
        MotorDataError,
        r"\(joint 'joint2'\) <mechanicalReduction> = 0 is outside",
    ),
    (
        "reduction_negative_strict",
        "<mechanicalReduction>80<",
        "<mechanicalReduction>-80<",
        MotorDataError,
        r"\(joint 'joint2'\) <mechanicalReduction> = -80 is outside",
    ),
    (
        "rotor_inertia_1e300",
        "<rotorInertia>1.0e-3<",
        "<rotorInertia>1e300<",
        MotorDataError,
        r"\(joint 'joint1'\) <rotorInertia> = 1e\+300: must be >= 0 and at most 1000 kg m\^2",
    ),
    (
        "rotor_inertia_1e4",
        "<rotorInertia>2.0e-5<",
        "<rotorInertia>1e4<",
        MotorDataError,
        r"\(joint 'joint3'\) <rotorInertia> = 10000: must be >= 0 and at most 1000",
    ),
    (
        "viscous_friction_1e300",
        "<viscousFriction>1.0e-4<",
        "<viscousFriction>1e300<",
        MotorDataError,
        r"\(joint 'joint1'\) <viscousFriction> = 1e\+300: must be >= 0 and at most 1e\+06",
    ),
    (
        "two_reductions",
        "<mechanicalReduction>80</mechanicalReduction>",
        "<mechanicalReduction>80</mechanicalReduction><mechanicalReduction>8</mechanicalReduction>",
        MotorDataError,
        r"transmission 'transmission2' \(joint 'joint2'\): <actuator> has 2 <mechanicalReduction>",
    ),
    (
        "coulomb_friction_1e300",
        f"<limit {J1_LIMIT}/>",
        f'<dynamics friction="1e300"/><limit {J1_LIMIT}/>',
        UrdfError,
        r"joint 'joint1' <dynamics> friction='1e300': 1e300 is beyond the plausible range",
    ),
    (
        "damping_1e300",
        f"<limit {J1_LIMIT}/>",
        f'<dynamics damping="1e300"/><limit {J1_LIMIT}/>',
        UrdfError,
        r"joint 'joint1' <dynamics> damping='1e300': 1e300 is beyond the plausible range",
    ),
    (
        "rpy_1e300",
        '<origin xyz="0 0 1.0" rpy="0 0 0"/>',
        '<origin xyz="0 0 1.0" rpy="1e300 0 0"/>',
        UrdfError,
        r"joint 'joint1' <origin> rpy='1e300 0 0': 1e300 is beyond the plausible range",
    ),
    (
        "limit_span_overflows",
        J1_LIMIT,
        J1_LIMIT.replace(
            'lower="-2.9670597284" upper="2.9670597284"', 'lower="-1.7e308" upper="1.7e308"'
        ),
        UrdfError,
        r"joint 'joint1' <limit> lower='-1.7e308': -1.7e308 is beyond the plausible range",
    ),
    (
        "huge_velocity_limit",
        J1_LIMIT,
        J1_LIMIT.replace('velocity="3.0"', 'velocity="1e300"'),
        UrdfError,
        r"joint 'joint1' <limit> velocity='1e300': 1e300 is beyond the plausible range",
    ),
]


@pytest.mark.parametrize(
    ("old", "new", "error", "pattern"),
    [c[1:] for c in MOTOR_CASES],
    ids=[c[0] for c in MOTOR_CASES],
)
def test_motor_data_and_absurd_numbers_are_refused(
    tmp_path: Path, old: str, new: str, error: type, pattern: str
) -> None:
    path = edited_urdf(tmp_path, old, new)
    with pytest.raises(error, match=pattern) as info:
        scara.load_robot(path)
    assert isinstance(info.value, UrdfError) and "\n" not in str(info.value)


def test_huge_reduction_on_every_transmission_names_the_first_joint(tmp_path: Path) -> None:
    path = tmp_path / "all.urdf"
    path.write_text(re.sub(r"<mechanicalReduction>[^<]*<", "<mechanicalReduction>1e300<", TEXT))
    with pytest.raises(MotorDataError, match=r"\(joint 'joint1'\) <mechanicalReduction> = 1e\+300"):
        scara.load_robot(path)
    with pytest.raises(MotorDataError, match=r"\(joint 'joint1'\) <mechanicalReduction>"):
        scara.load_robot(path, strict=False)  # the bounds hold for every robot


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("<mechanicalReduction>80<", "<mechanicalReduction>1e6<"),
        ("<rotorInertia>5.0e-4<", "<rotorInertia>1e3<"),
        ("<viscousFriction>1.0e-4<", "<viscousFriction>1e6<"),  # of joint 1
        ("<mechanicalReduction>80<", "<mechanicalReduction>1e-6<"),
    ],
    ids=["reduction_1e6", "rotor_1e3", "friction_1e6", "reduction_1e-6"],
)
def test_motor_data_at_the_bounds_load_with_finite_dynamics(
    tmp_path: Path, old: str, new: str
) -> None:
    robot = scara.load_robot(edited_urdf(tmp_path, old, new))
    k_r, I_m, f_m = robot.gear_ratio, robot.rotor_inertia, robot.motor_friction
    np.testing.assert_allclose(robot.armature, k_r**2 * I_m, rtol=1e-12)
    np.testing.assert_allclose(robot.viscous_friction, k_r**2 * f_m, rtol=1e-12)
    M = dyn.mass_matrix(robot, np.array([0.1, 0.5, 0.7, 0.2]))
    assert np.all(np.isfinite(M)) and np.all(np.isfinite(robot.armature))


def test_negative_reduction_is_a_direction_convention_when_lenient(tmp_path: Path) -> None:
    path = edited_urdf(tmp_path, "<mechanicalReduction>80<", "<mechanicalReduction>-80<")
    robot = scara.load_robot(path, strict=False)
    assert robot.gear_ratio[1] == -80.0
    assert robot.armature[1] == pytest.approx(80.0**2 * 5.0e-4, rel=1e-12)
    bad = edited_urdf(tmp_path, "<mechanicalReduction>80<", "<mechanicalReduction>-2e6<", "b.urdf")
    with pytest.raises(MotorDataError, match=r"\(joint 'joint2'\) .* outside .* \+-\[1e-06"):
        scara.load_robot(bad, strict=False)


@pytest.mark.parametrize(
    ("quantity", "index", "pattern"),
    [
        ("armature", 1, r"joint 'joint2': the model's armature is not finite \(inf\)"),
        ("damping", 2, r"joint 'joint3': the model's damping is not finite \(nan\)"),
        ("effortLimit", 0, r"joint 'joint1': the model's effort limit is not finite"),
        ("lowerPositionLimit", 3, r"joint 'joint4': the model's lower position limit"),
        ("inertias", 2, r"joint 'joint2': the model's inertia of the body it moves"),
        ("jointPlacements", 3, r"joint 'joint3': the model's placement is not finite"),
    ],
)
def test_a_non_finite_model_quantity_is_named(quantity: str, index: int, pattern: str) -> None:
    """The net under the bounds: any non-finite number the model holds is a UrdfError."""
    from scara.urdf_build import check_model_finite

    model = scara.load_robot().model.copy()
    check_model_finite(model, DEFAULT_URDF)  # the reference is finite
    value = math.inf if quantity != "damping" else math.nan
    if quantity == "inertias":
        model.inertias[index] = pin.Inertia(math.inf, np.zeros(3), np.eye(3))
    elif quantity == "jointPlacements":
        model.jointPlacements[index] = pin.SE3(np.eye(3), np.array([math.inf, 0.0, 0.0]))
    else:
        values = np.array(getattr(model, quantity), dtype=float)
        values[index] = value
        setattr(model, quantity, values)
    with pytest.raises(UrdfError, match=pattern):
        check_model_finite(model, DEFAULT_URDF)


# --- the XML declaration and every error of the XML parser ----------------------------------

BOM = b"\xef\xbb\xbf"
BODY = TEXT.split("?>", 1)[1].encode()


@pytest.mark.parametrize(
    ("head", "pattern"),
    [
        (BOM + b'<?xml version="1.0" encoding="utf-16"?>', r"declares encoding 'utf-16'"),
        (b'<?xml version="1.0" encoding="utf-16"?>', r"declares encoding 'utf-16'"),
        (BOM + b"<?xml version='1.0' encoding='UTF-32'?>", r"declares encoding 'UTF-32'"),
        (BOM + b'<?xml version="1.0" encoding="bogus"?>', r"declares encoding 'bogus'"),
        (b'<?xml version="1.0" encoding="ISO-2022-JP"?>', r"declares encoding 'ISO-2022-JP'"),
        (b'<?xml version="1.0" encoding=""?>', r"declares encoding ''"),
        (BOM + b'<?xml version="1.0" encoding="utf-8 "?>', r"declares encoding 'utf-8 '"),
        (b'<?xml version="1.0" encoding=utf-8?>', r"malformed XML: .*"),
        (b'<?xml version="9.9" standalone="maybe"?>', r"malformed XML: .*"),
    ],
    ids=[
        "bom_utf16",
        "utf16",
        "bom_utf32",
        "bom_bogus",
        "iso2022",
        "empty",
        "space",
        "unquoted",
        "standalone",
    ],
)
def test_declared_encoding_other_than_utf8_is_a_urdf_error(
    tmp_path: Path, head: bytes, pattern: str
) -> None:
    path = tmp_path / "declared.urdf"
    path.write_bytes(head + BODY)
    with pytest.raises(UrdfError, match=pattern) as info:
        scara.load_robot(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


@pytest.mark.parametrize(
    "head",
    [
        BOM + b'<?xml version="1.0"?>',
        BOM + b'<?xml version="1.0" encoding="UTF-8"?>',
        b"<?xml version='1.0' encoding='us-ascii'?>",
        b"",
    ],
    ids=["bom", "bom_utf8", "ascii", "no_declaration"],
)
def test_utf8_declarations_and_a_bom_still_load(tmp_path: Path, head: bytes) -> None:
    path = tmp_path / "ok.urdf"
    path.write_bytes(head + BODY)
    assert scara.load_robot(path).nq == 4


@pytest.mark.parametrize(
    "error",
    [
        ValueError("Unicode strings with encoding declaration are not supported"),
        LookupError("unknown encoding: 'x-nope'"),
        UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte"),
        pytest.param("ParserError", id="ParserError"),
        pytest.param("XMLSyntaxError", id="XMLSyntaxError"),
    ],
    ids=lambda e: type(e).__name__,
)
def test_every_error_of_the_xml_parser_is_one_line(monkeypatch, error: object) -> None:
    from lxml import etree
    from scara.urdf import parse_xml

    if error == "ParserError":
        error = etree.ParserError("no parser\nfor this")
    elif error == "XMLSyntaxError":
        error = etree.XMLSyntaxError("Blank needed here\nat line 1", None, 1, 38)

    def broken(*args: object, **kwargs: object) -> None:
        raise error  # type: ignore[misc]

    monkeypatch.setattr(etree, "fromstring", broken)
    with pytest.raises(UrdfError, match=r"x\.urdf: malformed XML: \S") as info:
        parse_xml(BODY, Path("x.urdf"))
    assert "\n" not in str(info.value)


# --- strict mode: a moving link without <inertial> ------------------------------------------


def _link_edited(name: str, *drop: str) -> str:
    """TEXT with the ``drop`` child elements (``inertial``, ``visual``) of link ``name`` removed."""
    block = re.search(rf'<link name="{name}">.*?</link>', TEXT, re.DOTALL)
    assert block is not None, name
    new = block.group(0)
    for tag in drop:
        new = re.sub(rf"\s*<{tag}>.*?</{tag}>", "", new, flags=re.DOTALL)
    return TEXT.replace(block.group(0), new)


@pytest.mark.parametrize(
    ("link", "drop", "pattern"),
    [
        (
            "link2",
            ("inertial",),
            r"link 'link2' has a <visual> but no <inertial>: the body "
            r"moved by joint 'joint2' would lose",
        ),
        ("link1", ("inertial",), r"link 'link1' has a <visual> but no <inertial>.*'joint1'"),
        ("link3", ("inertial",), r"link 'link3' has a <visual> but no <inertial>.*'joint3'"),
        ("flange", ("inertial",), r"link 'flange' has a <visual> but no <inertial>.*'joint4'"),
        (
            "flange",
            ("inertial", "visual"),
            r"link 'flange' has no <inertial>: the body moved "
            r"by joint 'joint4' would be massless",
        ),
    ],
    ids=["link2", "link1", "link3", "flange", "bare_flange"],
)
def test_strict_load_refuses_a_moving_link_without_inertial(
    tmp_path: Path, link: str, drop: tuple[str, ...], pattern: str
) -> None:
    path = tmp_path / "massless.urdf"
    path.write_text(_link_edited(link, *drop))
    with pytest.raises(UrdfError, match=pattern) as info:
        scara.load_robot(path)
    assert "\n" not in str(info.value)
    robot = scara.load_robot(path, strict=False)  # other arms: accepted, as the file says
    assert link not in robot.link_masses


def test_bare_frame_link_may_leave_its_mass_to_links_fixed_to_it(tmp_path: Path) -> None:
    """link2 as a pure frame: the 3 kg of motors 3 and 4 fixed to it are its body's mass."""
    path = tmp_path / "frame.urdf"
    path.write_text(_link_edited("link2", "inertial", "visual"))
    robot = scara.load_robot(path)
    assert robot.model.inertias[2].mass == pytest.approx(3.0)
    none_fixed = tmp_path / "none.urdf"
    none_fixed.write_text(_massless_frame_without_fixed_mass())
    with pytest.raises(
        UrdfError,
        match=r"link 'link2' has no <inertial>, nor has any link "
        r"fixed to it \('motor\d', 'motor\d'\): the body moved by joint 'joint2'",
    ):
        scara.load_robot(none_fixed)


def _massless_frame_without_fixed_mass() -> str:
    text = _link_edited("link2", "inertial", "visual")
    for motor in ("motor3", "motor4"):
        block = re.search(rf'<link name="{motor}">.*?</link>', text, re.DOTALL)
        assert block is not None
        text = text.replace(block.group(0), f'<link name="{motor}"/>')
    return text


URDF_CLI_FAULTS = [
    (
        "huge_reduction",
        lambda: TEXT.replace("<mechanicalReduction>100<", "<mechanicalReduction>1e200<"),
        r"<mechanicalReduction> = 1e\+200 is outside",
    ),
    (
        "bom_utf16",
        lambda: BOM + b'<?xml version="1.0" encoding="utf-16"?>' + BODY,
        r"declares encoding 'utf-16'",
    ),
    (
        "no_inertial_link2",
        lambda: _link_edited("link2", "inertial"),
        r"link 'link2' has a <visual> but no <inertial>",
    ),
]


@pytest.mark.parametrize(
    ("make", "pattern"), [c[1:] for c in URDF_CLI_FAULTS], ids=[c[0] for c in URDF_CLI_FAULTS]
)
def test_info_on_motor_encoding_and_inertial_faults_exits_2_with_one_line(
    tmp_path: Path, capfd, make: Callable[[], str | bytes], pattern: str
) -> None:
    content = make()
    path = tmp_path / "fault.urdf"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    assert main(["info", "--urdf", str(path)]) == 2
    out, err = capfd.readouterr()
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and "warning" not in err, err
    assert err.startswith("scara: error: ") and out == ""
    assert re.search(pattern, err), err


# --- property: random numeric mutations load a model that agrees with the file, or fail ---

URDF_ROOT = ET.fromstring(TEXT)
NUMERIC = {
    "origin": ("xyz", "rpy"),
    "mass": ("value",),
    "inertia": ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"),
    "axis": ("xyz",),
    "limit": ("lower", "upper", "effort", "velocity"),
    "box": ("size",),
    "cylinder": ("radius", "length"),
    "color": ("rgba",),
}
SITES = [  # (element index in document order, attribute or None for text, token index)
    (i, attr, k)
    for i, el in enumerate(URDF_ROOT.iter())
    for attr in NUMERIC.get(el.tag, ())
    if el.get(attr) is not None
    for k in range(len(el.get(attr, "").split()))
] + [
    (i, None, 0)
    for i, el in enumerate(URDF_ROOT.iter())
    if el.tag in ("mechanicalReduction", "rotorInertia", "viscousFriction")
]
SPECIAL = ["nan", "inf", "-inf", "0", "-0.0", "-1", "1e300", "-1e300", "1e-300", "1e-400"]
SPECIAL += ["1e309", "0.5", "2", "1e6", "-0.25", "3.0", "1e-12", "100"]
VALUES = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats(min_value=-10.0, max_value=10.0).map(repr),
    st.floats().map(repr),  # anything a double can be, nan and inf included
)


def _original(site: tuple[int, str | None, int]) -> float:
    i, attr, k = site
    el = list(URDF_ROOT.iter())[i]
    return float(el.text if attr is None else el.get(attr, "").split()[k])


@st.composite
def edit(draw: st.DrawFn) -> tuple[tuple[int, str | None, int], str]:
    """One site and its new value: a special one, any double, or the old one scaled."""
    site = draw(st.sampled_from(SITES))
    scaled = st.floats(min_value=0.5, max_value=2.0).map(lambda f: repr(f * _original(site)))
    return site, draw(st.one_of(VALUES, scaled, scaled))


def _urdf_mutated(edits: list[tuple[tuple[int, str | None, int], str]]) -> ET.Element:
    root = ET.fromstring(TEXT)
    elements = list(root.iter())
    for (i, attr, k), value in edits:
        el = elements[i]
        if attr is None:
            el.text = value
        else:
            tokens = el.get(attr, "").split()
            tokens[k] = value
            el.set(attr, " ".join(tokens))
    return root


def _T(el: ET.Element | None) -> np.ndarray:
    """Homogeneous transform of an <origin> read from the file (xyz, rpy)."""
    T = np.eye(4)
    if el is not None:
        T[:3, :3] = pin.rpy.rpyToMatrix(*map(float, el.get("rpy", "0 0 0").split()))
        T[:3, 3] = list(map(float, el.get("xyz", "0 0 0").split()))
    return T


def _assert_agrees_with_file(robot: scara.Robot, root: ET.Element) -> None:
    """Masses and centres of mass per body, joint placements, limits and motors vs the file."""
    links = {ln.get("name"): ln for ln in root.findall("link")}
    joints = {j.get("name"): j for j in root.findall("joint")}
    bodies = {
        "universe": ["base_link"],
        "joint1": ["link1", "motor2"],
        "joint2": ["link2", "motor3", "motor4"],
        "joint3": ["link3"],
        "joint4": ["flange"],
    }
    mounts = {"motor2": "motor2_mount", "motor3": "motor3_mount", "motor4": "motor4_mount"}
    m = robot.model
    for jid, (body, names) in enumerate(bodies.items()):
        mass, moment = 0.0, np.zeros(3)
        for name in names:
            inertial = links[name].find("inertial")
            mi = float(inertial.find("mass").get("value"))
            T = _T(joints[mounts[name]].find("origin")) if name in mounts else np.eye(4)
            com = (T @ _T(inertial.find("origin")))[:3, 3]
            mass, moment = mass + mi, moment + mi * com
        assert m.inertias[jid].mass == pytest.approx(mass, rel=1e-9), body
        np.testing.assert_allclose(m.inertias[jid].lever, moment / mass, rtol=1e-7, atol=1e-9)
    for q, name in enumerate(robot.joint_names):
        joint = joints[name]
        np.testing.assert_allclose(
            m.jointPlacements[q + 1].homogeneous, _T(joint.find("origin")), atol=1e-9
        )
        limit = joint.find("limit")
        got = [robot.q_lower[q], robot.q_upper[q], robot.effort_limit[q], robot.velocity_limit[q]]
        want = [float(limit.get(a)) for a in ("lower", "upper", "effort", "velocity")]
        np.testing.assert_allclose(got, want, rtol=1e-12)
    for tr in root.findall("transmission"):
        q = robot.joint_names.index(tr.find("joint").get("name"))
        k_r = float(tr.find("actuator/mechanicalReduction").text)
        I_m = float(tr.find("actuator/rotorInertia").text)
        assert robot.gear_ratio[q] == pytest.approx(k_r, rel=1e-12)
        assert robot.armature[q] == pytest.approx(k_r**2 * I_m, rel=1e-12)


@settings(
    max_examples=50,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(st.lists(edit(), min_size=1, max_size=3))
def test_random_numeric_mutations_load_faithfully_or_raise_urdf_error(edits) -> None:
    root = _urdf_mutated(edits)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mutated.urdf"
        path.write_bytes(ET.tostring(root))
        try:
            robot = scara.load_robot(path)
        except UrdfError as exc:
            assert "\n" not in str(exc) and str(path) in str(exc)
            return
        except ScaraError as exc:  # pragma: no cover - a failure of the property
            pytest.fail(f"{type(exc).__name__} instead of UrdfError: {exc}")
    _assert_agrees_with_file(robot, root)


# =============================================================================================
# scenario, study and run files, strict JSON
# =============================================================================================

DATA_ROOT = Path(__file__).resolve().parent.parent
SEED_PATH = DATA_ROOT / "scenarios" / "seed_path.toml"
SEED_STUDY = DATA_ROOT / "scenarios" / "seed_study.toml"
Q0 = np.array([0.3, 0.8, 0.8, 0.1])
SHORT_PATH = """
name = "short"
duration = 0.5
waypoints = [[0.30, 0.20, 0.0, "0"], [0.35, 0.20, 0.0, "pi/12"], [0.40, 0.20, 0.1, "pi/10"]]
"""


# --- fixtures: a folder with the seed files, and two real run files ----------------------------


@pytest.fixture(scope="module")
def seed_dir(tmp_path_factory) -> Path:
    """A folder holding copies of the seed path and the seed study (path relative to it)."""
    d = tmp_path_factory.mktemp("seed")
    shutil.copy(SEED_PATH, d / "seed_path.toml")
    shutil.copy(SEED_STUDY, d / "seed_study.toml")
    return d


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """A CLIK run (0.5 s at 10 ms) and a simulation run (50 ms) saved by the package."""
    d = tmp_path_factory.mktemp("runs")
    robot = scara.load_robot()
    short = d / "short.toml"
    short.write_text(SHORT_PATH)
    res = clik.solve(robot, load(short), "inverse", dt=1e-2, duration=0.5)
    res.save(d / "clik.npz")
    ctrl = ConstantTorque(robot, dyn.gravity(robot, Q0), q0=Q0)
    run = simulation.simulate(robot, ctrl, None, duration=0.05, progress=False)
    run.logs["w_norm"] = np.zeros(len(run.t))  # a per-step log, as the robust controller's
    run.save(d / "sim.npz")
    return {"clik": d / "clik.npz", "sim": d / "sim.npz", "dir": d}


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _save_raw(path: Path, arrays: dict[str, object], allow_pickle: bool = False) -> Path:
    """Write arrays with NumPy directly (no checks), as a foreign tool would."""
    with zipfile.ZipFile(path, "w") as zf:
        for k, v in arrays.items():
            with zf.open(f"{k}.npy", "w") as fh:
                np.lib.format.write_array(fh, np.asanyarray(v), allow_pickle=allow_pickle)
    return path


def _one_line_cli(argv: list[str], capfd) -> str:
    rc = main(argv)
    out, err = capfd.readouterr()
    assert rc == 2, f"exit status {rc}, stderr {err!r}"
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    return err


# --- item 8: the study file ----------------------------------------------------------------------


def _run(controller: str, gains: str = "", extra: str = "") -> str:
    """A study file's one [[runs]] entry named "r" (TOML)."""
    text = f'[[runs]]\nname = "r"\ncontroller = "{controller}"\n'
    text += f"gains = {{ {gains} }}\n" if gains else ""
    return text + (extra + "\n" if extra else "")


STUDY_CASES = [
    # (TOML text of the study file, key the message must name)
    (_run("robust", 'kp = "50"'), r"runs\[0\] \(r\).gains.kp"),
    (
        "[kinematics]\nellipsoid_th2_deg = [90.0, 0.0]",
        r"kinematics.ellipsoid_th2_deg\[1\] = 0 deg is a singular",
    ),
    ("[kinematics]\nellipsoid_th2_deg = [180.0]", r"kinematics.ellipsoid_th2_deg\[0\] = 180 deg"),
    (_run("robust", "kp = [50, 60]"), r"runs\[0\] \(r\): gain KP must be .* \(4,\)"),
    (_run("robust", "kp = { value = 50 }"), r"runs\[0\] \(r\).gains.kp"),
    (_run("robust", "kp = true"), r"runs\[0\] \(r\).gains.kp"),
    (_run("robust", 'eps = [0.005, "0.001"]'), r"runs\[0\] \(r\).gains.eps\[1\]"),
    (_run("robust", "eps = [0.005, [0.001]]"), r"runs\[0\] \(r\).gains.eps\[1\]"),
    (_run("robust", "eps = []"), r"runs\[0\] \(r\).gains.eps"),
    (_run("robust", "eps = [0.005, 0.001]"), r"runs\[0\] \(r\): .*eps"),
    (_run("robust", "rho = -1.0"), r"runs\[0\] \(r\): rho must be >= 0"),
    (_run("robust", "kq = 1.0"), r"runs\[0\] \(r\).gains: 'kq' is not a gain of 'robust'"),
    (_run("robust", "eps = 1e-9"), r"runs\[0\] \(r\): robust controller \(eps = 1e-09\)"),
    (_run("robust", "", "sweep = { q = [1.0] }"), r"runs\[0\] \(r\).sweep: 'q' is not a gain"),
    (_run("robust", "", "sweep = { p = [] }"), r"runs\[0\] \(r\).sweep.p must be a non-empty"),
    (_run("robust", "", "sweep = { p = [1.0, 1.0] }"), r"sweep.p repeats the value\(s\) \['1'\]"),
    (_run("robust", "", "sweep = { p = [1.0], eps = [0.1] }"), r"runs\[0\] \(r\).sweep must be"),
    (_run("robust", "", "sweep = { p = [5.0, 0.0] }"), r"runs\[0\] \(r\) with p = 0: gain P"),
    (_run("robust", "", "payload = -1.0"), r"runs\[0\] \(r\).payload"),
    (_run("robust", "", "payload = 1e7"), r"runs\[0\] \(r\).payload = 1e\+07 kg is above"),
    (_run("robust", "", "disturbance = [0.0, 1.0]"), r"disturbance has 2 values; the arm has 4"),
    (_run("robust", "", 'disturbance = "x"'), r"runs\[0\] \(r\).disturbance must be a list"),
    (_run("robust", "", 'reference = "euler"'), r"runs\[0\] \(r\).reference must be one of"),
    (_run("robust", "", 'plant = { hard_stops = "yes" }'), r"plant.hard_stops must be true or"),
    (_run("robust", "", "plant = { colour = 1 }"), r"plant: unknown key 'colour'; allowed: satu"),
    (_run("robust", "", "plant = 3"), r"runs\[0\] \(r\).plant must be a table"),
    (_run("robust", "", "sensors = { counts = 0 }"), r"\(r\).sensors: sensor option counts must"),
    (_run("robust", "", "sensors = { delay = 1.5 }"), r"\(r\).sensors.delay must be a whole"),
    (_run("robust", "", "sensors = { colour = 1 }"), r"sensors: unknown key 'colour'; allowed: co"),
    (_run("robust", "", "sensors = 2"), r"runs\[0\] \(r\).sensors must be a table"),
    ("sensors = 2", r"sensors must be a table"),
    ("[plant]\nhard_stops = 1", r"toml: plant.hard_stops must be true or false"),
    ("[sensors]\ncounts = 0", r"\.toml: sensors: sensor option counts must"),
    (_run("robust", "", "control_rate = 300.0"), r"control_rate = 300 Hz: the control period"),
    (_run("robust", "", "control_rate = -1.0"), r"\(r\).control_rate"),
    (_run("robust", "", "plant = { torque_rate_limit = -5.0 }"), r"plant: plant option torque_"),
    (
        _run("robust", "", "plant = { hard_stops = true, stop_frequency = 1e4 }"),
        r"runs\[0\] \(r\).plant: plant option stop_frequency = 10000 rad/s is too stiff",
    ),
    (_run("operational_space", "", 'reference = "inverse"'), r"tracks the path itself"),
    (_run("nope"), r"runs\[0\] \(r\).controller: unknown controller 'nope'; known: robust, "),
    (_run("nope.module:Class"), r"runs\[0\] \(r\).controller: .*cannot import 'nope.module'"),
    (_run("os:getcwd"), r"is not a subclass of scara.control.Controller"),
    (_run("scara.control:Controller"), r"is abstract"),
    (_run("robust", "", "colour = 1"), r"runs\[0\]: unknown key 'colour'; allowed: name, "),
    ('[[runs]]\nname = "r"', r"runs\[0\]: the key 'controller' is missing"),
    ('[[runs]]\ncontroller = "robust"', r"runs\[0\]: the key 'name' is missing"),
    ('[[runs]]\nname = "../x"\ncontroller = "robust"', r"runs\[0\].name '../x' is not usable"),
    ('[[runs]]\nname = 3\ncontroller = "robust"', r"runs\[0\].name must be a non-empty string"),
    (_run("robust") + "\n" + _run("adaptive"), r"runs\[1\]: the name 'r' is used twice"),
    ("runs = []", r"runs is empty"),
    ("runs = 3", r"runs must be a list of tables"),
    ("runs = [1, 2]", r"runs must be a list of tables"),
    ("urdf = 3", r"urdf must be a file path"),
    ("[control.robust]\nkp = 1.0", r"unknown key 'control.robust'.*in the \[\[runs\]\] entries"),
    ("[control]\nrobust = 3", "control.robust"),
    ('[control]\nreference = "euler"', "control.reference"),
    ("[control]\nreference = 2", "control.reference"),
    (_run("adaptive", "kd = 1979-05-27"), r"runs\[0\] \(r\).gains.kd"),
    (_run("adaptive", "gamma = 0.0"), r"runs\[0\] \(r\): gain K_pi\^-1 must be > 0"),
    (_run("operational_space", "ki = 1e9"), r"runs\[0\] \(r\): KI must be < KP KD"),
    (_run("operational_space", "kd = 1e6"), r"runs\[0\] \(r\): operational-space controller"),
    (_run("adaptive", "kd = 1e7"), r"runs\[0\] \(r\): adaptive controller: KD = 1e\+07"),
    (_run("computed_torque", "kd = 1e6"), r"runs\[0\] \(r\): computed-torque controller"),
    (_run("pd_gravity", "kd = 1e6"), r"runs\[0\] \(r\): PD with gravity compensation"),
    (_run("pd_gravity", "kp = -1.0, kd = 200.0"), r"runs\[0\] \(r\): gain KP must be > 0"),
    ("[clik.inverse]\nK = { a = 1 }", "clik.inverse.K"),
    ("[clik.inverse]\nK = 1e6", "clik.inverse.K"),
    ("[clik.inverse]\nK = " + "9" * 400, "clik.inverse.K"),
    ("[clik.second_order]\nKD = 1e5", "clik.second_order"),
    ("[clik.pseudoinverse]\nk0 = -1.0", "clik.pseudoinverse.k0"),
    ("[clik.pseudoinverse]\nk0 = 1e6", r"clik.pseudoinverse: k0 = 1e\+06 is too large"),
    ("[clik.pseudoinverse_joint_range]\nk_range = 1e9", r"clik.pseudoinverse_joint_range: k_r"),
    ("[clik]\ninverse = [1, 2]", "clik.inverse"),
    ("[clik.euler]\nK = 1.0", "clik.euler"),
    ("[kinematics]\nellipsoid_th2_deg = 90.0", "kinematics.ellipsoid_th2_deg"),
    ('[kinematics]\nellipsoid_th2_deg = [90.0, "x"]', r"kinematics.ellipsoid_th2_deg\[1\]"),
    ("[kinematics]\nellipsoid_th2_deg = [90.0, nan]", r"kinematics.ellipsoid_th2_deg\[1\]"),
    ("[study]\ndt = true", "study.dt"),
    ("[study]\ndt = nan", "study.dt"),
    ("[study]\ndt = inf", "study.dt"),
    ("[study]\ndt = -0.001", "study.dt"),
    ("[study]\ndt = 0", "study.dt"),
    ("[study]\ndt = 1e-12", "study.dt"),
    ("[study]\ndt = 100.0", "study.dt"),
    ('[study]\ndt = "1 ms"', "study.dt"),
    ("[study]\npayload = -3.0", "study.payload"),
    ("[study]\npayload = 1e7", "study.payload"),
    ("[study]\nname = 5", "study.name"),
    ("[study]\npath = 3", "study.path"),
    ('[study]\npath = "missing.toml"', "study.path"),
    ("[bogus]\nx = 1", "bogus"),
    ("study = 3", "study"),
    ("[control.robust.kp]\nx = [1, { y = 2 }]", "control.robust"),
    # a control period beyond any float, or of 1e303 plant steps
    (_run("computed_torque", "", "control_rate = 1e-310"), r"\(r\).control_rate = 1e-310 Hz: the "
     r"control period would be inf plant steps .* at most 1000"),
    (_run("computed_torque", "", "control_rate = 1e-300"), r"\(r\).control_rate = 1e-300 Hz"),
    # the ellipsoids' postures are postures of the arm
    ("[kinematics]\nellipsoid_th2_deg = [170.0]", r"ellipsoid_th2_deg\[0\] = 170 deg is outside "
     r"the range of 'joint2', \[-165, 165\] deg"),
    ("[kinematics]\nellipsoid_th2_deg = [45.0, 1e300]", r"ellipsoid_th2_deg\[1\] = 1e\+300 deg"),
    # values that would only show as a NaN torque blamed on the controller
    (_run("computed_torque", "", "disturbance = [1e300, 0, 0, 0]"),
     r"\(r\).disturbance\[0\] = 1e\+300 is beyond \+-1e\+09"),
    (_run("computed_torque", "", "sensors = { noise_std = 1e300 }"),
     r"\(r\).sensors: sensor option noise_std must be .* each in \[0, 1\]"),
    (_run("computed_torque", "", 'plant = { torque_rate_limit = [1.0, "a", 1.0, 1.0] }'),
     r"\(r\).plant.torque_rate_limit"),
]  # fmt: skip


@pytest.mark.parametrize("text, key", STUDY_CASES, ids=[k for _, k in STUDY_CASES])
def test_study_file_fault_names_the_key(seed_dir: Path, tmp_path: Path, text: str, key: str):
    bad = seed_dir / f"bad_{abs(hash(text))}.toml"
    bad.write_text(text + "\n")
    with pytest.raises(ScenarioError, match=key) as info:
        load_study(bad)
    assert str(bad) in str(info.value)
    assert "\n" not in str(info.value)


def test_controller_module_that_exits_as_it_loads_is_a_one_line_error(tmp_path, capfd) -> None:
    """A plug-in module calling exit() at import: a SystemExit is no Exception, and would have
    ended the command with its status and no message."""
    (tmp_path / "quits.py").write_text("raise SystemExit(7)\n")
    study = tmp_path / "study.toml"
    study.write_text(_run("quits:Controller"))
    with pytest.raises(ScenarioError, match=r"cannot import 'quits' .*SystemExit: 7"):
        load_study(study)
    err = _one_line_cli(["study", "--scenario", str(study), "--out", str(tmp_path / "o")], capfd)
    assert "SystemExit" in err


def test_unknown_key_lists_the_allowed_ones(seed_dir: Path) -> None:
    bad = seed_dir / "unknown.toml"
    bad.write_text("[control]\nkq = 1.0\n")
    with pytest.raises(ScenarioError, match=r"'control.kq'; allowed here: reference$"):
        load_study(bad)
    bad.write_text("[studdy]\nkq = 1.0\n")
    with pytest.raises(ScenarioError, match=r"allowed here: clik, control, kinematics, runs, "):
        load_study(bad)
    bad.write_text(_run("robust", "kq = 1.0"))
    with pytest.raises(ScenarioError, match=r"its gains: kp, kd, rho, eps, p, bandwidth_hz, damping$"):
        load_study(bad)


@pytest.mark.parametrize("duration", ["1e9", "1e5"])
def test_huge_duration_is_refused_up_front_with_estimate_and_limit(seed_dir, duration) -> None:
    path = seed_dir / f"path_{duration}.toml"
    path.write_text(SEED_PATH.read_text().replace("duration = 60.0", f"duration = {duration}"))
    study = seed_dir / f"study_{duration}.toml"
    study.write_text(f'[study]\npath = "{path.name}"\n')
    with pytest.raises(ResourceError, match=r"would need about .* of memory; the limit here is"):
        load_study(study)


def test_tiny_step_is_refused_by_the_memory_estimate(seed_dir: Path) -> None:
    study = seed_dir / "tiny_dt.toml"
    study.write_text("[study]\ndt = 2e-6\n")  # above MIN_DT: 3e7 samples per run
    with pytest.raises(ResourceError, match=r"3e\+07 samples per run"):
        load_study(study)


def test_memory_estimate_is_counted_per_sample_and_per_job() -> None:
    cfg = load_study()  # the seed: 60 s at 1 ms
    assert cfg.n_samples == 60001
    one, two = memory_estimate(cfg, 1), memory_estimate(cfg, 2)
    # at least the floats the study keeps: 4 CLIK results of 23 columns, 10 control runs of 29
    # (8 runs and the 2 extra runs of the P sweep)
    assert len(cfg.control_runs()) == 10
    assert one >= 8 * cfg.n_samples * (4 * 23 + 10 * 29)
    assert two > one
    assert one < 1e9  # the seed study itself fits anywhere


@pytest.mark.parametrize(
    "content, message",
    [
        (b"\xff\xfe[study]\n", "not a UTF-8 text file"),
        (b"", "the scenario file is empty"),
        (b"   \n\n", "the scenario file is empty"),
        (b"[study\ndt = 1", "not valid TOML"),
        (b"a = " + b"[" * 50000, "not valid TOML"),
        (b"x" * (5 * 2**20), "too large"),
    ],
    ids=["non-utf8", "empty", "blank", "bad-toml", "too-deep", "too-large"],
)
def test_unreadable_study_files_are_one_line_errors(tmp_path: Path, content: bytes, message: str):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(content)
    with pytest.raises(ScenarioError, match=message) as info:
        load_study(bad)
    assert "\n" not in str(info.value)


def test_directory_and_unreadable_file_are_one_line_errors(tmp_path: Path, monkeypatch) -> None:
    with pytest.raises(ScenarioError, match="is a directory"):
        load_study(tmp_path)
    path = tmp_path / "locked.toml"
    path.write_text("[study]\n")

    def denied(self: Path) -> bytes:
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_bytes", denied)
    with pytest.raises(ScenarioError, match="cannot read the scenario file: Permission denied"):
        load_study(path)


# --- item 8: the path scenario --------------------------------------------------------------------

ANGLES = ['"pi/0"', '".pi"', '"pi/"', '"2pi/0.0"', '"1e400pi"', '"nan"', "nan", "inf", "true"]
ANGLES += ['"\uff12pi"', '"\u0662"']  # digits of other scripts: fullwidth 2, Arabic-Indic 2


@pytest.mark.parametrize("angle", ANGLES)
def test_bad_angle_expression_is_a_one_line_scenario_error(tmp_path: Path, angle: str) -> None:
    text = SEED_PATH.read_text().replace(
        '[0.35, 0.20, 0.0, "pi/12"]', f"[0.35, 0.20, 0.0, {angle}]"
    )
    bad = tmp_path / "angle.toml"
    bad.write_text(text)
    with pytest.raises(ScenarioError, match=r"angle.toml: waypoint 2 phi") as info:
        load(bad)
    assert "\n" not in str(info.value)


def test_angle_expressions_that_are_numbers_still_read() -> None:
    from scara.trajectory import parse_angle

    assert parse_angle("0.5*pi", "t") == pytest.approx(math.pi / 2, abs=1e-15)
    assert parse_angle(" 3pi / 4 ", "t") == pytest.approx(3 * math.pi / 4, abs=1e-15)
    assert parse_angle("+.5pi", "t") == pytest.approx(math.pi / 2, abs=1e-15)
    assert parse_angle("-0.25", "t") == -0.25


PATH_CASES = [
    ('[0.35, 0.20, 0.0, "pi/12"]', '["0.35", 0.20, 0.0, "pi/12"]', r"waypoint 2\[0\]"),
    ('[0.35, 0.20, 0.0, "pi/12"]', "[0.35, 0.20, 0.0]", "waypoint 2: expected 4 numbers"),
    ('[0.35, 0.20, 0.0, "pi/12"]', "[0.35, 0.20, [0.0], 0.1]", r"waypoint 2\[2\]"),
    ("duration = 60.0", 'duration = "60"', "duration"),
    ("duration = 60.0", "duration = nan", "duration"),
    ("duration = 60.0", "duration = -60.0", "duration"),
    ('name = "seed"', "name = 5", "name"),
    ('timing = "per_segment"', 'timing = ["global"]', "timing"),
    ('elbow = "positive"', "elbow = { up = true }", "elbow"),
    ('{ type = "line", from = 1, to = 2 }', '{ type = ["line"], from = 1, to = 2 }', "segment 1"),
    ('{ type = "line", from = 1, to = 2 }', '{ type = "line", from = 1.0, to = 2 }', "segment 1"),
    ("center = [0.46, 0.175, 0.4]", "center = [1e200, 0.175, 0.4]", "segment 6"),
    ("normal = [0.0, 0.0, 1.0]", "normal = [0.0, 0.0, 0.0]", "segment 6"),
    ('direction = "ccw"', 'direction = ["ccw"]', "segment 6"),
    ("{ at = 4, dt = 0.3 }", '{ at = 4, dt = "0.3" }', "blend 1 dt"),
    ("{ at = 4, dt = 0.3 }", "{ at = true, dt = 0.3 }", "blend 1"),
    ("orientation_length = 0.1", "orientation_length = [0.1]", "orientation_length"),
    (
        '[0.35, 0.20, 0.0, "pi/12"]',
        "[0.35, 0.20, 0.0, 1e300]",
        r"waypoint 2 phi = 1e\+300 is beyond",
    ),
    ('[0.35, 0.20, 0.0, "pi/12"]', '[1e300, 0.20, 0.0, "pi/12"]', r"waypoint 2\[0\] = 1e\+300 is"),
]


@pytest.mark.parametrize("old, new, key", PATH_CASES, ids=[k for *_, k in PATH_CASES])
def test_path_scenario_fault_names_the_key(tmp_path: Path, old: str, new: str, key: str) -> None:
    text = SEED_PATH.read_text()
    assert old in text
    bad = tmp_path / "path.toml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(ScenarioError, match=key) as info:
        load(bad)
    assert "\n" not in str(info.value)


def test_feasibility_check_refuses_a_sampling_that_does_not_fit(robot) -> None:
    traj = build(
        {"duration": 1e9, "waypoints": [[0.5, 0.2, 0.1, 0.0], [0.6, 0.2, 0.1, 0.0]], "name": "long"}
    )
    with pytest.raises(ResourceError, match=r"feasibility check of long .*limit here is"):
        traj.check_feasible(robot)


# --- item 9: run files ----------------------------------------------------------------------------


def _data_mutated(runs, kind: str, tmp_path: Path, **changes) -> Path:
    a = _arrays(runs[kind])
    for k, v in changes.items():
        if v is None:
            a.pop(k)
        else:
            a[k] = v(a) if callable(v) else v
    return _save_raw(tmp_path / f"{kind}_data_mutated.npz", a)


def _load(kind: str, path: Path):
    return (clik.ClikResult if kind == "clik" else simulation.SimResult).load(path)


def _swap_first_times(a):
    t = a["t"].copy()
    t[[1, 2]] = t[[2, 1]]
    return t


def _with(key: str, index: tuple, value: float):
    def change(a):
        out = a[key].astype(float)  # a copy
        out[index] = value
        return out

    return change


ARRAY_CASES = [
    # (run kind, array, replacement (value or function of the arrays), message pattern)
    ("clik", "q", lambda a: a["q"][:-1], r"'q' must have shape \(51, 4\), got \(50, 4\)"),
    ("clik", "q", lambda a: a["q"][:, :3], r"'q' must have shape \(N, 4\), got \(51, 3\)"),
    ("clik", "q", lambda a: a["q"][..., None], r"'q' must have shape \(N, 4\), got \(51, 4, 1\)"),
    ("clik", "x", lambda a: a["x"][:, :3], r"'x' must have shape \(51, 4\)"),
    ("clik", "t", lambda a: a["t"][:, None], r"'t' must have shape \(N,\)"),
    ("clik", "t", _swap_first_times, r"'t' must be strictly increasing"),
    ("clik", "t", lambda a: np.zeros_like(a["t"]), r"'t' must be strictly increasing"),
    ("clik", "t", _with("t", (3,), np.nan), r"'t'\[3\] is nan"),
    ("clik", "q", _with("q", (5, 1), np.inf), r"'q'\[5, 1\] is inf"),
    ("clik", "dq", _with("dq", (0, 0), np.nan), r"'dq'\[0, 0\] is nan"),
    ("clik", "x_ref", _with("x_ref", (2, 3), -np.inf), r"'x_ref'\[2, 3\] is -inf"),
    ("clik", "manipulability", lambda a: -a["manipulability"], "'manipulability' holds -"),
    ("clik", "q", lambda a: a["q"].astype(complex), "'q' must hold real numbers"),
    ("clik", "q", lambda a: a["q"].astype(str), "'q' must hold real numbers"),
    ("clik", "q", lambda a: a["q"] > 0, "'q' must hold real numbers"),
    ("clik", "scheme", np.array("euler"), "'scheme' is 'euler'"),
    ("clik", "scheme", np.array([1.0, 2.0]), "'scheme'"),
    ("clik", "gains", np.array("{not json"), "'gains' is not valid JSON"),
    ("clik", "gains", np.array("[1, 2]"), "'gains' must hold a JSON object"),
    ("clik", "tracked", np.array([0, 1, 7]), "'tracked' holds 7, above its maximum 3"),
    ("clik", "tracked", np.array([1, 1]), "'tracked' repeats"),
    ("clik", "q", None, r"missing arrays \['q'\]"),
    ("sim", "tau", lambda a: a["tau"][:, :2], r"'tau' must have shape \(51, 4\)"),
    ("sim", "q_ref", _with("q_ref", (0, 0), np.inf), r"'q_ref'\[0, 0\] is inf"),
    ("sim", "effort_limit", lambda a: -a["effort_limit"], "'effort_limit' holds -"),
    ("sim", "joint_limit_steps", np.zeros(4), "'joint_limit_steps' must hold integers"),
    ("sim", "torque_limit_steps", np.array([0, -1, 0, 0]), "'torque_limit_steps' holds -1"),
    ("sim", "meta", np.array('{"name": 3}'), "'meta': 'name' must be a str"),
    ("sim", "meta", np.array("null"), "'meta' must hold a JSON object"),
    ("sim", "log_w_norm", lambda a: a["log_w_norm"][:-2], r"'log_w_norm' must have shape \(51,\)"),
    ("sim", "t", lambda a: a["t"] * 1e9, r"'t' spans .* would need about .* the limit here is"),
    # positions no joint reaches (the public functions refuse |q| > 1e6): meaningless poses
    ("sim", "q", lambda a: a["q"] * 1e300, r"'q' holds .*e\+29\d, beyond \+-1e\+06 \(rad or m\)"),
    ("sim", "q", lambda a: np.full(a["q"].shape, 2**63, np.uint64), r"'q' holds 9\.22337e\+18"),
    ("sim", "q_ref", lambda a: a["q"] + 2e6, r"'q_ref' holds .*, beyond \+-1e\+06"),
    ("clik", "x", lambda a: -1e7 * np.ones_like(a["x"]), r"'x' holds -1e\+07, beyond"),
    (
        "clik",
        "q_lower",
        lambda a: a["q_upper"] + 1.0,
        r"joint 1's lower limit .* is above its upper",
    ),
    ("clik", "t", lambda a: a["t"][:1], r"'t' must have shape \(N,\) with N >= 2"),  # one sample
]


@pytest.mark.parametrize(
    "kind, key, change, message",
    ARRAY_CASES,
    ids=[f"{k}-{a}-{i}" for i, (k, a, _, _) in enumerate(ARRAY_CASES)],
)
def test_run_file_fault_names_the_array(runs, tmp_path, kind, key, change, message) -> None:
    bad = _data_mutated(runs, kind, tmp_path, **{key: change})
    with pytest.raises(RunFileError, match=message) as info:
        _load(kind, bad)
    assert str(bad) in str(info.value) and "\n" not in str(info.value)


def test_sound_run_files_load_and_legitimate_variants_are_accepted(runs, tmp_path) -> None:
    back = clik.ClikResult.load(runs["clik"])
    assert back.q.shape == (51, 4) and back.scheme == "inverse"
    sim = simulation.SimResult.load(runs["sim"])
    assert np.isnan(sim.x_ref).all()  # a controller without a pose reference: NaN by design
    assert sim.logs["w_norm"].shape == (51,)
    # integer times are numbers: converted to float64 (documented in check_run_arrays)
    ints = _data_mutated(runs, "clik", tmp_path, t=lambda a: np.arange(len(a["t"])))
    assert clik.ClikResult.load(ints).t.dtype == np.float64
    # float32 arrays are converted too
    f32 = _data_mutated(runs, "clik", tmp_path, q=lambda a: a["q"].astype(np.float32))
    assert clik.ClikResult.load(f32).q.dtype == np.float64


def _truncated(src: Path, dst: Path) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[: len(data) // 2])
    return dst


def _corrupted(src: Path, dst: Path) -> Path:
    """Eight bytes overwritten 200 bytes into the (compressed) data of q."""
    with zipfile.ZipFile(src) as zf:
        at = zf.getinfo("q.npy").header_offset  # its local header
    data = bytearray(src.read_bytes())
    name_len = int.from_bytes(data[at + 26 : at + 28], "little")
    extra_len = int.from_bytes(data[at + 28 : at + 30], "little")
    i = at + 30 + name_len + extra_len + 200
    data[i : i + 8] = b"\x00\x01\x02\x03\x04\x05\x06\x07"
    dst.write_bytes(bytes(data))
    return dst


def _header_bomb(src: Path, dst: Path) -> Path:
    """A member whose .npy header declares 10^12 samples (8 TB) in a few bytes."""
    with zipfile.ZipFile(dst, "w") as zf:
        with zf.open("t.npy", "w") as fh:
            np.lib.format.write_array_header_1_0(
                fh, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
            )
            fh.write(b"\x00" * 64)
    return dst


def _size_bomb(src: Path, dst: Path) -> Path:
    """Members whose zip directory declares 4 GB each once expanded (a zip bomb's header)."""
    with zipfile.ZipFile(dst, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for k in ("t", "q", "dq", "ddq"):
            zf.writestr(f"{k}.npy", b"\x00" * 1000)
    data = bytearray(dst.read_bytes())
    at = 0
    while (at := data.find(b"PK\x01\x02", at)) >= 0:  # central directory: uncompressed size
        data[at + 24 : at + 28] = struct.pack("<I", 0xFFFFFFF0)
        at += 4
    dst.write_bytes(bytes(data))
    return dst


def _pickled(src: Path, dst: Path) -> Path:
    a = _arrays(src)
    a["q"] = np.array([{"evil": 1}, None], dtype=object)
    return _save_raw(dst, a, allow_pickle=True)


def _bare_pickle(src: Path, dst: Path) -> Path:
    dst.write_bytes(pickle.dumps(_arrays(src)))
    return dst


def _npy(src: Path, dst: Path) -> Path:
    with open(dst, "wb") as fh:
        np.save(fh, _arrays(src)["q"])
    return dst


def _foreign_member(src: Path, dst: Path) -> Path:
    shutil.copy(src, dst)
    with zipfile.ZipFile(dst, "a") as zf:
        zf.writestr("evil.txt", "hello")
    return dst


def _empty(src: Path, dst: Path) -> Path:
    dst.write_bytes(b"")
    return dst


FILE_CASES = [
    (_truncated, "not a .npz run file"),
    (_corrupted, "corrupt"),
    (_header_bomb, r"'t' declares shape \(1000000000000,\)"),
    (_size_bomb, "more than the memory limit .*zip bomb"),
    (_pickled, "'q' holds Python objects"),
    (_bare_pickle, "not a .npz run file"),
    (_npy, "not a .npz run file"),
    (_foreign_member, "member 'evil.txt' is not an array"),
    (_empty, "not a .npz run file"),
]


@pytest.mark.parametrize("make, message", FILE_CASES, ids=[m.__name__[1:] for m, _ in FILE_CASES])
@pytest.mark.parametrize("kind", ["clik", "sim"])
def test_broken_run_file_is_a_run_file_error(runs, tmp_path, make, message, kind) -> None:
    bad = make(runs[kind], tmp_path / "bad.npz")
    with pytest.raises(RunFileError, match=message) as info:
        _load(kind, bad)
    assert str(bad) in str(info.value) and "\n" not in str(info.value)


def test_missing_path_and_directory_are_run_file_errors(tmp_path: Path) -> None:
    with pytest.raises(RunFileError, match="file not found"):
        simulation.SimResult.load(tmp_path / "none.npz")
    with pytest.raises(RunFileError, match="is a directory"):
        clik.ClikResult.load(tmp_path)


def test_replay_frame_check_refuses_a_huge_span_before_any_frame() -> None:
    assert check_replay_frames(np.linspace(0.0, 2.0, 11)) == 51  # 2 s at 25 frames/s, + 1
    with pytest.raises(ResourceError, match=r"spans 1e\+09 s.*limit here is"):
        check_replay_frames(np.array([0.0, 1e9]), what="run.npz: array 't' spans")
    with pytest.raises(ResourceError, match="at speed 1e-06"):
        check_replay_frames(np.array([0.0, 1e4]), speed=1e-6)


def test_check_run_arrays_is_usable_on_arrays_in_memory() -> None:
    t = np.linspace(0, 1, 5)
    ok = check_run_arrays({"t": t, "q": np.zeros((5, 4))}, "mine")
    assert ok["q"].dtype == np.float64
    with pytest.raises(
        RunFileError, match=r"mine: array 'q' must have shape \(5, 4\), got \(4, 4\)"
    ):
        check_run_arrays({"t": t, "q": np.zeros((4, 4))}, "mine")


# --- item 11: strict JSON ------------------------------------------------------------------------


def _strict(text: str):
    def refuse(token: str):
        raise AssertionError(f"non-strict JSON constant {token}")

    return json.loads(text, parse_constant=refuse)


def test_write_json_turns_non_finite_values_into_null_with_a_reason(tmp_path: Path) -> None:
    summary = {
        "mean": float("nan"),
        "peak": np.float32("inf"),
        "peak_torque": [1.0, float("-inf"), 2.0, np.nan],
        "axes": np.array([[1.0, np.inf], [2.0, 3.0]]),
        "runs": [{"rms": np.float64("nan"), "ok": np.bool_(True), "n": np.int64(3)}],
        "fine": 0.5,
        "path": Path("/a/b"),
    }
    data = _strict(write_json(tmp_path / "s.json", summary).read_text())
    assert data["mean"] is None and data["mean_null_reason"] == "not finite (nan)"
    assert data["peak"] is None and data["peak_null_reason"] == "not finite (inf)"
    assert data["peak_torque"] == [1.0, None, 2.0, None]
    assert data["peak_torque_null_reason"] == "[1] not finite (-inf); [3] not finite (nan)"
    assert data["axes"] == [[1.0, None], [2.0, 3.0]]
    assert data["axes_null_reason"] == "[0][1] not finite (inf)"
    assert data["runs"][0] == {
        "rms": None,
        "rms_null_reason": "not finite (nan)",
        "ok": True,
        "n": 3,
    }
    assert data["fine"] == 0.5 and "fine_null_reason" not in data
    assert data["path"] == "/a/b"


def test_metrics_of_a_run_without_pose_reference_write_as_strict_json(runs, tmp_path) -> None:
    run = simulation.SimResult.load(runs["sim"])  # x_ref is NaN: errors have no finite value
    metrics = run.metrics()
    assert math.isnan(metrics["max_position_error_m"])
    data = _strict(write_json(tmp_path / "m.json", {"control": {"c": metrics}}).read_text())
    entry = data["control"]["c"]
    assert entry["max_position_error_m"] is None
    assert entry["max_position_error_m_null_reason"] == "not finite (nan)"
    assert "NaN" not in (tmp_path / "m.json").read_text()


def test_write_json_refuses_what_is_not_json_data(tmp_path: Path) -> None:
    with pytest.raises(ScaraError, match="object is not JSON data"):
        write_json(tmp_path / "x.json", {"a": [object()]})
    with pytest.raises(ScaraError, match="dtype <U1 is not JSON data"):
        json_safe({"a": np.array(["x"])})
    assert not (tmp_path / "x.json").exists()


# --- the CLI: exit status 2, one line, no traceback -----------------------------------------------

CLI_STUDY = [
    (_run("robust", 'kp = "50"'), r"runs\[0\] \(r\).gains.kp"),
    ("[study]\ndt = 1e-12", "study.dt"),
    ('[study]\npath = "huge.toml"', "would need about"),
    ('[study]\npath = "pi0.toml"', "divides by zero"),
    (b"\xff\xfe\x00", "not a UTF-8"),
    ("", "empty"),
]


@pytest.mark.parametrize("text, message", CLI_STUDY, ids=[m for _, m in CLI_STUDY])
def test_cli_study_with_a_bad_scenario_fails_before_any_work(
    seed_dir, tmp_path, capfd, text, message
):
    (seed_dir / "huge.toml").write_text(
        SEED_PATH.read_text().replace("duration = 60.0", "duration = 1e9")
    )
    (seed_dir / "pi0.toml").write_text(SEED_PATH.read_text().replace('"pi/12"', '"pi/0"'))
    bad = seed_dir / "cli_bad.toml"
    bad.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "out"
    err = _one_line_cli(["study", "--scenario", str(bad), "--out", str(out)], capfd)
    assert re.search(message, err), err
    assert "[1/" not in err  # refused before the first progress line
    assert not out.exists()


CLI_REPLAY = [_truncated, _header_bomb, _pickled, _empty]


@pytest.mark.parametrize("make", CLI_REPLAY, ids=[m.__name__[1:] for m in CLI_REPLAY])
def test_cli_replay_of_a_bad_run_file_is_one_line(runs, tmp_path, capfd, make) -> None:
    bad = make(runs["sim"], tmp_path / "bad.npz")
    html = tmp_path / "out.html"
    err = _one_line_cli(["replay", str(bad), "--html", str(html)], capfd)
    assert "bad.npz" in err and not html.exists()


@pytest.mark.parametrize(
    "key, change, message",
    [
        ("t", _swap_first_times, "strictly increasing"),
        ("t", lambda a: a["t"] * 1e9, "'t' spans"),
        ("q", lambda a: a["q"].astype(complex), "'q' must hold real numbers"),
    ],
    ids=["t-order", "t-span", "q-dtype"],
)
def test_cli_replay_of_a_run_with_bad_arrays_is_one_line(
    runs, tmp_path, capfd, key, change, message
):
    bad = _data_mutated(runs, "sim", tmp_path, **{key: change})
    err = _one_line_cli(["replay", str(bad), "--html", str(tmp_path / "o.html")], capfd)
    assert message in err


def test_cli_replay_on_another_arm_is_one_line_naming_the_run_and_the_urdf(
    runs, tmp_path, capfd
) -> None:
    """A run of the 4-joint arm on a 3-joint URDF: one line, before any server or warning
    (also with --host beyond loopback, whose warning would otherwise come first)."""
    three = edited_urdf(tmp_path, 'type="prismatic"', 'type="fixed"', name="three.urdf")
    text = three.read_text()
    start = text.index('<transmission name="transmission3"')
    three.write_text(text[:start] + text[text.index("</transmission>", start) + 15 :])
    for extra in (["--html", str(tmp_path / "o.html")], ["--host", "0.0.0.0"]):
        err = _one_line_cli(["replay", str(runs["sim"]), "--urdf", str(three), *extra], capfd)
        assert str(runs["sim"]) in err and str(three) in err and "has 3" in err, err
        assert not (tmp_path / "o.html").exists()


@pytest.mark.parametrize("kind", ["fifo", "folder"])
def test_cli_replay_never_replaces_a_special_file_or_folder(runs, tmp_path, capfd, kind) -> None:
    """An --html target that is a pipe (as /dev/null is a device) or a folder is refused and
    left as it was: an atomic rename would have put a regular file in its place."""
    target = tmp_path / "target"
    os.mkfifo(target) if kind == "fifo" else target.mkdir()
    err = _one_line_cli(["replay", str(runs["sim"]), "--html", str(target)], capfd)
    assert "target" in err and ("not a regular file" in err or "folder" in err), err
    assert stat.S_ISFIFO(os.lstat(target).st_mode) if kind == "fifo" else target.is_dir()


# --- run files: bounded strict JSON, non-finite logs, non-path arguments ------------------------

DEEP = "[" * 100_000 + "]" * 100_000

JSON_CASES = [
    # (run kind, JSON array, its text, message pattern)
    ("sim", "meta", DEEP, r"'meta': its JSON is nested 100000 levels deep"),
    ("sim", "meta", '{"a": ' * 50_000 + "1" + "}" * 50_000, r"'meta': its JSON is nested"),
    ("clik", "gains", '{"K": ' + DEEP + "}", r"'gains': its JSON is nested"),
    ("clik", "gains", '{"K": NaN}', r"'gains' holds NaN, which is not JSON"),
    ("clik", "gains", '{"K": [1.0, Infinity]}', r"'gains' holds Infinity"),
    ("sim", "meta", '{"name": "x", "gains": {"KP": -Infinity}}', r"'meta' holds -Infinity"),
    ("sim", "meta", '{"name": "[[[[", "gains": {', r"'meta' is not valid JSON"),
    ("sim", "meta", '{"n": ' + "9" * 5000 + "}", r"'meta' is not valid JSON"),
]


@pytest.mark.parametrize(
    "kind, key, text, message",
    JSON_CASES,
    ids=[f"{k}-{a}-{i}" for i, (k, a, _, _) in enumerate(JSON_CASES)],
)
def test_json_arrays_are_bounded_and_strict(runs, tmp_path, kind, key, text, message) -> None:
    bad = _data_mutated(runs, kind, tmp_path, **{key: np.array(text)})
    with pytest.raises(RunFileError, match=message) as info:
        _load(kind, bad)
    assert str(bad) in str(info.value) and "\n" not in str(info.value)


def test_strings_holding_brackets_do_not_count_as_nesting(runs, tmp_path) -> None:
    meta = json.dumps({"name": "[" * 1000 + '\\"{', "controller": "c", "gains": {}})
    ok = _data_mutated(runs, "sim", tmp_path, meta=np.array(meta))
    assert simulation.SimResult.load(ok).name.startswith("[[[")


def _nan(key: str, index: tuple | None = None):
    def change(a):
        out = a[key].astype(float)
        out[... if index is None else index] = np.nan
        return out

    return change


LOG_CASES = [
    # (array, change, message pattern): NaN where the package never writes one
    ("log_w_norm", _nan("log_w_norm"), r"'log_w_norm'\[0\] is nan; its values must be finite"),
    ("log_w_norm", _nan("log_w_norm", (7,)), r"'log_w_norm'\[7\] is nan"),
    ("log_pi_hat", lambda a: np.full((len(a["t"]), 48), np.nan), r"'log_pi_hat'\[0, 0\] is nan"),
    ("log_error_integral", lambda a: np.full((len(a["t"]), 4), np.nan), "'log_error_integral'"),
    ("log_custom", lambda a: np.full(len(a["t"]), np.nan), "'log_custom' is NaN throughout"),
    ("x", _nan("x", (3, 2)), r"'x'\[0, 0\]|'x'\[3, 2\] is nan"),
    (
        "q_ref",
        lambda a: np.where(np.arange(len(a["t"]))[:, None] == 0, 0.1, a["q_ref"]),
        r"'q_ref'\[1, 0\] is nan; its values must be finite \(or all NaN",
    ),  # fmt: skip
    (
        "x_ref",
        lambda a: np.where(np.arange(len(a["t"]))[:, None] == 5, np.inf, a["x_ref"]),
        r"'x_ref'\[5, 0\] is inf",
    ),  # fmt: skip
]


@pytest.mark.parametrize(
    "key, change, message", LOG_CASES, ids=[f"{k}-{i}" for i, (k, _, _) in enumerate(LOG_CASES)]
)
def test_nan_where_the_package_never_writes_one_is_refused(runs, tmp_path, key, change, message):
    bad = _data_mutated(runs, "sim", tmp_path, **{key: change})
    with pytest.raises(RunFileError, match=message) as info:
        simulation.SimResult.load(bad)
    assert str(bad) in str(info.value)
    with pytest.raises(RunFileError, match=re.escape(repr(key))):
        check_run_arrays(_arrays(bad), "run")  # the replay reads run files through it too


def test_nan_where_it_means_not_available_is_accepted(runs, tmp_path) -> None:
    n = len(_arrays(runs["sim"])["t"])
    partial = np.zeros(n)
    partial[3] = np.nan  # a user's controller log may mark a step as not available
    ok = _data_mutated(runs, "sim", tmp_path, log_custom=partial)
    back = simulation.SimResult.load(ok)
    assert np.isnan(back.x_ref).all() and np.isnan(back.q_ref).all()  # all NaN: by design
    assert np.isnan(back.logs["custom"][3])
    assert np.all(np.isfinite(clik.ClikResult.load(runs["clik"]).x_ref))


@pytest.mark.parametrize("arg", [3, None, ["a"], b"/tmp/x.npz", 2.5, "", "a\0b"], ids=repr)
@pytest.mark.parametrize("kind", ["clik", "sim"])
def test_load_of_a_non_path_is_a_run_file_error(kind, arg) -> None:
    with pytest.raises(RunFileError, match="the run file path") as info:
        _load(kind, arg)
    assert isinstance(info.value, InputError)  # a wrong argument, too
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("arg", [3, None, ["a"], b"x.npz", ""], ids=repr)
@pytest.mark.parametrize("kind", ["clik", "sim"])
def test_save_to_a_non_path_is_an_output_error(runs, kind, arg) -> None:
    res = _load(kind, runs[kind])
    with pytest.raises(OutputError, match="path") as info:
        res.save(arg)
    assert isinstance(info.value, InputError) and "\n" not in str(info.value)


@pytest.mark.parametrize("kind", ["clik", "sim"])
def test_save_to_a_folder_writes_nothing_anywhere(runs, tmp_path, kind) -> None:
    res = _load(kind, runs[kind])
    target = tmp_path / "folder"
    target.mkdir()
    before = sorted(tmp_path.rglob("*"))
    with pytest.raises(OutputError, match="folder"):
        res.save(target)  # its temporary file used to go into the folder's parent
    with pytest.raises(OutputError, match="ends with a separator"):
        res.save(f"{tmp_path / 'new'}/")  # would have written a file named 'new'
    assert sorted(tmp_path.rglob("*")) == before and target.is_dir()


# --- replay --html: never the run file itself, never a folder -------------------------------------


@pytest.mark.parametrize("how", ["same", "relative", "symlink", "hardlink"])
def test_cli_replay_refuses_to_overwrite_its_own_run_file(runs, tmp_path, capfd, monkeypatch, how):
    run = tmp_path / "s.npz"
    shutil.copy(runs["sim"], run)
    before = run.read_bytes()
    target = {"same": run, "relative": Path("s.npz")}.get(how, tmp_path / "alias.npz")
    if how == "symlink":
        target.symlink_to(run)
    elif how == "hardlink":
        os.link(run, target)
    monkeypatch.chdir(tmp_path)
    err = _one_line_cli(["replay", str(run), "--html", str(target)], capfd)
    assert "the run file being replayed" in err, err
    assert run.read_bytes() == before


@pytest.mark.parametrize("make_dir", [True, False], ids=["existing", "new"])
def test_cli_replay_refuses_an_html_path_ending_with_a_separator(runs, tmp_path, capfd, make_dir):
    d = tmp_path / "dir"
    if make_dir:
        d.mkdir()
    err = _one_line_cli(["replay", str(runs["sim"]), "--html", f"{d}/"], capfd)
    assert "dir" in err and ("separator" in err or "folder" in err), err
    assert d.is_dir() if make_dir else not d.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == (["dir"] if make_dir else [])


# --- the path and the gains checked against the arm before the first progress line ---------------

FAR = '[[0.30, 0.20, 0.0, "0"], [0.9, -0.20, 0.4, "pi"]]'
PATH_CASES = [
    # (path scenario, study additions, ScenarioError pattern)
    (f'name = "f"\nduration = 0.001\nwaypoints = {FAR}', "", r"study.dt = 0.001 s .*three samples"),
    (
        f'name = "f"\nduration = 0.05\nwaypoints = {FAR}',
        "",
        r"study.path: f: too fast at t = .*"
        r"joint 'joint\d' must move at least .* above its velocity limit",
    ),  # fmt: skip
    (
        'name = "j"\nduration = 0.5\nwaypoints = [[0.30, 0.20, 0.0, "0"], [0.30, 0.20, 0.0, "3*pi"]]',
        "",
        r"study.path: j: infeasible at t = .* joint 'joint4' would be",
    ),  # fmt: skip
    (
        'name = "c"\nduration = 2.0\nwaypoints = [[0.30, 0.20, 0.0, "0"], [0.0, 0.0, 0.0, "0"]]',
        "",
        r"study.path: c: (infeasible|.*outside)",
    ),  # fmt: skip
    (
        'name = "z"\nduration = 2.0\nwaypoints = [[0.30, 0.20, 0.0, "0"], [0.30, 0.20, -0.5, "0"]]',
        "",
        r"study.path: z: infeasible at t = .* joint 'joint3'",
    ),  # fmt: skip
    (SHORT_PATH, "[clik.transpose]\nK = 1e9", r"clik.transpose.K: gain K = 1e\+09 is beyond"),
    (SHORT_PATH, "[clik.transpose]\nK = 1e308", r"clik.transpose.K"),
    (SHORT_PATH, _run("adaptive", "lam = 1e6"), r"runs\[0\] \(r\): adaptive .*Lambda"),
    (SHORT_PATH, _run("adaptive", "lam = 1e308"), r"runs\[0\] \(r\): adaptive controller"),
    (SHORT_PATH, _run("adaptive", "lam = 1000.0"), r"runs\[0\] \(r\): adaptive controller"),
    # a control period longer than half the 0.5 s path: fewer than three control samples
    (SHORT_PATH, _run("computed_torque", "", "control_rate = 1.0"),
     r"runs \(r\).control_rate = 1 Hz: the control period \(1 s\) must be at most half"),
]  # fmt: skip


def _path_study(d: Path, path_text: str, extra: str) -> Path:
    (d / "p.toml").write_text(path_text + "\n")
    study = d / "study.toml"
    study.write_text(f'[study]\npath = "p.toml"\n{extra}\n')
    return study


@pytest.mark.parametrize(
    "path_text, extra, message", PATH_CASES, ids=[f"{i}" for i in range(len(PATH_CASES))]
)
def test_infeasible_path_and_unstable_gains_are_refused_by_load_study(
    tmp_path, path_text, extra, message
):
    study = _path_study(tmp_path, path_text, extra)
    with pytest.raises(ScenarioError, match=message) as info:
        load_study(study)
    assert str(study) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    "path_text, extra, message", PATH_CASES, ids=[f"{i}" for i in range(len(PATH_CASES))]
)
def test_cli_study_refuses_them_before_the_first_progress_line(
    tmp_path, capfd, path_text, extra, message
):
    study = _path_study(tmp_path, path_text, extra)
    out = tmp_path / "out"
    argv = ["study", "--scenario", str(study), "--out", str(out), "--no-figures", "--jobs", "2"]
    err = _one_line_cli(argv, capfd)  # without --quiet: progress lines would show
    assert re.search(message, err), err
    assert "[1/" not in err and not out.exists()


def _rest_reference() -> clik.ClikResult:
    """A two-sample joint reference at rest (t = 0, 1 ms)."""
    z, p = np.zeros((2, 4)), np.zeros((2, 4))
    return clik.ClikResult(scheme="second_order", t=np.array([0.0, 1e-3]), q=z, dq=z, ddq=z,
                           x=p, x_ref=p, manipulability=np.zeros(2),
                           manipulability_reduced=np.zeros(2))  # fmt: skip


def test_slotine_li_bound_matches_where_the_sampled_loop_diverges(tmp_path) -> None:
    """The estimate puts the edge at Lambda = 1000.6 for the seed arm at 1 ms (measured: a
    run at 1000 tracks, one at 1200 diverges); with the 1.25x margin 600 is the largest
    accepted. The seed's Lambda = 1 is far inside."""
    from scara.control.adaptive import check_slotine_li_gains

    b = AdaptiveController(scara.load_robot()).b_min
    check_slotine_li_gains(600.0, 1250.0, b, 1e-3)
    with pytest.raises(GainError, match="on axis 4"):
        check_slotine_li_gains(601.0, 1250.0, b, 1e-3)
    study = _path_study(tmp_path, SHORT_PATH, _run("adaptive", "lam = 500.0"))
    assert load_study(study).runs[0].gains["lam"] == 500.0
    with pytest.raises(GainError, match=r"adaptive controller \(effective gains.*on axis 4"):
        AdaptiveController(scara.load_robot(), lam=601.0).prepare(
            _rest_reference(), np.array([0, 1e-3])
        )


@pytest.mark.parametrize(
    "t, pattern",
    [
        ("x", "must be numbers"),
        (np.zeros((2, 2)), r"shape \(N,\)"),
        (True, "booleans"),
        ([0.1, np.nan], r"\[1\] is nan"),
        (None, "must be numbers"),
        ([0.1, "a"], "strings"),
        (complex(1, 1), "must be"),
    ],  # fmt: skip
    ids=["str", "2d", "bool", "nan", "none", "mixed", "complex"],
)
def test_trajectory_sample_refuses_bad_times(tmp_path, t, pattern) -> None:
    (tmp_path / "p.toml").write_text(SHORT_PATH)
    traj = load(tmp_path / "p.toml")
    with pytest.raises(InputError, match=pattern) as info:
        traj.sample(t)
    assert "t (the sample time" in str(info.value)
    assert traj.sample(np.float32(0.1)).x.shape == (4,)
    assert traj.sample(np.array(0.1)).x.shape == (4,)
    assert traj.sample([0.2, 0.1]).x.shape == (2, 4)


# =============================================================================================
# public API
# =============================================================================================

Q = np.array([0.3, 1.2, 0.7, 0.1])  # a regular configuration of the reference arm
Z = np.zeros(4)
pytestmark = pytest.mark.filterwarnings("ignore:Input .a. has an eigenvalue pair:RuntimeWarning")
BUILTINS = (ValueError, TypeError, IndexError, KeyError, AttributeError, np.linalg.LinAlgError)


@pytest.fixture(scope="module")
def arm() -> scara.Robot:
    return scara.load_robot()


@pytest.fixture(scope="module")
def line() -> Trajectory:
    return build({"duration": 0.3, "waypoints": [[0.45, 0.25, 0.2, 0.3], [0.45, 0.27, 0.2, 0.3]]})


@pytest.fixture(scope="module")
def ref(arm, line) -> clik.ClikResult:
    return clik.solve(arm, line, "second_order")


@pytest.fixture(scope="module")
def ur5() -> scara.Robot:
    return scara.load_robot(
        example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), ee_frame="tool0", strict=False
    )


def _expect(call: Callable[[], object], error: type[ScaraError], names: str) -> ScaraError:
    """Run ``call``; it must raise ``error`` (a ScaraError, no builtin) whose message names
    ``names``."""
    with pytest.raises(ScaraError) as info:
        call()
    exc = info.value
    assert isinstance(exc, error), f"{type(exc).__name__}: {exc}"
    assert not isinstance(exc, BUILTINS), f"{type(exc).__mro__} is a builtin error"
    assert re.search(names, str(exc)), f"message does not name {names!r}: {exc}"
    return exc


# (id, call(arm, line, ref), error, pattern the message must contain)
Case = tuple[str, Callable[..., object], type[ScaraError], str]

KINEMATICS: list[Case] = [
    ("pose q string", lambda a, t, r: kin.pose(a, "0 0 0.5 0"), InputError, r"\bq\b"),
    ("pose q None", lambda a, t, r: kin.pose(a, None), InputError, r"\bq\b"),
    ("pose q dict", lambda a, t, r: kin.pose(a, {"q": Q}), InputError, r"\bq\b"),
    ("pose q ragged", lambda a, t, r: kin.pose(a, [[0.1, 0.2], [0.3]]), InputError, r"\bq\b"),
    ("pose q booleans", lambda a, t, r: kin.pose(a, [True, False, True, True]), InputError, "q"),
    (
        "pose q numeric strings",
        lambda a, t, r: kin.pose(a, ["0", "1", "0.6", "0"]),
        InputError,
        "q",
    ),
    ("pose q complex", lambda a, t, r: kin.pose(a, Q + 1j), InputError, r"\bq\b"),
    ("pose q shape 3", lambda a, t, r: kin.pose(a, Q[:3]), InputError, r"q must have shape \(4,\)"),
    ("pose q column", lambda a, t, r: kin.pose(a, Q[:, None]), InputError, r"q .*\(4, 1\)"),
    ("pose robot swapped", lambda a, t, r: kin.pose(Q, a), InputError, "robot"),
    (
        "transform q inf",
        lambda a, t, r: kin.transform(a, [0, np.inf, 0.6, 0]),
        InputError,
        r"q\[1\]",
    ),
    (
        "jacobian q NaN",
        lambda a, t, r: kin.analytic_jacobian(a, [0, np.nan, 0.6, 0]),
        InputError,
        "q",
    ),
    ("jacobian dot dq", lambda a, t, r: kin.analytic_jacobian_dot(a, Q, "fast"), InputError, "dq"),
    (
        "ik pose shape",
        lambda a, t, r: kin.inverse_kinematics(a, [0.5, 0.2, 0.6]),
        InputError,
        r"\bx\b",
    ),
    (
        "ik pose NaN",
        lambda a, t, r: kin.inverse_kinematics(a, [0.5, np.nan, 0.6, 0]),
        InputError,
        "x",
    ),
    (
        "ik elbow",
        lambda a, t, r: kin.inverse_kinematics(a, [0.5, 0.2, 0.6, 0], 1),
        InputError,
        "elbow",
    ),
    (
        "ik many shape",
        lambda a, t, r: kin.inverse_kinematics_many(a, np.zeros((3, 3))),
        InputError,
        "X",
    ),
    ("wrap angle string", lambda a, t, r: kin.wrap_angle("pi"), InputError, "angle"),
    ("pose error shapes", lambda a, t, r: kin.pose_error(Z, Z[:3]), InputError, r"\bx\b"),
    ("unwrap phi 1-D", lambda a, t, r: kin.unwrap_phi(Z), InputError, r"\bx\b"),
    ("manipulability q", lambda a, t, r: kin.manipulability(a, [0, 0]), InputError, r"\bq\b"),
    ("is_singular tol", lambda a, t, r: kin.is_singular(a, Q, tol="1e-6"), InputError, "tol"),
    ("ellipse q NaN", lambda a, t, r: kin.velocity_ellipsoid(a, Q * np.nan), InputError, r"q\[0\]"),
    ("outline n", lambda a, t, r: kin.force_ellipsoid(a, Q).outline(n=2.5), InputError, r"\bn\b"),
    ("geometry not a robot", lambda a, t, r: kin.geometry("scara.urdf"), InputError, "robot"),
]

DYNAMICS: list[Case] = [
    ("mass matrix q short", lambda a, t, r: dyn.mass_matrix(a, Z[:3]), InputError, r"\bq\b"),
    ("mass matrix robot None", lambda a, t, r: dyn.mass_matrix(None, Q), InputError, "robot"),
    ("coriolis dq string", lambda a, t, r: dyn.coriolis_matrix(a, Q, "0"), InputError, r"\bdq\b"),
    ("gravity q list of None", lambda a, t, r: dyn.gravity(a, [None] * 4), InputError, r"\bq\b"),
    ("gravity q a Robot", lambda a, t, r: dyn.gravity(a, a), InputError, r"\bq\b"),
    ("friction dq NaN", lambda a, t, r: dyn.friction(a, [0, np.nan, 0, 0]), InputError, "dq"),
    ("friction batch width", lambda a, t, r: dyn.friction(a, np.zeros((5, 3))), InputError, "dq"),
    (
        "inverse dynamics ddq",
        lambda a, t, r: dyn.inverse_dynamics(a, Q, Z, Z[:2]),
        InputError,
        "ddq",
    ),
    (
        "forward dynamics tau dict",
        lambda a, t, r: dyn.forward_dynamics(a, Q, Z, {}),
        InputError,
        "tau",
    ),
    (
        "forward dynamics bool",
        lambda a, t, r: dyn.forward_dynamics(a, Q, Z, True),
        InputError,
        "tau",
    ),
    (
        "kinetic energy dq inf",
        lambda a, t, r: dyn.kinetic_energy(a, Q, [np.inf] * 4),
        InputError,
        "dq",
    ),
    ("potential energy q", lambda a, t, r: dyn.potential_energy(a, "up"), InputError, r"\bq\b"),
    ("regressor dq_r", lambda a, t, r: dyn.regressor(a, Q, Z, Z[:3], Z), InputError, "dq_r"),
    (
        "regressor out",
        lambda a, t, r: dyn.regressor(a, Q, Z, Z, Z, out=np.zeros(3)),
        InputError,
        "out",
    ),
    (
        "base parameters n",
        lambda a, t, r: dyn.base_parameters(a, n_samples=0),
        InputError,
        "n_samples",
    ),
    ("base parameters tol", lambda a, t, r: dyn.base_parameters(a, tol=np.nan), InputError, "tol"),
    ("perturbed relative", lambda a, t, r: dyn.perturbed(a, "0.1"), InputError, "relative"),
    ("perturbed range", lambda a, t, r: dyn.perturbed(a, 1.5), InputError, "relative"),
    ("parameters not a robot", lambda a, t, r: dyn.parameters([1.0]), InputError, "robot"),
]

GAINS: list[Case] = [
    ("robust kp string", lambda a, t, r: RobustController(a, kp="50"), GainError, "KP.*'kp'"),
    ("robust kd length", lambda a, t, r: RobustController(a, kd=[1, 2, 3]), GainError, "KD.*'kd'"),
    ("robust kp NaN", lambda a, t, r: RobustController(a, kp=np.nan), GainError, "KP"),
    ("robust kp negative", lambda a, t, r: RobustController(a, kp=-5.0), GainError, "KP"),
    ("robust rho string", lambda a, t, r: RobustController(a, rho="ten"), GainError, "rho"),
    ("robust rho negative", lambda a, t, r: RobustController(a, rho=-1.0), GainError, "rho"),
    ("robust eps None", lambda a, t, r: RobustController(a, eps=None), GainError, "eps"),
    ("robust p bool", lambda a, t, r: RobustController(a, p=True), GainError, r"\bP\b.*'p'"),
    (
        "robust gains underflow",
        lambda a, t, r: RobustController(a, kp=1e-300, kd=1e-300),
        GainError,
        "Lyapunov.*KP",
    ),
    (
        "robust rho overflow",
        lambda a, t, r: simulation.simulate(a, RobustController(a, rho=1e308), r),
        GainError,
        "robust controller",
    ),
    ("adaptive lam zero", lambda a, t, r: AdaptiveController(a, lam=0.0), GainError, "'lam'"),
    (
        "adaptive gamma list",
        lambda a, t, r: AdaptiveController(a, gamma=[1, 2]),
        GainError,
        "gamma",
    ),
    (
        "adaptive pi0 length",
        lambda a, t, r: AdaptiveController(a, pi0=np.ones(3)),
        GainError,
        "pi0",
    ),
    (
        "opspace ki dict",
        lambda a, t, r: OperationalSpaceController(a, ki={"x": 1}),
        GainError,
        "KI",
    ),
    ("opspace kd inf", lambda a, t, r: OperationalSpaceController(a, kd=np.inf), GainError, "KD"),
    (
        "opspace ki nested",
        lambda a, t, r: OperationalSpaceController(a, ki=[[1], [2, 3]]),
        GainError,
        "KI",
    ),
    ("controller model array", lambda a, t, r: RobustController(np.eye(4)), InputError, "model"),
    ("constant torque tau", lambda a, t, r: ConstantTorque(a, tau="zero"), InputError, "tau"),
    (
        "prepare grid string",
        lambda a, t, r: RobustController(a).prepare(r, "0 to 1 s"),
        InputError,
        "control grid",
    ),
    ("clik K string", lambda a, t, r: clik.solve(a, t, "inverse", K="100"), GainError, r"\bK\b"),
    (
        "clik K shape",
        lambda a, t, r: clik.solve(a, t, "inverse", K=np.ones(3)),
        GainError,
        r"\bK\b",
    ),
    (
        "clik KP negative",
        lambda a, t, r: clik.solve(a, t, "second_order", KP=-1.0),
        GainError,
        "KP",
    ),
    ("clik k0 string", lambda a, t, r: clik.solve(a, t, "pseudoinverse", k0="1"), GainError, "k0"),
    (
        "clik k0 huge",
        lambda a, t, r: clik.solve(a, t, "pseudoinverse", k0=1e300),
        GainError,
        r"k0 = 1e\+300 is too large for dt = 0.001 s: k0 dt = 1e\+297 must be at most 1",
    ),
    (
        "clik k_range huge",
        lambda a, t, r: clik.solve(a, t, "pseudoinverse", k_range=1e7),
        GainError,
        r"k_range = 1e\+07 is beyond the stability bound",
    ),
    (
        "clik damping NaN",
        lambda a, t, r: clik.solve(a, t, "inverse", damping=np.nan),
        GainError,
        "damping",
    ),
]


def _sim(**kw: object) -> Callable[..., object]:
    """A robust-controller run on the reference with one keyword changed."""
    return lambda a, t, r: simulation.simulate(a, RobustController(a), r, **kw)


def _solve(scheme: object = "inverse", **kw: object) -> Callable[..., object]:
    return lambda a, t, r: clik.solve(a, t, scheme, **kw)  # type: ignore[arg-type]


RUNS: list[Case] = [
    ("simulate dt zero", _sim(dt=0.0), InputError, r"\bdt\b"),
    ("simulate dt string", _sim(dt="1ms"), InputError, r"\bdt\b"),
    ("simulate dt inf", _sim(dt=np.inf), InputError, r"\bdt\b"),
    ("simulate duration NaN", _sim(duration=np.nan), InputError, "duration"),
    ("simulate duration < dt", _sim(duration=1e-5), InputError, "duration"),
    ("simulate substeps float", _sim(substeps=2.5), InputError, "substeps"),
    ("simulate substeps bool", _sim(substeps=True), InputError, "substeps"),
    ("simulate q0 shape", _sim(q0=Z[:3]), InputError, "q0"),
    ("simulate q0 huge", _sim(q0=[0, 1e7, 0, 0]), InputError, r"q0\[1\] = 1e\+07 is beyond"),
    ("simulate dq0 NaN", _sim(dq0=[0, np.nan, 0, 0]), InputError, "dq0"),
    ("simulate disturbance", _sim(disturbance="wind"), InputError, "disturbance"),
    ("simulate name", _sim(name=3), InputError, "name"),
    ("simulate progress", _sim(progress="yes"), InputError, "progress"),
    ("simulate substeps huge", _sim(substeps=10**9), InputError, "substeps"),
    ("simulate dt beyond duration", _sim(dt=10.0), InputError, "duration"),
    (
        "simulate reference NaN",
        lambda a, t, r: simulation.simulate(a, RobustController(a), replace(r, q=r.q * np.nan)),
        InputError,
        "reference q",
    ),
    (
        "simulate plant array",
        lambda a, t, r: simulation.simulate(Q, RobustController(a), r),
        InputError,
        "plant",
    ),
    (
        "simulate controller class",
        lambda a, t, r: simulation.simulate(a, RobustController, r),
        InputError,
        "controller",
    ),
    (
        "simulate reference type",
        lambda a, t, r: simulation.simulate(a, RobustController(a), t),
        InputError,
        "reference must be a ClikResult",
    ),
    (
        "simulate reference None",
        lambda a, t, r: simulation.simulate(a, OperationalSpaceController(a), None, duration=0.1),
        InputError,
        "Trajectory",
    ),
    (
        "simulate memory",
        lambda a, t, r: simulation.simulate(a, ConstantTorque(a, q0=Q), None, duration=1e9),
        ResourceError,
        "run 'constant_torque'.*memory",
    ),
    ("clik scheme", _solve("newton"), InputError, "scheme"),
    ("clik scheme list", _solve(["inverse"]), InputError, "scheme"),
    (
        "clik trajectory",
        lambda a, t, r: clik.solve(a, "seed_path.toml", "inverse"),  # type: ignore[arg-type]
        InputError,
        "trajectory",
    ),
    ("clik robot", lambda a, t, r: clik.solve(None, t, "inverse"), InputError, "robot"),
    ("clik dt negative", _solve(dt=-1e-3), InputError, r"\bdt\b"),
    ("clik duration string", _solve(duration="1"), InputError, "duration"),
    ("clik q0 shape", _solve(q0=[0, 1]), InputError, "q0"),
    ("clik sin_min", _solve(sin_min=2.0), InputError, "sin_min"),
    ("clik memory", _solve(dt=1e-12), ResourceError, "inverse CLIK.*memory"),
]


def _run_study(**kw: object) -> object:
    from scara.study import run_study

    return run_study(**kw)


class _BrokenPath:
    """An os.PathLike whose conversion fails."""

    def __fspath__(self) -> str:
        raise RuntimeError("no path here")


def _plant(**kw: object) -> Callable[..., object]:
    from scara.plant import PlantOptions

    return lambda a, t, r: simulation.simulate(
        a, ConstantTorque(a, q0=Q), None, duration=0.01, plant_options=PlantOptions(**kw)
    )


def _sensors(**kw: object) -> Callable[..., object]:
    from scara.sensors import SensorOptions

    return lambda a, t, r: simulation.simulate(
        a, ConstantTorque(a, q0=Q), None, duration=0.01, sensors=SensorOptions(**kw)
    )


ENTRY_POINTS: list[Case] = [  # paths, options and bounds of the other public entry points
    ("trajectory load int", lambda a, t, r: load(3), ScenarioError, "scenario path must be a path"),
    ("trajectory load None", lambda a, t, r: load(None), ScenarioError, "got NoneType"),
    ("load_study int", lambda a, t, r: load_study(3), ScenarioError, "study scenario path"),
    ("run_study out int", lambda a, t, r: _run_study(out=5), OutputError, r"\bout\b"),
    ("load_robot payload 10**400", lambda a, t, r: scara.load_robot(payload=10**400), InputError,
     r"payload must be at most 1e\+09 kg"),
    ("load_robot broken path", lambda a, t, r: scara.load_robot(_BrokenPath()), InputError,
     r"urdf: _BrokenPath is not a usable path: no path here"),
    ("smallest inertia n_samples 0", lambda a, t, r: dyn.smallest_diagonal_inertia(a, n_samples=0),
     InputError, r"n_samples must be an integer >= 1"),
    ("smallest inertia robot None", lambda a, t, r: dyn.smallest_diagonal_inertia(None),
     InputError, "robot must be a scara.Robot"),
    ("clik duration beyond the path", _solve(duration=1e3), InputError,
     r"duration = 1000 s is longer than the trajectory"),
    ("simulate disturbance 1e300", _sim(disturbance=[1e300, 0, 0, 0]), InputError,
     r"disturbance\[0\] = 1e\+300 is beyond \+-1e\+09"),
    ("plant rate limit string", _plant(torque_rate_limit="abc"), InputError,
     "plant option torque_rate_limit must be numbers"),
    ("plant rate limit complex", _plant(torque_rate_limit=5j), InputError,
     "plant option torque_rate_limit must be real numbers"),
    ("plant rate limit dict", _plant(torque_rate_limit={"a": 1}), InputError,
     "plant option torque_rate_limit"),
    ("sensor noise string", _sensors(noise_std="abc"), InputError,
     "sensor option noise_std must be numbers"),
    ("sensor noise mixed list", _sensors(noise_std=[1e-6, "a", 0, 0]), InputError,
     "sensor option noise_std must be real numbers"),
    ("sensor noise complex", _sensors(noise_std=1e-6j), InputError, "sensor option noise_std"),
    ("sensor noise 1e300", _sensors(noise_std=1e300), InputError,
     r"sensor option noise_std .* each in \[0, 1\]"),
]  # fmt: skip
API_CASES = KINEMATICS + DYNAMICS + GAINS + RUNS + ENTRY_POINTS


@pytest.mark.parametrize(
    "call, error, names", [c[1:] for c in API_CASES], ids=[c[0] for c in API_CASES]
)
def test_bad_argument_is_a_scara_error_naming_it(arm, line, ref, call, error, names) -> None:
    _expect(lambda: call(arm, line, ref), error, names)


class _Quits(ConstantTorque):
    """A user's controller that calls exit() in its law."""

    def torque(self, k, q, dq):
        raise SystemExit(3)


def test_a_users_controller_calling_exit_is_a_controller_error_naming_the_run(arm) -> None:
    from scara.errors import ControllerError

    _expect(lambda: simulation.simulate(arm, _Quits(arm, q0=Q), None, duration=0.01, name="mine"),
            ControllerError, r"run 'mine': the controller .*_Quits raised SystemExit at step 0")  # fmt: skip


def test_gravity_with_a_nan_configuration_raises(arm) -> None:
    _expect(lambda: dyn.gravity(arm, np.array([0.0, np.nan, 0.6, 0.0])), InputError, r"q\[1\]")


def test_forward_dynamics_with_an_infinite_torque_raises(arm) -> None:
    tau = np.array([0.0, 0.0, np.inf, 0.0])
    _expect(lambda: dyn.forward_dynamics(arm, Q, Z, tau), InputError, r"tau\[2\]")


def test_dynamics_refuse_finite_inputs_that_overflow_to_nan(arm) -> None:
    _expect(lambda: dyn.inverse_dynamics(arm, Q, np.full(4, 1e200), Z), InputError, "tau is not")


def test_batched_and_plain_inputs_still_work(arm) -> None:
    """The checks keep what the functions accept: (N, 4) where supported, ints, lists."""
    rng = np.random.default_rng(0)
    dQ = rng.normal(size=(5, 4))
    np.testing.assert_allclose(
        dyn.friction(arm, dQ), np.stack([dyn.friction(arm, v) for v in dQ]), rtol=1e-15
    )
    X = np.stack([kin.pose(arm, Q), kin.pose(arm, Q + 0.01)])
    np.testing.assert_allclose(
        kin.pose(arm, kin.inverse_kinematics_many(arm, X)[1]), X[1], atol=1e-12
    )
    assert kin.pose_error(X, X[::-1]).shape == (2, 4)
    assert kin.unwrap_phi(X).shape == (2, 4)
    np.testing.assert_allclose(kin.pose(arm, Q.tolist()), kin.pose(arm, Q), rtol=0, atol=0)
    np.testing.assert_array_equal(
        dyn.gravity(arm, [0, 1, 1, 0]), dyn.gravity(arm, [0.0, 1.0, 1.0, 0.0])
    )


def _variant(tmp_path: Path, name: str, pattern: str, replacement: str) -> scara.Robot:
    text, n = re.subn(pattern, replacement, DEFAULT_URDF.read_text(), count=1, flags=re.S)
    assert n == 1, pattern
    path = tmp_path / name
    path.write_text(text)
    return scara.load_robot(path)


class _NoPrepare(RobustController):
    """Fails the test if the run gets as far as preparing the controller."""

    def prepare(self, reference, t):  # type: ignore[override]
        raise AssertionError("the mismatch was not refused before the run")


def test_plant_with_other_joint_count_is_refused_at_start(arm, ur5, ref) -> None:
    exc = _expect(
        lambda: simulation.simulate(ur5, _NoPrepare(arm), ref, duration=0.1),
        InputError,
        "plant ur5_robot.urdf",
    )
    assert "scara.urdf (4 joints R R P R)" in str(exc) and "6 joints" in str(exc)


def test_plant_with_other_joint_kinds_is_refused_at_start(arm, ref, tmp_path) -> None:
    rrrr = _variant(
        tmp_path,
        "rrrr.urdf",
        r'<joint name="joint3" type="prismatic">',
        '<joint name="joint3" type="revolute">',
    )
    exc = _expect(
        lambda: simulation.simulate(rrrr, _NoPrepare(arm), ref, duration=0.1),
        InputError,
        "rrrr.urdf",
    )
    assert "R R R R" in str(exc) and "scara.urdf" in str(exc)


def test_pose_based_controller_refuses_a_plant_that_is_not_a_scara(arm, line, tmp_path) -> None:
    tilted = _variant(
        tmp_path, "tilted.urdf", r'(<joint name="joint2" type="revolute">.*?)<axis xyz="0 0 1"/>',
        r'\1<axis xyz="1 0 0"/>',
    )  # fmt: skip
    ctrl = OperationalSpaceController(arm)
    ctrl.prepare = _NoPrepare.prepare.__get__(ctrl)  # type: ignore[method-assign]
    exc = _expect(
        lambda: simulation.simulate(tilted, ctrl, line, duration=0.1), NotScaraError, "tilted.urdf"
    )
    assert "scara.urdf" in str(exc) and "joint2" in str(exc)


def test_divergence_names_the_run_the_time_and_the_joint(arm) -> None:
    push = ConstantTorque(arm, np.array([0, 0, 0, 20.0]) + dyn.gravity(arm, Q), q0=Q)
    _expect(
        lambda: simulation.simulate(arm, push, None, duration=5.0, name="wrist_push"),
        SimulationError,
        r"run 'wrist_push': t = \d+\.\d+ s: joint 'joint4' .* far beyond its limits",
    )


def test_bad_torque_from_a_controller_names_the_run(arm) -> None:
    class Talks(ConstantTorque):
        def torque(self, k, q, dq):
            return "zero" if k == 3 else self.tau

    _expect(
        lambda: simulation.simulate(arm, Talks(arm, q0=Q), None, duration=0.01, name="chatty"),
        SimulationError,
        "run 'chatty': constant_torque returned a torque of str",
    )


def test_singularity_inside_a_run_names_the_run(arm) -> None:
    """The operational-space law meets th2 -> 0 on a radial line out to full stretch."""
    radial = build({"duration": 1.0, "waypoints": [[0.95, 0.0, 0.2, 0.0], [1.0, 0.0, 0.2, 0.0]]})
    _expect(
        lambda: simulation.simulate(arm, OperationalSpaceController(arm), radial, name="reach"),
        SingularityError,
        r"run 'reach': operational-space controller: J_A singular at t = ",
    )


def test_clik_singularity_names_the_scheme(arm) -> None:
    radial = build({"duration": 2.0, "waypoints": [[0.8, 0.0, 0.2, 0.0], [1.0, 0.0, 0.2, 0.0]]})
    _expect(lambda: clik.solve(arm, radial, "inverse"), SingularityError, "inverse CLIK")


# --- huge but finite inputs, a model changed to hold NaN, masked and ragged arrays ------------

HUGE = np.full(4, 1e300)
BIG_Q = np.array([0.3, 1.2, 1e300, 0.1])  # the prismatic joint far beyond any stroke

# (id, call(arm), pattern the message must contain): each once gave a silent NaN or inf
OVERFLOW: list[tuple[str, Callable[..., object], str]] = [
    ("mass_matrix q", lambda a: dyn.mass_matrix(a, HUGE), r"q\[0\] = 1e\+300 is beyond"),
    ("mass_matrix d3", lambda a: dyn.mass_matrix(a, BIG_Q), r"q\[2\] = 1e\+300"),
    ("coriolis q", lambda a: dyn.coriolis_matrix(a, HUGE, Z), r"q\[0\] = 1e\+300"),
    ("gravity q", lambda a: dyn.gravity(a, HUGE), r"q\[0\]"),
    ("potential energy q", lambda a: dyn.potential_energy(a, BIG_Q), r"q\[2\]"),
    ("inverse dynamics q", lambda a: dyn.inverse_dynamics(a, HUGE, Z, Z), r"q\[0\]"),
    ("forward dynamics q", lambda a: dyn.forward_dynamics(a, HUGE, Z, Z), r"q\[0\]"),
    (
        "forward dynamics tau",
        lambda a: dyn.forward_dynamics(a, Q, Z, np.full(4, 1.7e308)),
        r"forward_dynamics: ddq is not finite at tau = \[1\.7e\+308",
    ),
    (
        "kinetic energy dq",
        lambda a: dyn.kinetic_energy(a, Q, np.full(4, 1e160)),
        r"kinetic_energy: .* at dq = \[1e\+160",
    ),
    ("regressor q", lambda a: dyn.regressor(a, HUGE, Z, Z, Z), r"q\[0\]"),
    ("regressor dq", lambda a: dyn.regressor(a, Q, HUGE, Z, Z), r"regressor: Y .* at dq = \["),
    ("regressor dq_r", lambda a: dyn.regressor(a, Q, Z, HUGE, Z), r"at dq_r = \[1e\+300"),
    (
        "regressor dq and dq_r",
        lambda a: dyn.regressor(a, Q, np.full(4, 1e160), np.full(4, 1e160), Z),
        r"at dq = \[.*\], dq_r = \[",
    ),
    (
        "base parameters reduce",
        lambda a: dyn.base_parameters(a, n_samples=5).reduce(np.full(48, 1.7e308)),
        r"at pi = ",
    ),
    ("transform q", lambda a: kin.transform(a, HUGE), r"q\[0\] = 1e\+300"),
    ("pose d3", lambda a: kin.pose(a, BIG_Q), r"q\[2\]"),
    ("jacobian q", lambda a: kin.analytic_jacobian(a, HUGE), r"q\[0\]"),
    ("jacobian dot q", lambda a: kin.analytic_jacobian_dot(a, HUGE, Z), r"q\[0\]"),
    ("jacobian determinant q", lambda a: kin.jacobian_determinant(a, HUGE), r"q\[0\]"),
    ("jacobian determinant d3", lambda a: kin.jacobian_determinant(a, BIG_Q), r"q\[2\]"),
    ("manipulability q", lambda a: kin.manipulability(a, HUGE), r"q\[0\]"),
    ("singularity distance q", lambda a: kin.singularity_distance(a, HUGE), r"q\[0\]"),
    ("velocity ellipsoid q", lambda a: kin.velocity_ellipsoid(a, HUGE), r"q\[0\]"),
    ("force ellipsoid q", lambda a: kin.force_ellipsoid(a, HUGE), r"q\[0\]"),
    (
        "outline scale",
        lambda a: kin.force_ellipsoid(a, Q).outline(scale=1e308),
        r"outline .* at scale = 1e\+308",
    ),
    ("wrap angle", lambda a: kin.wrap_angle(1e300), r"angle = 1e\+300 is beyond"),
    ("pose error", lambda a: kin.pose_error(np.full(4, 1.7e308), -np.full(4, 1.7e308)), "x_ref"),
    ("unwrap phi", lambda a: kin.unwrap_phi([[0, 0, 0, 1.7e308], [0, 0, 0, -1.7e308]]), r"x\["),
    ("ik x", lambda a: kin.inverse_kinematics(a, [1e300, 0, 0.6, 0]), r"\bx\[0\] = 1e\+300"),
    ("ik phi", lambda a: kin.inverse_kinematics(a, [0.5, 0.2, 0.6, 1e300]), r"\bx\[3\]"),
    ("ik many", lambda a: kin.inverse_kinematics_many(a, [[0.5, 0.2, 1e300, 0]]), r"\bX\[0, 2\]"),
    ("clik q0", lambda a: clik.reduced_manipulability_gradient(a, HUGE), r"q\[0\]"),
]


@pytest.mark.parametrize("call, names", [c[1:] for c in OVERFLOW], ids=[c[0] for c in OVERFLOW])
def test_huge_finite_inputs_are_an_input_error_naming_them(arm, call, names) -> None:
    exc = _expect(lambda: call(arm), InputError, names)
    assert "\n" not in str(exc) and "nan" not in str(exc).lower()


def test_positions_up_to_the_bound_still_work(arm) -> None:
    """The bound is 1e6 rad or m: an angle of many turns still gives finite results."""
    q = np.array([2e5, 1.2, 0.7, -9.9e5])
    assert np.isfinite(dyn.mass_matrix(arm, q)).all() and np.isfinite(kin.pose(arm, q)).all()
    assert kin.jacobian_determinant(arm, q) == pytest.approx(0.25 * np.sin(1.2), rel=1e-9)
    assert kin.wrap_angle(-1e6) == pytest.approx(kin.wrap_angle(-1e6 + 2 * np.pi), abs=1e-9)
    np.testing.assert_allclose(dyn.coriolis_matrix(arm, Q, np.full(4, 1e100)).shape, (4, 4))


def test_force_ellipsoid_at_a_singularity_names_th2_and_the_distance(arm) -> None:
    for th2, at in ((0.0, r"th2 = 0 rad"), (np.pi, r"th2 = 3\.14159 rad"), (1e-13, "th2 = 0 rad")):
        q = [0.3, th2, 0.8, 0.1]
        exc = _expect(lambda q=q: kin.force_ellipsoid(arm, q), SingularityError, "th2")
        assert re.search(rf"joint 'joint2'.* rad from the singularity {at}", str(exc)), exc
        assert "velocity_ellipsoid" in str(exc) and "\n" not in str(exc)
        v = kin.velocity_ellipsoid(arm, q)  # flat but finite
        assert np.isfinite(v.semi_axes).all() and v.semi_axes.min() < 1e-12


def test_force_ellipsoid_near_a_singularity_is_finite(arm) -> None:
    for th2_deg in (5.0, 1.0, 0.1):
        f = kin.force_ellipsoid(arm, [0.0, np.radians(th2_deg), 0.7, 0.0])
        assert np.isfinite(f.semi_axes).all() and f.semi_axes.max() > 10.0
        assert np.isfinite(f.outline(scale=0.35 / f.semi_axes.max())).all()


@pytest.mark.parametrize(
    "change, names",
    [
        (lambda r: setattr(r.model.inertias[1], "mass", float("nan")), "joint 'joint1' has mass"),
        (
            lambda r: setattr(r.model.inertias[2], "lever", np.array([0.0, np.nan, 0.0])),
            "joint 'joint2' has centre of mass",
        ),
        (lambda r: setattr(r.model, "armature", np.array([0, np.nan, 0, 0.0])), "armature"),
        (lambda r: r.viscous_friction.__setitem__(2, np.nan), "viscous friction"),
    ],
    ids=["mass", "lever", "armature", "friction"],
)
def test_a_model_changed_to_hold_nan_is_refused_by_name(change, names) -> None:
    bad = scara.load_robot()  # its own (Robot.copy shares the friction arrays)
    change(bad)
    for call in (
        lambda: dyn.parameters(bad),
        lambda: dyn.forward_dynamics(bad, Q, Q, Q),
        lambda: dyn.inverse_dynamics(bad, Q, Q, Q),
        lambda: dyn.base_parameters(bad, n_samples=3),
        lambda: dyn.perturbed(bad, 0.1),
    ):
        exc = _expect(call, InputError, names)
        assert "non-finite" in str(exc) and "scara.urdf" in str(exc)


def test_masked_entries_are_refused_and_unmasked_arrays_accepted(arm) -> None:
    masked = np.ma.masked_array(Q, mask=[0, 1, 0, 0])
    for call in (
        lambda: dyn.mass_matrix(arm, masked),
        lambda: dyn.gravity(arm, masked),
        lambda: kin.pose(arm, masked),
        lambda: kin.analytic_jacobian(arm, masked),
        lambda: dyn.friction(arm, masked),
        lambda: kin.wrap_angle(masked),
    ):
        _expect(call, InputError, r"masked array with 1 masked entry .*\[1\]")
    np.testing.assert_array_equal(kin.pose(arm, np.ma.masked_array(Q)), kin.pose(arm, Q))


def test_friction_takes_one_velocity_or_a_batch_and_refuses_ragged_lists(arm) -> None:
    assert dyn.friction(arm, np.zeros((1, 4))).shape == (1, 4)  # a batch of one, by design
    assert dyn.friction(arm, np.zeros((0, 4))).shape == (0, 4)
    _expect(lambda: dyn.friction(arm, [[1, 2], [3]]), InputError, r"\bdq\b.*ragged")
    _expect(lambda: dyn.friction(arm, np.zeros((2, 2, 4))), InputError, r"dq .*\(N, 4\)")
    _expect(lambda: dyn.friction(arm, 0.5), InputError, r"\bdq\b")


def test_an_array_like_whose_conversion_fails_is_an_input_error(arm) -> None:
    class Broken:
        def __array__(self, dtype=None, copy=None):
            raise RuntimeError("no numbers here")

    exc = _expect(lambda: dyn.gravity(arm, Broken()), InputError, r"^q: converting Broken")
    assert "RuntimeError: no numbers here" in str(exc)


def test_messages_with_arrays_are_one_line(arm) -> None:
    exc = _expect(lambda: kin.pose(arm, [np.eye(2), 1]), InputError, r"\bq\b")
    assert "\n" not in str(exc)
    exc = _expect(
        lambda: dyn.regressor(arm, Q, Z, np.full(4, 1e300), Z), InputError, r"dq_r = \[1e\+300, "
    )
    assert "\n" not in str(exc)


def test_an_integer_beyond_the_float_range_is_one_input_error() -> None:
    from scara.validate import as_scalar

    with pytest.raises(InputError, match="dt = int .* is too large"):
        as_scalar(10**400, "dt")
    with pytest.raises(ScenarioError, match="duration = .* is too large"):
        build({"duration": 10**400, "waypoints": [[0.3, 0.2, 0.0, 0.0], [0.35, 0.2, 0.0, 0.0]]})


# --- round 2 of the adversarial corpus ------------------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["info", "--payload", "\uff13"],  # a fullwidth 3, which float() reads
        ["info", "--payload", "1_0"],  # float() reads 10
        ["study", "--jobs", "\u0661"],  # an Arabic-Indic 1, which int() reads
        ["study", "--jobs", "1_0"],
        ["replay", "x.npz", "--speed", "\uff12"],
        ["identify", "--seed", "\uff11"],
        ["campaign", "c.toml", "--samples", "\uff11"],
    ],
)
def test_cli_numbers_are_ascii_digits_without_separators(argv, capfd) -> None:
    err = _one_line_cli(argv, capfd)
    assert "argument --" in err and "must be" in err, err


def test_a_byte_order_mark_is_read_and_a_nul_in_a_path_refused(tmp_path: Path) -> None:
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + b'[study]\nname = "bom"\n')
    assert load_study(bom).name == "bom"
    for text, key in (('[study]\npath = "a\\u0000b.toml"', "study.path"),
                      ('urdf = "a\\u0000b.urdf"', "urdf")):  # fmt: skip
        bad = tmp_path / "nul.toml"
        bad.write_text(text + "\n")
        with pytest.raises(ScenarioError, match=rf"{key} 'a\\x00b.* holds a NUL character"):
            load_study(bad)


@pytest.mark.parametrize("kw", [{"overwrite": "no"}, {"figures": "no"}, {"progress": 1},
                                {"urdf": 3}, {"scenario": 3.0}])  # fmt: skip
def test_run_study_refuses_flags_and_paths_of_other_types(tmp_path: Path, kw: dict) -> None:
    from scara.study import run_study

    name = next(iter(kw))
    _expect(lambda: run_study(out=tmp_path / "o", **kw), InputError, rf"\b{name} must be")
    assert not (tmp_path / "o").exists()


def test_a_marker_that_is_a_link_does_not_make_a_folder_a_result(tmp_path: Path) -> None:
    from scara import outdir

    real = tmp_path / "real"
    real.mkdir()
    (real / outdir.MARKER).write_text('{"tool": "scara", "kind": "study", "complete": true}')
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep me")
    (mine / outdir.MARKER).symlink_to(real / outdir.MARKER)
    assert outdir.read_marker(real) is not None and outdir.read_marker(mine) is None
    with pytest.raises(OutputError, match="not a result of scara"):
        outdir.check_target(mine, mine, overwrite=True)
    assert (mine / "thesis.tex").read_text() == "keep me"


def test_a_study_whose_scenario_is_inside_its_output_folder_is_refused(tmp_path, capfd) -> None:
    prev = tmp_path / "prev"
    prev.mkdir()
    scenario = prev / "s.toml"
    scenario.write_text('[study]\nname = "inside"\n')
    err = _one_line_cli(["study", "--scenario", str(scenario), "--out", str(prev), "--overwrite"],
                        capfd)  # fmt: skip
    assert "is inside the output folder" in err and scenario.exists()


def test_a_measurement_log_without_joints_and_a_regressor_workspace_subclass_are_named(arm):
    from scara.identification.measurement import MeasurementLog

    t = np.arange(200) * 1e-3
    _expect(lambda: MeasurementLog.from_arrays(t, np.zeros((200, 0)), np.zeros((200, 0))),
            InputError, r"the log's q must have 1 to 64 joints \(columns\), got 0")  # fmt: skip
    view = np.zeros((4, 48)).view(np.matrix)
    _expect(
        lambda: dyn.regressor(arm, Q, Z, Z, Z, out=view),
        InputError,
        r"out must be a float64 numpy.ndarray of shape \(4, 48\) \(not a subclass\), got matrix",
    )
