"""URDF files: parse and validate with yourdfpy, write variants, find example robots."""

from __future__ import annotations

import codecs
import importlib.metadata
import io
import logging
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from scara import data as shipped_data
from scara.core.errors import UrdfError
from scara.core.io import file_kind
from scara.model.urdf_check import MAX_FILE_BYTES, check_xml, one_line

INERTIA_TOL = 1e-12  # [kg m^2] slack on positive definiteness and the triangle inequality
#: Encodings a URDF may declare: its bytes are read as UTF-8 by every parser of the loader.
UTF8_NAMES = ("UTF-8", "UTF8", "ASCII", "US-ASCII")
#: Everything lxml raises on a document it cannot read: its own errors (XMLSyntaxError,
#: ParserError, ...), ValueError and LookupError for a declared encoding it cannot use,
#: UnicodeError for bytes that do not decode.
XML_ERRORS = (etree.Error, ValueError, LookupError, UnicodeError)
_DECLARATION = re.compile(rb"\A(?:\xef\xbb\xbf)?\s*<\?xml\b([^>]*)\?>")
_ENCODING = re.compile(rb"""\sencoding\s*=\s*(?:"([^"]*)"|'([^']*)')""")


@dataclass(frozen=True)
class CheckedUrdf:
    """A URDF file read once and checked, as each parser of the loader sees it.

    Attributes:
        path: the file.
        xml: its text (a UTF-8 byte-order mark removed), which Pinocchio builds from.
        root: lxml's ``<robot>`` element of the file's bytes, checked by
            :func:`scara.urdf_check.check_xml`.
        doc: yourdfpy's description of the same bytes.
        bom: whether the bytes start with a UTF-8 byte-order mark.
    """

    path: Path
    xml: str
    root: etree._Element
    doc: yourdfpy.Robot
    bom: bool

    def text_root(self) -> etree._Element:
        """lxml's document of :attr:`xml`, for the ``<transmission>`` blocks: :attr:`root`,
        parsed once, unless the file starts with a byte-order mark. Then the text without
        the mark is parsed (:func:`parse_xml`): libxml2 reads the marked bytes as UTF-8
        whatever the declaration says, the text as its declaration says, so a file that
        declares ASCII and holds other characters is refused as malformed XML."""
        if self.bom:
            return parse_xml(self.xml.encode("utf-8"), self.path)
        return self.root


def read_checked_urdf(path: Path, strict: bool = True) -> CheckedUrdf:
    """Read ``path`` once and check it (:class:`UrdfError` naming what is wrong).

    The checks of :mod:`scara.urdf_check` (size, DTD, tree, numbers, joint limits) run on
    the raw XML before yourdfpy reads it; yourdfpy parses the same bytes (not the file
    again), so every parser of the loader sees one text. ``strict`` as in
    :func:`scara.urdf_check.check_xml`.
    """
    data = read_urdf(path)
    try:
        xml = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise UrdfError(f"not UTF-8 text (invalid byte at offset {exc.start})", path) from None
    root = parse_xml(data, path)
    check_xml(root, path, strict)
    doc = _read_yourdfpy(data, path)
    return CheckedUrdf(path, xml, root, doc, bom=data.startswith(codecs.BOM_UTF8))


def parse_urdf(path: Path, strict: bool = True) -> tuple[str, yourdfpy.Robot]:
    """Read and check ``path``; return its XML text and the yourdfpy robot description
    (:func:`read_checked_urdf` without the lxml document)."""
    checked = read_checked_urdf(path, strict)
    return checked.xml, checked.doc


def read_urdf(path: Path) -> bytes:
    """The bytes of ``path``, refused (:class:`UrdfError`) if missing, a folder or too big."""
    try:
        kind = file_kind(path)
        if kind == "missing":
            raise UrdfError("file not found", path)
        if kind == "folder":
            raise UrdfError("is a folder, not a URDF file", path)
        if kind != "file":
            raise UrdfError(f"is {kind}, not a URDF file", path)
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise UrdfError(
                f"file of {size / 2**20:.1f} MiB; this toolkit reads URDFs of at most "
                f"{MAX_FILE_BYTES / 2**20:.0f} MiB",
                path,
            )
        return path.read_bytes()
    except (OSError, ValueError) as exc:  # permissions, a NUL in the name, a name too long
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise UrdfError(f"cannot read the file: {one_line(reason)}", path) from None


def parse_xml(data: bytes, path: Path) -> etree._Element:
    """The XML root of ``data``, parsed without DTD, entities or network, checked for size.

    Every parser of the loader reads the bytes as UTF-8, so a declaration of any other
    encoding is refused, read from the text itself: with a UTF-8 byte-order mark, libxml2
    ignores the declared ``encoding="utf-16"`` and reports UTF-8, while a second parse of
    the text without the mark fails. Any error of lxml is a one-line :class:`UrdfError`.
    """
    if len(data) > MAX_FILE_BYTES:
        raise UrdfError(
            f"file of {len(data) / 2**20:.1f} MiB; this toolkit reads URDFs of at most "
            f"{MAX_FILE_BYTES / 2**20:.0f} MiB",
            path,
        )
    parser = etree.XMLParser(
        resolve_entities=False, load_dtd=False, no_network=True, huge_tree=False
    )
    declared = declared_encoding(data)
    if declared is not None and declared.upper() not in UTF8_NAMES:
        raise UrdfError(f"the XML declares encoding {declared[:40]!r}; URDFs must be UTF-8", path)
    try:
        root = etree.fromstring(data, parser)
    except XML_ERRORS as exc:
        reason = one_line(str(exc)) or type(exc).__name__
        raise UrdfError(f"malformed XML: {reason}", path) from None
    if root is None or not isinstance(root.tag, str):
        raise UrdfError("malformed XML: no root element", path)
    docinfo = root.getroottree().docinfo
    if docinfo.doctype or docinfo.internalDTD is not None or docinfo.system_url:
        raise UrdfError(
            "the document has a DOCTYPE declaration (a DTD, perhaps with entities); URDFs "
            "with DTDs or entities are refused (the parsers in the loader expand them "
            "differently)",
            path,
        )
    if root.tag != "robot":
        raise UrdfError(f"not a URDF: the root element is <{root.tag}>, expected <robot>", path)
    if not root.get("name"):
        raise UrdfError("<robot> has no name attribute", path)
    return root


def declared_encoding(data: bytes) -> str | None:
    """The ``encoding`` of the XML declaration at the start of ``data``, or None if none."""
    declaration = _DECLARATION.match(data[:1024])
    if declaration is None:
        return None
    encoding = _ENCODING.search(declaration.group(1))
    if encoding is None:
        return None
    value = encoding.group(1) if encoding.group(1) is not None else encoding.group(2)
    return value.decode("ascii", "replace")


def _read_yourdfpy(data: bytes, path: Path) -> yourdfpy.Robot:
    """yourdfpy's description of ``data``; its log messages are kept out of stderr."""
    logger = logging.getLogger("yourdfpy")
    records: list[str] = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = lambda record: records.append(one_line(record.getMessage()))  # type: ignore[method-assign]
    saved = logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        urdf = yourdfpy.URDF.load(
            io.BytesIO(data),
            build_scene_graph=False,
            load_meshes=False,
            build_collision_scene_graph=False,
        )
    except Exception as exc:  # yourdfpy raises many kinds; report them as ours
        said = f" ({'; '.join(records)[:200]})" if records else ""
        raise UrdfError(
            f"invalid URDF: {type(exc).__name__}: {one_line(str(exc))}{said}", path
        ) from None
    finally:
        logger.removeHandler(handler)
        logger.propagate = saved
    return urdf.robot


def check_inertials(doc: yourdfpy.Robot, path: Path, allow_massless: bool = False) -> None:
    """Every ``<inertial>`` has a positive mass and a physical inertia tensor.

    A physical tensor is symmetric positive definite and its principal moments satisfy the
    triangle inequality I_a + I_b >= I_c (with :data:`INERTIA_TOL` slack). With
    ``allow_massless``, a frame link with mass 0 and a zero tensor is accepted.
    """
    for link in doc.links:
        inertial = link.inertial
        if inertial is None:
            continue
        mass = inertial.mass
        inertia = np.asarray(inertial.inertia, dtype=float)
        if allow_massless and mass == 0.0 and not np.any(inertia):
            continue
        if mass is None or not np.isfinite(mass) or mass <= 0.0:
            raise UrdfError(f"link {link.name!r}: mass must be > 0 kg, got {mass}", path)
        if not np.all(np.isfinite(inertia)):
            raise UrdfError(f"link {link.name!r}: inertia has non-finite entries", path)
        moments = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
        if moments[0] <= 0.0:
            raise UrdfError(
                f"link {link.name!r}: inertia is not positive definite "
                f"(principal moments {np.round(moments, 9).tolist()} kg m^2)",
                path,
            )
        if moments[0] + moments[1] < moments[2] - INERTIA_TOL:
            raise UrdfError(
                f"link {link.name!r}: principal moments {np.round(moments, 9).tolist()} kg m^2 "
                "violate the triangle inequality I1 + I2 >= I3",
                path,
            )


def example_robot_urdf(relative: str) -> Path:
    """Path of a URDF in example-robot-data, e.g. ``"ur_description/urdf/ur5_robot.urdf"``."""
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        raise UrdfError(
            "example-robot-data is not installed (pip install example-robot-data)"
        ) from None
    suffix = "robots/" + relative.strip("/")
    for f in files:
        if str(f).endswith(suffix):
            return Path(str(f.locate())).resolve()
    raise UrdfError(f"example-robot-data has no {relative!r}")


def write_variant(
    out: str | Path,
    urdf: str | Path | None = None,
    *,
    a1: float | None = None,
    a2: float | None = None,
    d0: float | None = None,
    masses: Mapping[str, float] | None = None,
    motors: Mapping[str, Mapping[str, float]] | None = None,
    coulomb: Mapping[str, float] | None = None,
) -> Path:
    """Write a copy of a SCARA URDF with changed link lengths, masses or motor data.

    Args:
        out: file to write.
        urdf: source URDF (default: the reference SCARA).
        a1, a2: new lengths of links 1 and 2 [m] (the joint origins that carry them and the
            link's centre of mass, visual box and cuboid inertia follow).
        d0: new height of the base column [m].
        masses: link name -> new mass [kg]; the inertia tensor scales with the mass.
        motors: joint name -> {"mechanicalReduction"|"rotorInertia"|"viscousFriction": value}.
        coulomb: joint name -> Coulomb friction [N m or N], written as the joint's
            ``<dynamics friction>`` (the plant's alone: scara.control.Controller.friction_model).

    The source is read and checked once (:func:`read_checked_urdf`). The geometry is edited
    through yourdfpy; the transmissions, which yourdfpy does not keep, are taken from the
    checked lxml document and edited there.
    """
    src = Path(urdf) if urdf is not None else shipped_data.path(shipped_data.URDF)
    source = read_checked_urdf(src)
    u = _editable(source)
    _set_lengths(u.robot, src, a1, a2, d0)
    _set_masses(u.robot, masses or {}, src)
    for name in motors or {}:
        if name not in u.joint_map:
            raise UrdfError(f"no joint {name!r} for motor data", src)
    _set_coulomb(u.robot, coulomb or {}, src)
    tree = u.write_xml()
    root = tree.getroot() if hasattr(tree, "getroot") else tree
    _append_transmissions(root, source, motors or {})
    return _write_tidy(root, Path(out))


def _editable(source: CheckedUrdf) -> yourdfpy.URDF:
    """yourdfpy's URDF over the checked description (the file is not read again), its mesh
    file names resolved from the file's folder, as ``yourdfpy.URDF.load(path)`` does."""
    return yourdfpy.URDF(
        robot=source.doc,
        build_scene_graph=False,
        load_meshes=False,
        mesh_dir=os.path.dirname(str(source.path)),
    )


def _set_lengths(
    robot: yourdfpy.Robot, src: Path, a1: float | None, a2: float | None, d0: float | None
) -> None:
    """The base column's height ``d0`` and the lengths ``a1``, ``a2`` of links 1 and 2 [m]."""
    links = {ln.name: ln for ln in robot.links}
    if d0 is not None:
        _first_joint(robot).origin[2, 3] = d0
        base = links[_first_joint(robot).parent]
        for v in base.visuals:
            if v.geometry.cylinder is not None:
                v.geometry.cylinder.length = d0 - 0.1
                v.origin[2, 3] = (d0 - 0.1) / 2
    by_parent: dict[str, list] = {}
    for j in robot.joints:
        by_parent.setdefault(j.parent, []).append(j)
    for length, link_name in ((a1, "link1"), (a2, "link2")):
        if length is None:
            continue
        if length <= 0:
            raise UrdfError(f"link length must be > 0 m, got {length}", src)
        link = links[link_name]
        for j in by_parent.get(link_name, []):
            j.origin[0, 3] = length
        _resize_link(link, length)


def _set_masses(robot: yourdfpy.Robot, masses: Mapping[str, float], src: Path) -> None:
    """Link name -> new mass [kg]; the inertia tensor scales with the mass."""
    links = {ln.name: ln for ln in robot.links}
    for name, mass in masses.items():
        if name not in links or links[name].inertial is None:
            raise UrdfError(f"no link {name!r} with an <inertial> block", src)
        inertial = links[name].inertial
        inertial.inertia = np.asarray(inertial.inertia) * (mass / inertial.mass)
        inertial.mass = mass


def _set_coulomb(robot: yourdfpy.Robot, coulomb: Mapping[str, float], src: Path) -> None:
    """Joint name -> Coulomb friction [N m or N], as the joint's ``<dynamics friction>``."""
    joints = {j.name: j for j in robot.joints}
    for name, value in coulomb.items():
        if name not in joints:
            raise UrdfError(f"no joint {name!r} for Coulomb friction", src)
        if not (np.isfinite(value) and value >= 0):
            raise UrdfError(f"Coulomb friction of {name!r} must be >= 0, got {value!r}", src)
        joint = joints[name]
        if joint.dynamics is None:
            joint.dynamics = yourdfpy.Dynamics(damping=None, friction=float(value))
        else:
            joint.dynamics.friction = float(value)


def _append_transmissions(
    root: etree._Element, source: CheckedUrdf, motors: Mapping[str, Mapping[str, float]]
) -> None:
    """Move the source's ``<transmission>`` blocks under ``root``, with ``motors``' values."""
    for tr in source.text_root().findall("transmission"):
        jname = tr.find("joint").get("name") if tr.find("joint") is not None else None
        actuator = tr.find("actuator")
        for tag, value in motors.get(jname or "", {}).items():
            el = actuator.find(tag) if actuator is not None else None
            if el is None:
                raise UrdfError(f"transmission of {jname!r} has no <{tag}> to change", source.path)
            el.text = repr(float(value))
        root.append(tr)


def _write_tidy(root: etree._Element, out: Path) -> Path:
    """Write ``root`` to ``out``, indented anew, with an XML declaration."""
    flat = etree.tostring(root, encoding="utf-8")  # re-parsed without blanks: indented anew
    tidy = etree.fromstring(flat, etree.XMLParser(remove_blank_text=True))
    out.write_bytes(etree.tostring(tidy, pretty_print=True, xml_declaration=True, encoding="utf-8"))
    return out


COULOMB_HEADER = """<!-- Generated, do not edit: the reference SCARA (scara.urdf) with Coulomb friction on its
     joints, the plant of the demanding scenario (scenarios/fast_cycle.toml). Made by
     scara.urdf.write_coulomb_variant(out): write_variant(out, coulomb=COULOMB_VARIANT) with
     scara.data.COULOMB_VARIANT [N m, N m, N, N m], about 3 % of each effort limit;
     tests/test_plant.py checks that this file is what it writes. The controllers' model never
     knows Coulomb friction (scara.control.Controller.friction_model). -->
"""


def write_coulomb_variant(out: str | Path) -> Path:
    """Write the shipped ``robots/scara/scara_coulomb.urdf`` (:data:`scara.data.URDF_COULOMB`):
    the reference SCARA with the Coulomb friction of :data:`scara.data.COULOMB_VARIANT`."""
    from scara import data

    out = write_variant(out, coulomb=data.COULOMB_VARIANT)
    text = out.read_text()
    i = text.index("?>") + 2
    out.write_text(text[:i] + "\n" + COULOMB_HEADER + text[i:].lstrip("\n"))
    return out


def _first_joint(robot: yourdfpy.Robot):
    children = {j.child for j in robot.joints}
    roots = [j for j in robot.joints if j.parent not in children]
    return roots[0]


def _resize_link(link, length: float) -> None:
    """Move the centre of mass to mid-link and refit a cuboid inertia to the new length."""
    inertial = link.inertial
    if inertial is not None:
        inertial.origin[0, 3] = length / 2
    for v in link.visuals:
        box = v.geometry.box
        if box is None:
            continue
        box.size = np.array([length, box.size[1], box.size[2]])
        v.origin[0, 3] = length / 2
        if inertial is not None:
            m, (lx, w, h) = inertial.mass, box.size
            inertial.inertia = np.diag(
                [m / 12 * (w**2 + h**2), m / 12 * (lx**2 + h**2), m / 12 * (lx**2 + w**2)]
            )
