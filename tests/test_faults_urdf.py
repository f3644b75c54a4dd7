"""Fault injection on the URDF loader: every bad file is a UrdfError naming the element.

Each case mutates the reference URDF (one exact text replacement) and asserts the exception
type and that the message names the element (link or joint, tag) and the attribute. The
property test mutates numeric attributes at random: the loader either builds a model that
agrees with the file (checked here independently of the loader's own cross-check) or raises
UrdfError, never anything else.
"""

from __future__ import annotations

import os
import re
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import scara
from scara.cli import main
from scara.errors import InputError, MotorDataError, ScaraError, UrdfError
from scara.robot import DEFAULT_URDF
from scara.urdf import example_robot_urdf, parse_urdf
from scara.urdf_build import build_model, captured_output, cross_check
from scara.urdf_check import MAX_DEPTH, MAX_JOINTS, MAX_LINKS
from tests.utils import edited_urdf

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
CASES = NON_FINITE + NOT_A_NUMBER + PARSER_DISAGREEMENT + LIMITS + INERTIAL + XML_AND_TREE
CASES += ELSEWHERE


@pytest.mark.parametrize(
    ("old", "new", "error", "pattern"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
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
    _, old, new, _, pattern = next(c for c in CASES if c[0] == case)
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
    ],
)
def test_example_robots_still_load_leniently(relative: str, ee_frame: str, nq: int) -> None:
    """The checks let published arms through with ``strict=False`` and refuse them strictly."""
    path = example_robot_urdf(relative)
    robot = scara.load_robot(path, ee_frame=ee_frame, strict=False)
    assert robot.nq == nq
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
        ("nul\0byte.urdf", None, r"file not found"),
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


# --- property: random numeric mutations load a model that agrees with the file, or fail ---

ROOT = ET.fromstring(TEXT)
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
    for i, el in enumerate(ROOT.iter())
    for attr in NUMERIC.get(el.tag, ())
    if el.get(attr) is not None
    for k in range(len(el.get(attr, "").split()))
] + [
    (i, None, 0)
    for i, el in enumerate(ROOT.iter())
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
    el = list(ROOT.iter())[i]
    return float(el.text if attr is None else el.get(attr, "").split()[k])


@st.composite
def edit(draw: st.DrawFn) -> tuple[tuple[int, str | None, int], str]:
    """One site and its new value: a special one, any double, or the old one scaled."""
    site = draw(st.sampled_from(SITES))
    scaled = st.floats(min_value=0.5, max_value=2.0).map(lambda f: repr(f * _original(site)))
    return site, draw(st.one_of(VALUES, scaled, scaled))


def _mutated(edits: list[tuple[tuple[int, str | None, int], str]]) -> ET.Element:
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
    root = _mutated(edits)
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
