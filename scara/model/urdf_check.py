"""Checks on a URDF's XML before any parser builds a model from it.

Three parsers read a URDF in this package (lxml here and in yourdfpy, urdfdom inside
Pinocchio) and they do not agree on everything: urdfdom ignores a whole ``<inertial>`` whose
origin holds a ``nan``, a mass of ``1e-400`` or one written with spaces around it, where
Python reads a number; the two XML libraries expand entities differently. So the text is
checked first, with entity resolution and DTD loading off, and refused with a
:class:`~scara.errors.UrdfError` naming the element and the attribute:

- (in :func:`scara.urdf.parse_xml`) no DOCTYPE, hence no entities, at most
  :data:`MAX_FILE_BYTES`, a named ``<robot>`` root;
- at most :data:`MAX_LINKS` links, :data:`MAX_JOINTS` joints and a chain of at most
  :data:`MAX_DEPTH` joints (Pinocchio's recursive builder overflows the stack and crashes the
  process at a few thousand nested links);
- one tree: unique names, every joint's parent and child exist, one root, no cycle;
- every numeric attribute of the URDF elements (and every number anywhere else) is a plain
  finite decimal number, with the right count, not below the smallest normal double, and
  lengths, masses and inertias within :data:`MAX_MAGNITUDE`;
- joint semantics: a known type, a non-zero axis, for revolute and prismatic joints a
  ``<limit>`` with lower < upper and velocity and effort > 0 (see :func:`check_xml` for
  what ``strict=False`` lets through); damping and friction >= 0;
- every ``<inertial>`` has a ``<mass value>`` >= 0 and all six ``<inertia>`` components
  (positive definiteness is :func:`scara.urdf.check_inertials`), every ``<visual>`` and
  ``<collision>`` one shape with its required attributes;
- in strict mode, the child link of every movable joint has an ``<inertial>``: urdfdom
  takes a link without one as massless, so a forgotten block would silently take the link's
  mass out of the dynamics. Only a bare frame link (no ``<visual>``, no ``<collision>``)
  may leave its body's mass to the links fixed to it.

The motor data of the ``<transmission>`` blocks are read and bounded (:data:`MOTOR_BOUNDS`)
in :mod:`scara.robot`; every number the model ends up with is checked finite after the build
(:func:`scara.urdf_build.check_model_finite`).

What Pinocchio then builds is cross-checked against the file in :mod:`scara.urdf_build`.
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

from lxml import etree

from scara.core.errors import UrdfError

MAX_FILE_BYTES = 8 * 2**20  # the largest example-robot-data URDF (tiago_dual) is 0.2 MB
#: Size limits. The largest robots of example-robot-data have 130 links, 129 joints and a
#: chain of 21 joints (tiago_dual); Pinocchio's builder segfaults on an 8 MiB stack between
#: 3,000 and 10,000 nested links. The limits leave twice the largest real robot and a
#: fiftyfold margin under the crash; the dense n x n matrices this toolkit forms per time
#: step are of no use beyond that anyway.
MAX_LINKS = 256
MAX_JOINTS = 256
MAX_DEPTH = 64
#: Largest length [m], mass [kg], inertia [kg m^2], angle [rad] or joint damping and friction
#: accepted: beyond it, a value is a typo (or an attempt to overflow the merged inertias, or
#: an rpy whose sine and cosine are noise), not a robot.
MAX_MAGNITUDE = 1e9
#: Physical bounds of the motor data in an ``<actuator>`` (tag -> (lowest, highest)), chosen
#: wide enough for any real arm and narrow enough that the derived joint-side quantities,
#: the armature k_r^2 I_m <= 1e15 and the viscous friction k_r^2 f_m <= 1e18, are finite.
#:
#: - ``mechanicalReduction`` k_r [-, or rad/m for a screw], bounds on abs(k_r): gearboxes of
#:   arms run from about 1 (direct drive) to a few hundred (harmonic drives, 160 in
#:   example-robot-data) and worm or multi-stage drives stay below 1e4; a screw counts
#:   2 pi / lead rad/m, 1257 rad/m for a 5 mm lead and 52,143 for the PR2 gripper's, so the
#:   ceiling is 1e6 (a 6 um lead). The floor 1e-6 is far below the smallest ratio published
#:   in example-robot-data (0.068); below it a "gear" no longer moves the joint.
#: - ``rotorInertia`` I_m [kg m^2]: 1e-7 for a small servo, about 0.1 for a 30 kW motor;
#:   1e3 is the inertia of a one-tonne flywheel of 2.8 m diameter.
#: - ``viscousFriction`` f_m [N m s/rad], motor side: 1e-5 to 1e-1 for real motors; 1e6 leaves
#:   ten orders of margin.
MOTOR_BOUNDS: dict[str, tuple[float, float]] = {
    "mechanicalReduction": (1e-6, 1e6),
    "rotorInertia": (0.0, 1e3),
    "viscousFriction": (0.0, 1e6),
}

#: Geometric shapes and their required attributes.
SHAPES = {
    "box": ("size",),
    "cylinder": ("radius", "length"),
    "sphere": ("radius",),
    "mesh": ("filename",),
    "capsule": ("radius", "length"),
}
MOTOR_TAGS = ("mechanicalReduction", "rotorInertia", "viscousFriction")
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
#: Numeric attributes of the URDF elements: tag -> {attribute: number of values}.
NUMERIC: dict[str, dict[str, int]] = {
    "origin": {"xyz": 3, "rpy": 3},
    "mass": {"value": 1},
    "inertia": dict.fromkeys(_INERTIA, 1),
    "axis": {"xyz": 3},
    "limit": dict.fromkeys(("lower", "upper", "effort", "velocity"), 1),
    "dynamics": {"damping": 1, "friction": 1},
    "safety_controller": dict.fromkeys(
        ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"), 1
    ),
    "calibration": {"rising": 1, "falling": 1, "reference_position": 1},
    "mimic": {"multiplier": 1, "offset": 1},
    "box": {"size": 3},
    "cylinder": {"radius": 1, "length": 1},
    "capsule": {"radius": 1, "length": 1},
    "sphere": {"radius": 1},
    "mesh": {"scale": 0},  # one or three values
    "color": {"rgba": 4},
}
_BOUNDED = {("origin", "xyz"), ("origin", "rpy"), ("mass", "value"), ("box", "size")}
_BOUNDED |= {("cylinder", "radius"), ("dynamics", "damping"), ("dynamics", "friction")}
_BOUNDED |= {("cylinder", "length"), ("sphere", "radius"), ("capsule", "radius")}
_BOUNDED |= {("capsule", "length")} | {("inertia", a) for a in _INERTIA}
_BOUNDED |= {("limit", a) for a in ("lower", "upper", "effort", "velocity")}
_NONNEGATIVE = {("dynamics", "damping"), ("dynamics", "friction"), ("box", "size")}
_NONNEGATIVE |= {("cylinder", "radius"), ("cylinder", "length"), ("sphere", "radius")}
_NONNEGATIVE |= {("capsule", "radius"), ("capsule", "length")}
#: Attributes that hold names, never numbers (a link may be called "inf").
_IDENTIFIERS = {"name", "link", "joint", "filename", "type", "reference", "version", "xmlns"}
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)  # ASCII digits only
_NONFINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)


def check_xml(root: etree._Element, path: Path, strict: bool = True) -> None:
    """Every check of this module on a parsed ``<robot>`` (see the module docstring).

    With ``strict=False`` (robots from elsewhere), two habits of published URDFs pass: a
    revolute or prismatic ``<limit>`` without lower and upper (both 0: "not given"), and an
    effort or velocity of exactly 0 ("unknown"). Reversed, negative or non-finite limits
    are refused in both modes.
    """
    links, joints = root.findall("link"), root.findall("joint")
    if len(links) > MAX_LINKS or len(joints) > MAX_JOINTS:
        raise UrdfError(
            f"{len(links)} links and {len(joints)} joints; this toolkit accepts at most "
            f"{MAX_LINKS} links and {MAX_JOINTS} joints",
            path,
        )
    depth = _check_tree(links, joints, path)
    if depth > MAX_DEPTH:
        raise UrdfError(
            f"a chain of {depth} joints from the root link; this toolkit accepts chains of at "
            f"most {MAX_DEPTH} joints",
            path,
        )
    for el in root.iter():
        if isinstance(el.tag, str):
            _check_numbers(el, path)
    for link in links:
        _check_inertial(link, path)
        _check_geometry(link, path)
    joint_names = {j.get("name") for j in joints}
    for joint in joints:
        _check_joint(joint, path, strict, joint_names)
    if strict:
        _check_moving_bodies_have_mass(links, joints, path)


def where(el: etree._Element) -> str:
    """``joint 'j2' <limit>``: the top-level element by name, then the tags below it."""
    tags: list[str] = []
    while el.getparent() is not None and el.getparent().getparent() is not None:
        parent = el.getparent()
        same = [c for c in parent if c.tag == el.tag]
        tags.append(f"<{el.tag}>" + (f"[{same.index(el) + 1}]" if len(same) > 1 else ""))
        el = parent
    if el.getparent() is None:
        head = f"robot {el.get('name')!r}"
    elif el.get("name") is not None:
        head = f"{el.tag} {el.get('name')!r}"
    elif el.get("reference") is not None:  # <gazebo reference="link1">
        head = f"<{el.tag} reference={el.get('reference')!r}>"
    else:
        same = [c for c in el.getparent() if c.tag == el.tag]
        head = f"<{el.tag}> #{same.index(el) + 1}"
    return " ".join([head, "".join(reversed(tags))]).strip()


def one_line(text: str) -> str:
    """``text`` with every run of whitespace (newlines included) collapsed to one space."""
    return " ".join(text.split())


def numbers(el: etree._Element, attr: str, path: Path, count: int = 1) -> list[float]:
    """The values of a numeric attribute (``count`` of them, 0: one or three), checked."""
    text = el.get(attr)
    what = f"{where(el)} {attr}={text!r}"
    return parse_numbers(text or "", what, path, count, bounded=(el.tag, attr) in _BOUNDED)


def parse_numbers(
    text: str, what: str, path: Path, count: int = 1, bounded: bool = False
) -> list[float]:
    """Plain finite decimal numbers from ``text``; ``what`` names the element in errors."""
    tokens = [text] if count == 1 else text.split()
    if count == 1 and text != text.strip():
        raise UrdfError(f"{what}: spaces around a number (urdfdom ignores such a value)", path)
    expected = (1, 3) if count == 0 else (count,)
    if len(tokens) not in expected:
        n = " or ".join(map(str, expected))
        raise UrdfError(f"{what}: expected {n} numbers, found {len(tokens)}", path)
    values = []
    for tok in tokens:
        if _NONFINITE.fullmatch(tok):
            raise UrdfError(f"{what}: {tok} is not a finite number", path)
        if not _NUMBER.fullmatch(tok):
            raise UrdfError(f"{what}: {tok!r} is not a number", path)
        v = float(tok)
        if not math.isfinite(v):
            raise UrdfError(f"{what}: {tok} overflows a double (not a finite number)", path)
        mantissa = tok.lower().split("e")[0]
        if (v == 0.0 and mantissa.strip("+-0.")) or 0.0 < abs(v) < sys.float_info.min:
            raise UrdfError(
                f"{what}: {tok} is below the smallest normal double "
                f"({sys.float_info.min:.3g}); write 0 or a larger value",
                path,
            )
        if bounded and abs(v) > MAX_MAGNITUDE:
            raise UrdfError(
                f"{what}: {tok} is beyond the plausible range +-{MAX_MAGNITUDE:g} (SI units)",
                path,
            )
        values.append(v)
    return values


def _check_tree(links: list, joints: list, path: Path) -> int:
    """One tree of uniquely named links; returns the longest chain of joints."""
    names: set[str] = set()
    for i, link in enumerate(links, 1):
        name = link.get("name")
        if not name:
            raise UrdfError(f"<link> #{i} has no name attribute", path)
        if name in names:
            raise UrdfError(f"two links are named {name!r}", path)
        names.add(name)
    if not links:
        raise UrdfError("the robot has no <link>", path)
    parent_of: dict[str, str] = {}
    joint_names: set[str] = set()
    for i, joint in enumerate(joints, 1):
        jname = joint.get("name")
        if not jname:
            raise UrdfError(f"<joint> #{i} has no name attribute", path)
        if jname in joint_names:
            raise UrdfError(f"two joints are named {jname!r}", path)
        joint_names.add(jname)
        ends = []
        for tag in ("parent", "child"):
            el = joint.find(tag)
            ref = el.get("link") if el is not None else None
            if not ref:
                raise UrdfError(f"joint {jname!r} has no <{tag} link=...>", path)
            if ref not in names:
                raise UrdfError(f"joint {jname!r} <{tag}>: no link named {ref!r}", path)
            ends.append(ref)
        if ends[1] in parent_of:
            raise UrdfError(f"link {ends[1]!r} is the child of two joints", path)
        if ends[0] == ends[1]:
            raise UrdfError(f"joint {jname!r} joins link {ends[0]!r} to itself", path)
        parent_of[ends[1]] = ends[0]
    roots = sorted(names - set(parent_of))
    if len(roots) != 1:
        found = ", ".join(map(repr, roots[:5])) + (" ..." if len(roots) > 5 else "")
        raise UrdfError(
            f"expected one root link (a tree), found {len(roots)}: {found or 'none (a cycle)'}",
            path,
        )
    depth: dict[str, int] = {roots[0]: 0}
    for link in links:  # in document order, so that a cycle is reported the same each time
        name = link.get("name")
        chain: list[str] = []
        seen: set[str] = set()
        while name not in depth:
            if name in seen:
                loop = chain[chain.index(name) :] + [name]
                raise UrdfError(f"the joints form a cycle: links {' -> '.join(loop)}", path)
            chain.append(name)
            seen.add(name)
            name = parent_of[name]
        for k, link_name in enumerate(reversed(chain), 1):
            depth[link_name] = depth[name] + k
    return max(depth.values())


def _check_numbers(el: etree._Element, path: Path) -> None:
    top = el
    while top.getparent() is not None and top.getparent().getparent() is not None:
        top = top.getparent()
    typed = NUMERIC.get(el.tag, {}) if top.tag in ("link", "joint", "material") else {}
    for attr, value in el.attrib.items():
        if attr in typed:
            values = numbers(el, attr, path, typed[attr])
            if (el.tag, attr) in _NONNEGATIVE and min(values) < 0:
                raise UrdfError(f"{where(el)} {attr}={value!r}: must be >= 0", path)
        elif attr not in _IDENTIFIERS:
            _refuse_nonfinite(value, f"{where(el)} {attr}={value!r}", path)
    text = (el.text or "").strip()
    if text and el.tag not in MOTOR_TAGS:  # those are read (and checked) with the motor data
        _refuse_nonfinite(text, f"{where(el)} = {text!r}", path)


def _refuse_nonfinite(text: str, what: str, path: Path) -> None:
    """Outside the known attributes: refuse a list of numbers that holds a nan or an inf."""
    tokens = text.split()
    if not tokens or len(tokens) > 16:
        return
    if all(_NUMBER.fullmatch(t) or _NONFINITE.fullmatch(t) for t in tokens):
        for tok in tokens:
            if _NONFINITE.fullmatch(tok) or not math.isfinite(float(tok)):
                raise UrdfError(f"{what}: {tok} is not a finite number", path)


def _check_inertial(link: etree._Element, path: Path) -> None:
    found = link.findall("inertial")
    if not found:
        return
    name = link.get("name")
    if len(found) > 1:  # urdfdom keeps the first, yourdfpy the last: the two would disagree
        raise UrdfError(f"link {name!r} has {len(found)} <inertial> elements; a link has one", path)
    inertial = found[0]
    for tag in ("mass", "inertia", "origin"):
        if len(inertial.findall(tag)) > 1:
            raise UrdfError(f"{where(inertial)} has {len(inertial.findall(tag))} <{tag}>", path)
    mass, inertia = inertial.find("mass"), inertial.find("inertia")
    if mass is None or mass.get("value") is None:
        raise UrdfError(f"{where(inertial)} has no <mass value=...>", path)
    if inertia is None:
        raise UrdfError(f"{where(inertial)} has no <inertia>", path)
    missing = [a for a in _INERTIA if inertia.get(a) is None]
    if missing:
        raise UrdfError(f"{where(inertia)} lacks {', '.join(missing)}", path)
    if numbers(mass, "value", path)[0] < 0:
        raise UrdfError(f"link {name!r}: mass must be > 0 kg, got {mass.get('value')}", path)


def _check_moving_bodies_have_mass(links: list, joints: list, path: Path) -> None:
    """Strict mode: the child link of every movable joint has an ``<inertial>``.

    A link drawn with a ``<visual>`` or ``<collision>`` shape is a piece of the arm, so its
    ``<inertial>`` was forgotten or deleted (a 15 kg link became massless, while the motors
    fixed to it kept theirs). A bare frame link may leave the mass to the links hanging from
    it by fixed joints, which Pinocchio merges into its body, if one of them has an
    ``<inertial>``; otherwise the body is massless and refused too.
    """
    by_name = {link.get("name"): link for link in links}
    fixed_children: dict[str, list[str]] = {}
    for joint in joints:
        if joint.get("type") == "fixed":
            parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
            fixed_children.setdefault(parent, []).append(child)
    for joint in joints:
        if joint.get("type") == "fixed":
            continue
        child = joint.find("child").get("link")
        link = by_name[child]
        if link.find("inertial") is not None:
            continue
        drawn = [tag for tag in ("visual", "collision") if link.find(tag) is not None]
        if drawn:
            raise UrdfError(
                f"link {child!r} has a <{drawn[0]}> but no <inertial>: the body moved by joint "
                f"{joint.get('name')!r} would lose the link's mass (give the link an "
                "<inertial>, or load other robots with strict=False)",
                path,
            )
        body, todo = [], [child]
        while todo:  # the tree was checked: no cycle, every name exists
            name = todo.pop()
            body.append(name)
            todo.extend(fixed_children.get(name, []))
        if any(by_name[name].find("inertial") is not None for name in body):
            continue  # a mass of 0 in strict mode is refused by scara.urdf.check_inertials
        fixed = f", nor has any link fixed to it ({', '.join(map(repr, body[1:]))})"
        raise UrdfError(
            f"link {child!r} has no <inertial>{fixed if len(body) > 1 else ''}: the body "
            f"moved by joint {joint.get('name')!r} would be massless (give the link an "
            "<inertial>, or load other robots with strict=False)",
            path,
        )


def _check_geometry(link: etree._Element, path: Path) -> None:
    """Every ``<visual>`` and ``<collision>`` has one shape with its required attributes."""
    for el in [*link.findall("visual"), *link.findall("collision")]:
        geometry = el.find("geometry")
        shapes = [] if geometry is None else [c for c in geometry if c.tag in SHAPES]
        if len(shapes) != 1:
            raise UrdfError(
                f"{where(el)} needs a <geometry> with one of <{'>, <'.join(SHAPES)}>, found "
                f"{len(shapes)}",
                path,
            )
        missing = [a for a in SHAPES[shapes[0].tag] if shapes[0].get(a) is None]
        if missing:
            raise UrdfError(f"{where(shapes[0])} has no {', '.join(missing)} attribute", path)


#: Elements a joint has at most once: urdfdom reads the first, yourdfpy the last, so two
#: would make the model and the printed tables disagree.
JOINT_SINGLES = ("parent", "child", "origin", "axis", "limit", "dynamics", "mimic",
                 "calibration", "safety_controller")  # fmt: skip


def _check_joint(
    joint: etree._Element, path: Path, strict: bool, joint_names: set[str] | None = None
) -> None:
    name, kind = joint.get("name"), joint.get("type")
    if kind not in JOINT_TYPES:
        raise UrdfError(
            f"joint {name!r}: type {kind!r} is not one of {', '.join(JOINT_TYPES)}", path
        )
    for tag in JOINT_SINGLES:
        found = joint.findall(tag)
        if len(found) > 1:
            raise UrdfError(
                f"joint {name!r} has {len(found)} <{tag}> elements; a joint has at most one "
                "(the two parsers would each read another)",
                path,
            )
    mimic = joint.find("mimic")  # lenient: published arms hold such slips (alex's hands)
    if (
        strict
        and mimic is not None
        and joint_names is not None
        and mimic.get("joint") not in joint_names
    ):
        raise UrdfError(
            f"joint {name!r} <mimic joint={mimic.get('joint')!r}>: no joint of that name", path
        )
    axis = joint.find("axis")
    if axis is not None and kind != "fixed" and axis.get("xyz") is not None:
        xyz = numbers(axis, "xyz", path, 3)
        if math.hypot(*xyz) < 1e-9:
            raise UrdfError(f"{where(axis)} xyz={axis.get('xyz')!r}: zero-length axis", path)
    limit = joint.find("limit")
    if kind in ("revolute", "prismatic") and limit is None:
        raise UrdfError(f"joint {name!r} ({kind}) has no <limit>", path)
    if limit is None or kind == "fixed":
        return
    for attr in ("effort", "velocity"):
        if limit.get(attr) is None:
            raise UrdfError(f"{where(limit)} has no {attr} attribute", path)
        v = numbers(limit, attr, path)[0]
        if v < 0.0 or (v == 0.0 and strict):
            unit = {"effort": "N m or N", "velocity": "rad/s or m/s"}[attr]
            raise UrdfError(f"{where(limit)} {attr}={limit.get(attr)!r}: must be > 0 {unit}", path)
    if kind in ("revolute", "prismatic"):
        for attr in ("lower", "upper"):
            if strict and limit.get(attr) is None:
                raise UrdfError(
                    f"{where(limit)} has no {attr} attribute (urdfdom would take 0 without a word)",
                    path,
                )
        lower = numbers(limit, "lower", path)[0] if limit.get("lower") is not None else 0.0
        upper = numbers(limit, "upper", path)[0] if limit.get("upper") is not None else 0.0
        if lower > upper or (lower == upper and (strict or lower != 0.0)):
            raise UrdfError(f"{where(limit)}: lower {lower:g} >= upper {upper:g}", path)
