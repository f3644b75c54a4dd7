"""Load a robot from its URDF: Pinocchio model, motor data and end-effector frame.

Example::

    >>> import scara
    >>> robot = scara.load_robot()  # the shipped scara.urdf, or load_robot(path)
    >>> robot.joint_names, robot.ee_frame
    (['joint1', 'joint2', 'joint3', 'joint4'], 'flange')
    >>> print(robot.effort_limit)  # [N m, N m, N, N m], from the URDF
    [200. 100. 300.  20.]
    >>> print(scara.load_robot(payload=3.0).payload)  # a point mass at the flange [kg]
    3.0

The file is read once; every parser sees the same bytes (:func:`scara.urdf.read_checked_urdf`).
lxml parses and checks the raw XML first (:mod:`scara.urdf_check`: no DTD, size limits, one
tree, finite plain numbers, sane joint limits); yourdfpy parses the kinematic tree and the
inertial blocks; the ``<transmission>`` blocks, with their extension elements
(``<rotorInertia>``, ``<viscousFriction>``) that yourdfpy does not keep, are read from the
checked lxml document, not parsed again. Pinocchio then builds the model from the same text,
with urdfdom's stderr captured, and the model is cross-checked against what yourdfpy read
(:mod:`scara.urdf_build`).
"""

from __future__ import annotations

import copy
import math
import numbers
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from lxml import etree

from scara import data as shipped_data
from scara.core.errors import FrameNotFoundError, InputError, MotorDataError, UrdfError
from scara.core.validate import describe
from scara.model.urdf import CheckedUrdf, check_inertials, read_checked_urdf
from scara.model.urdf_build import build_model, check_model_finite, cross_check
from scara.model.urdf_check import MAX_MAGNITUDE, MOTOR_BOUNDS, parse_numbers

#: The reference SCARA, shipped inside the package (``scara/data/robots/scara/scara.urdf``,
#: found with importlib.resources; ``robots/scara/scara.urdf`` in a checkout links to it).
DEFAULT_URDF = shipped_data.path(shipped_data.URDF)
GRAVITY = 9.81  # [m/s^2]


@dataclass
class Robot:
    """A Pinocchio model with the motor data and the end-effector frame.

    Attributes:
        model: Pinocchio model; ``armature = k_r^2 I_m`` and ``damping = F_v`` are set.
        data: Pinocchio data for ``model`` (not thread-safe: use :meth:`copy` per thread).
        urdf_path: file the robot came from.
        ee_frame: name of the end-effector frame.
        ee_frame_id: Pinocchio frame index of ``ee_frame``.
        joint_names: the movable joints, in configuration order.
        q_lower, q_upper: position limits [rad or m].
        velocity_limit: [rad/s or m/s].  effort_limit: [N m or N].
        gear_ratio: k_r [-] (rad/m for a screw); negative only from a lenient load of a file
            that flips the motor's direction.  rotor_inertia: I_m [kg m^2].
        motor_friction: f_m [N m s/rad], motor side.
        viscous_friction: F_v = k_r^2 f_m, joint side [N m s/rad or N s/m].
        coulomb_friction: from the URDF ``<dynamics friction>`` [N m or N], zero if absent.
        static_friction: F_s >= F_c, the level a joint at rest must exceed to move [N m or
            N]: the URDF's ``<dynamics static_friction>`` (an extension attribute), default
            F_s = F_c (the plant's stiction: scara.motion.stiction).
        payload: point mass at the end-effector frame [kg].
    """

    model: pin.Model
    data: pin.Data
    urdf_path: Path
    ee_frame: str
    ee_frame_id: int
    joint_names: list[str]
    q_lower: np.ndarray
    q_upper: np.ndarray
    velocity_limit: np.ndarray
    effort_limit: np.ndarray
    gear_ratio: np.ndarray
    rotor_inertia: np.ndarray
    motor_friction: np.ndarray
    viscous_friction: np.ndarray
    coulomb_friction: np.ndarray
    payload: float = 0.0
    static_friction: np.ndarray | None = None
    link_masses: dict[str, float] = field(default_factory=dict)

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def armature(self) -> np.ndarray:
        """Reflected rotor inertia k_r^2 I_m per joint [kg m^2 or kg]."""
        return np.asarray(self.model.armature, dtype=float).copy()

    def copy(self) -> Robot:
        """An independent robot (own model, data, arrays and masses), e.g. to perturb
        parameters: changing the copy leaves this one as it is."""
        model = self.model.copy()
        other = copy.copy(self)
        other.model = model
        other.data = model.createData()
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray | list | dict):
                setattr(other, name, copy.deepcopy(value))
        return other

    def joint_kind_array(self) -> np.ndarray:
        """Array of ``"R"``/``"P"`` per joint."""
        return np.array([self.joint_kind(i) for i in range(self.nq)])

    def joint_kind(self, i: int) -> str:
        """``"R"`` for a revolute joint, ``"P"`` for a prismatic one (index into q)."""
        name = self.model.joints[i + 1].shortname()
        if "Prismatic" in name or name.startswith("JointModelP"):
            return "P"
        return "R"


class _Motors(NamedTuple):
    """The motor data of the movable joints, in configuration order (see :class:`Robot`)."""

    joint_names: list[str]
    gear_ratio: np.ndarray  # k_r [-, or rad/m]
    rotor_inertia: np.ndarray  # I_m [kg m^2]
    motor_friction: np.ndarray  # f_m [N m s/rad], motor side
    viscous_friction: np.ndarray  # F_v = k_r^2 f_m [N m s/rad or N s/m], joint side
    coulomb_friction: np.ndarray  # [N m or N]
    static_friction: np.ndarray  # F_s >= F_c [N m or N]


def load_robot(
    urdf: str | Path | None = None,
    payload: float = 0.0,
    ee_frame: str = "flange",
    strict: bool = True,
) -> Robot:
    """Build a :class:`Robot` from a URDF.

    Args:
        urdf: path of the URDF; ``None`` loads the reference SCARA.
        payload: point mass added at ``ee_frame`` [kg], 0 <= payload <= 1e9.
        ee_frame: name of the end-effector frame (a link or joint name).
        strict: if True (the SCARA's own URDFs), every movable joint needs a
            ``<transmission>`` with gear ratio, rotor inertia and viscous friction, every
            ``<inertial>`` a mass > 0 and every body a movable joint moves an ``<inertial>``.
            If False (other robots, e.g. example-robot-data), joints without motor data get
            zero armature and friction, massless frame links (mass 0 and a zero tensor) and
            bodies are accepted, and a negative ``<mechanicalReduction>`` (a ROS convention
            for a reversed motor) is kept with its sign.

    Raises:
        UrdfError: missing or unreadable file, malformed XML, a DTD, not a URDF, more links,
            joints or depth than :mod:`scara.urdf_check` allows, a non-finite or malformed
            number, reversed or zero limits, a zero axis, non-physical inertial data, a
            model that differs from the file (the message names the element).
        MotorDataError: missing, negative, contradictory or out-of-bounds motor data (see
            :data:`scara.urdf_check.MOTOR_BOUNDS`), named by joint and element.
        FrameNotFoundError: ``ee_frame`` is not a frame of the model.
        InputError: a wrong type for an argument, or a negative or non-finite payload.
    """
    path, payload = _check_arguments(urdf, payload, ee_frame, strict)
    source = read_checked_urdf(path, strict)
    model, note = _build_checked_model(source, strict)
    motors = _motor_data(model, source, strict)
    model.armature = motors.gear_ratio**2 * motors.rotor_inertia
    model.damping = motors.viscous_friction
    model.friction = motors.coulomb_friction
    if not model.existFrame(ee_frame):
        raise FrameNotFoundError(ee_frame, [f.name for f in model.frames])
    fid = model.getFrameId(ee_frame)
    if payload > 0.0:
        add_payload(model, fid, payload)
    check_model_finite(model, path, note)
    return _assemble(model, source, motors, ee_frame, fid, payload)


def _assemble(
    model: pin.Model, source: CheckedUrdf, motors: _Motors, ee_frame: str, fid: int, payload: float
) -> Robot:
    """The :class:`Robot` of a finished ``model``, its limits read from the model."""
    return Robot(
        model=model,
        data=model.createData(),
        urdf_path=source.path,
        ee_frame=ee_frame,
        ee_frame_id=fid,
        joint_names=motors.joint_names,
        q_lower=np.array(model.lowerPositionLimit, dtype=float),
        q_upper=np.array(model.upperPositionLimit, dtype=float),
        velocity_limit=np.array(model.velocityLimit, dtype=float),
        effort_limit=np.array(model.effortLimit, dtype=float),
        gear_ratio=motors.gear_ratio,
        rotor_inertia=motors.rotor_inertia,
        motor_friction=motors.motor_friction,
        viscous_friction=motors.viscous_friction,
        coulomb_friction=motors.coulomb_friction,
        static_friction=motors.static_friction,
        payload=float(payload),
        link_masses={ln.name: float(ln.inertial.mass) for ln in source.doc.links if ln.inertial},
    )


def _build_checked_model(source: CheckedUrdf, strict: bool) -> tuple[pin.Model, str]:
    """Pinocchio's model of the checked file and urdfdom's note, after the inertial blocks
    are checked, the joints found to be 1-DOF and the model cross-checked against the file."""
    check_inertials(source.doc, source.path, allow_massless=not strict)
    model, note = build_model(source.xml, source.path)
    _check_joint_kinds(model, source.doc, source.path, note)
    cross_check(model, source.doc, source.path, note)
    return model, note


def _motor_data(model: pin.Model, source: CheckedUrdf, strict: bool) -> _Motors:
    """The motor data of ``model``'s joints: the ``<transmission>`` blocks of the checked
    document and the joints' ``<dynamics>``."""
    names = [model.names[i] for i in range(1, model.njoints)]
    joints = {j.name: j for j in source.doc.joints}
    motors = _read_motors(source.text_root(), source.path, names, joints, strict)
    k_r, I_m, f_m = (np.array([motors[n][k] for n in names]) for k in range(3))
    F_v = _viscous_friction(k_r, f_m, names, joints, source.path, strict)
    coulomb = _coulomb_friction(names, joints, source.path)
    static = _static_friction(source.text_root(), names, coulomb, source.path)
    return _Motors(names, k_r, I_m, f_m, F_v, coulomb, static)


def _viscous_friction(
    k_r: np.ndarray, f_m: np.ndarray, names: list[str], joints: dict, path: Path, strict: bool
) -> np.ndarray:
    """F_v = k_r^2 f_m per joint [N m s/rad or N s/m], which a ``<dynamics damping>`` may
    repeat but not contradict; lenient: a joint without motor data takes its damping."""
    F_v = k_r**2 * f_m  # finite: MOTOR_BOUNDS bound it by 1e18 (checked in _read_motors)
    for i, n in enumerate(names):
        damping = _attr_float(joints[n].dynamics, "damping")
        if not strict and F_v[i] == 0.0 and damping is not None and damping > 0.0:
            F_v[i] = damping  # lenient: an arm without motor data has its URDF's damping
            continue
        if damping is not None and damping != 0.0 and not np.isclose(damping, F_v[i], rtol=1e-6):
            raise MotorDataError(
                f"joint {n!r}: <dynamics damping={damping}> contradicts k_r^2 f_m = "
                f"{k_r[i]:g}^2 * {f_m[i]:g} = {F_v[i]:g}; remove one or make them agree",
                path,
            )
    return F_v


def _coulomb_friction(names: list[str], joints: dict, path: Path) -> np.ndarray:
    """The ``<dynamics friction>`` per joint [N m or N], 0 if absent, finite and bounded."""
    coulomb = np.array([_attr_float(joints[n].dynamics, "friction") or 0.0 for n in names])
    for i, n in enumerate(names):
        if not (math.isfinite(coulomb[i]) and 0.0 <= coulomb[i] <= MAX_MAGNITUDE):
            raise MotorDataError(
                f"joint {n!r} <dynamics friction={coulomb[i]!r}>: Coulomb friction must be "
                f"finite, >= 0 and at most {MAX_MAGNITUDE:g} N m or N",
                path,
            )
    return coulomb


def _static_friction(
    root: etree._Element, names: list[str], coulomb: np.ndarray, path: Path
) -> np.ndarray:
    """The ``<dynamics static_friction>`` per joint [N m or N], F_c if absent, >= F_c."""
    static = coulomb.copy()
    for i, n in enumerate(names):
        el = root.find(f"joint[@name='{n}']/dynamics") if "'" not in n else None
        text = None if el is None else el.get("static_friction")
        if text is None:
            continue
        try:
            static[i] = float(text)
        except ValueError:
            static[i] = math.nan
        if not (math.isfinite(static[i]) and coulomb[i] <= static[i] <= MAX_MAGNITUDE):
            raise MotorDataError(
                f"joint {n!r} <dynamics static_friction={text!r}>: static friction must be "
                f"finite, at least the Coulomb friction {coulomb[i]:g} and at most "
                f"{MAX_MAGNITUDE:g} N m or N",
                path,
            )
    return static


def payload_inertia(model: pin.Model, frame_id: int, mass: float) -> tuple[int, pin.Inertia]:
    """A point mass [kg] at frame ``frame_id``: (the joint carrying it, its inertia in that
    joint's frame). Its dynamic parameters are linear in the mass."""
    frame = model.frames[frame_id]
    point_mass = pin.Inertia(float(mass), np.zeros(3), np.zeros((3, 3)))
    return int(frame.parentJoint), frame.placement.act(point_mass)


def add_payload(model: pin.Model, frame_id: int, mass: float) -> None:
    """Add a point mass [kg] at frame ``frame_id`` to the body that carries it (in place):
    how :func:`load_robot` adds its ``payload``."""
    joint, inertia = payload_inertia(model, frame_id, mass)
    model.inertias[joint] += inertia


def _check_joint_kinds(model: pin.Model, doc: object, path: Path, note: str) -> None:
    """A fixed-base arm of 1-DOF joints: name the first joint that is not one."""
    said = f" (urdfdom: {note})" if note else ""
    kinds = {j.name: j.type for j in getattr(doc, "joints", [])}
    for i in range(1, model.njoints):
        joint = model.joints[i]
        if joint.nq != 1 or joint.nv != 1:
            name = model.names[i]
            raise UrdfError(
                f"joint {name!r} ({kinds.get(name, joint.shortname())}) has nq={joint.nq}, "
                f"nv={joint.nv}: expected a fixed-base arm with 1-DOF joints (revolute or "
                f"prismatic){said}",
                path,
            )
    if model.nq == 0:
        raise UrdfError(
            f"expected a fixed-base arm with 1-DOF joints, got no movable joint{said}", path
        )


def _check_arguments(
    urdf: object, payload: object, ee_frame: object, strict: object
) -> tuple[Path, float]:
    """The URDF path and the payload, or :class:`InputError` for a wrong type or value."""
    if urdf is None:
        path = DEFAULT_URDF
    elif isinstance(urdf, str | os.PathLike) and not isinstance(urdf, bytes):
        try:
            path = Path(urdf)
        except Exception as exc:  # an os.PathLike whose __fspath__ fails, or is not text
            raise InputError(f"urdf: {type(urdf).__name__} is not a usable path: {exc}") from None
    else:
        raise InputError(f"urdf must be a path (str or pathlib.Path) or None, got {_brief(urdf)}")
    if isinstance(payload, bool) or not isinstance(payload, numbers.Real):
        raise InputError(f"payload must be a finite mass >= 0 kg, got {_brief(payload)}")
    try:
        float(payload)
    except OverflowError:  # an integer beyond the float range
        raise InputError(
            f"payload must be at most {MAX_MAGNITUDE:g} kg, got {_brief(payload)}"
        ) from None
    if not math.isfinite(float(payload)) or float(payload) < 0.0:
        raise InputError(f"payload must be a finite mass >= 0 kg, got {float(payload)!r}")
    if float(payload) > MAX_MAGNITUDE:
        raise InputError(f"payload must be at most {MAX_MAGNITUDE:g} kg, got {float(payload):g}")
    if not isinstance(ee_frame, str) or not ee_frame:
        raise InputError(f"ee_frame must be a frame name (a non-empty str), got {_brief(ee_frame)}")
    if not isinstance(strict, bool | np.bool_):
        raise InputError(f"strict must be True or False, got {_brief(strict)}")
    return path, float(payload)


def _brief(x: object) -> str:
    text = repr(x)
    return f"{type(x).__name__} {text[:60]}{'...' if len(text) > 60 else ''}"


def _attr_float(obj: object, name: str) -> float | None:
    value = getattr(obj, name, None) if obj is not None else None
    return None if value is None else float(value)


def _bounded_motor_value(v: float, tag: str, what: str, path: Path, strict: bool) -> float:
    """``v`` if it is within :data:`MOTOR_BOUNDS`; else :class:`MotorDataError` naming it.

    A ``mechanicalReduction`` must be > 0, except in lenient mode, where a negative one (the
    ROS way to reverse a motor, found in example-robot-data) is bounded by its magnitude:
    only k_r^2 enters the armature and the friction.
    """
    low, high = MOTOR_BOUNDS[tag]
    unit = {"mechanicalReduction": "", "rotorInertia": " kg m^2"}.get(tag, " N m s/rad")
    if tag == "mechanicalReduction":
        size = abs(v) if not strict else v
        if not (math.isfinite(v) and low <= size <= high):
            sign = "" if strict else "+-"
            raise MotorDataError(
                f"{what} = {v:g} is outside the physical range {sign}[{low:g}, {high:g}] "
                "(a gear ratio, or 2 pi / lead in rad/m for a screw)",
                path,
            )
    elif not (math.isfinite(v) and low <= v <= high):
        raise MotorDataError(f"{what} = {v:g}: must be >= {low:g} and at most {high:g}{unit}", path)
    return v


def _check_derived(
    motor: tuple[float, float, float], jname: str, transmission: str | None, path: Path
) -> None:
    """The joint-side armature k_r^2 I_m and viscous friction k_r^2 f_m are finite."""
    k_r, I_m, f_m = (np.float64(x) for x in motor)
    with np.errstate(over="ignore", invalid="ignore"):
        derived = {"armature k_r^2 I_m": k_r**2 * I_m, "viscous friction k_r^2 f_m": k_r**2 * f_m}
    for name, value in derived.items():
        if not np.isfinite(value):  # pragma: no cover - MOTOR_BOUNDS keep both finite
            raise MotorDataError(
                f"joint {jname!r}: transmission {transmission!r} gives a non-finite {name} "
                f"({k_r:g}, {I_m:g}, {f_m:g})",
                path,
            )


#: The ``<actuator>`` elements of a transmission, with the value a lenient load takes for a
#: missing one: k_r [-], I_m [kg m^2], f_m [N m s/rad].
_ACTUATOR_DEFAULTS = (("mechanicalReduction", 1.0), ("rotorInertia", 0.0), ("viscousFriction", 0.0))


def _read_motors(
    root: etree._Element, path: Path, names: list[str], joints: dict, required: bool
) -> dict[str, tuple[float, float, float]]:
    """Gear ratio, rotor inertia and motor friction per joint from the ``<transmission>``
    blocks of the checked document ``root``."""
    found: dict[str, tuple[float, float, float]] = {}
    for tr in root.findall("transmission"):
        joint_el = tr.find("joint")
        actuator = tr.find("actuator")
        if joint_el is None or actuator is None:
            raise MotorDataError(
                f"transmission {tr.get('name')!r} needs a <joint> and an <actuator>", path
            )
        jname = joint_el.get("name")
        if jname not in joints:
            raise MotorDataError(
                f"transmission {tr.get('name')!r} names unknown joint {jname!r}", path
            )
        if required and jname not in names:
            raise MotorDataError(
                f"transmission {tr.get('name')!r} drives joint {jname!r}, which is "
                f"{joints[jname].type}: motors belong to revolute or prismatic joints",
                path,
            )
        if jname in found:
            raise MotorDataError(f"joint {jname!r} has two transmissions", path)
        found[jname] = _actuator_values(tr, actuator, jname, path, required)
        _check_derived(found[jname], jname, tr.get("name"), path)
    for n in names:
        if n not in found:
            if required:
                raise MotorDataError(
                    f"movable joint {n!r} has no <transmission> with motor data "
                    "(mechanicalReduction, rotorInertia, viscousFriction)",
                    path,
                )
            found[n] = (1.0, 0.0, 0.0)
    return found


def _actuator_values(
    tr: etree._Element, actuator: etree._Element, jname: str, path: Path, required: bool
) -> tuple[float, float, float]:
    """k_r, I_m and f_m from one ``<actuator>``, each given once and within
    :data:`MOTOR_BOUNDS`; lenient (not ``required``): a missing one takes its default."""
    values = []
    for tag, default in _ACTUATOR_DEFAULTS:
        if len(actuator.findall(tag)) > 1:  # which one would urdfdom or ros_control take?
            raise MotorDataError(
                f"transmission {tr.get('name')!r} (joint {jname!r}): <actuator> has "
                f"{len(actuator.findall(tag))} <{tag}> elements; give one",
                path,
            )
        el = actuator.find(tag)
        if (el is None or not (el.text or "").strip()) and not required:
            values.append(default)
            continue
        if el is None or not (el.text or "").strip():
            raise MotorDataError(
                f"transmission {tr.get('name')!r} (joint {jname!r}): <actuator> has no <{tag}>",
                path,
            )
        what = f"transmission {tr.get('name')!r} (joint {jname!r}) <{tag}>"
        try:
            (v,) = parse_numbers((el.text or "").strip(), what, path)
        except UrdfError as exc:
            raise MotorDataError(str(exc).removeprefix(f"{path}: "), path) from None
        values.append(_bounded_motor_value(v, tag, what, path, required))
    return values[0], values[1], values[2]


def as_robot(x: object, name: str = "robot") -> Robot:
    """``x`` if it is a :class:`scara.Robot`, else an :class:`InputError` naming ``name``."""
    if not isinstance(x, Robot):
        raise InputError(f"{name} must be a scara.Robot (from scara.load_robot), got {describe(x)}")
    return x
