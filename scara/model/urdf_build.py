"""Build the Pinocchio model of a checked URDF and cross-check it against the file.

urdfdom, the C++ parser inside Pinocchio, writes its complaints straight to the process's
standard error (file descriptor 2) and may drop an element it cannot read without failing:
an ``<inertial>`` whose origin holds ``nan`` is ignored, so a 15 kg link became 0 kg.
:func:`build_model` therefore captures descriptors 1 and 2 at the OS level around the build
(restoring them in every case) and folds urdfdom's messages into one line, and
:func:`cross_check` compares what Pinocchio built with what yourdfpy read from the same text:
the mass and inertia of every body after fixed-joint merging, joint placements, axes and
limits. Once the motor data and the payload are in, :func:`check_model_finite` makes sure
that no number of the model, nor its mass matrix and gravity torques at the neutral
configuration, is infinite or NaN: the bounds of :mod:`scara.urdf_check` should keep them
finite, and this is the net under them.
"""

from __future__ import annotations

import ctypes
import os
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy

from scara.core.errors import UrdfError

MAX_NOTE_CHARS = 300  # of urdfdom's messages kept in a one-line error
RTOL = 1e-9  # relative tolerance of the cross-check (both sides read the same decimals)
#: One capture at a time: two threads swapping descriptors 1 and 2 could leave them pointing
#: at the other's (deleted) temporary file.
_CAPTURE_LOCK = threading.RLock()


@contextmanager
def captured_output(fds: tuple[int, ...] = (1, 2)) -> Iterator[list[str]]:
    """Capture what any code (C++ included) writes to ``fds``; the text is in the list after.

    The descriptors are redirected to a temporary file with ``os.dup2`` and restored in a
    ``finally`` block, so an exception or a KeyboardInterrupt in the body leaves them as
    they were. A descriptor that is not open is left alone.
    """
    with _CAPTURE_LOCK:
        yield from _captured(fds)


def _captured(fds: tuple[int, ...]) -> Iterator[list[str]]:
    captured: list[str] = []
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    try:
        tmp = tempfile.TemporaryFile()
    except OSError:  # no room for a temporary file: run without capturing
        yield captured
        return
    saved: list[tuple[int, int]] = []
    with tmp:
        try:
            for fd in fds:
                try:
                    copy = os.dup(fd)
                except OSError:  # not open: nothing to capture there
                    continue
                saved.append((fd, copy))
                os.dup2(tmp.fileno(), fd)
            yield captured
        finally:
            _flush_c_streams()
            for fd, copy in reversed(saved):
                os.dup2(copy, fd)
                os.close(copy)
            try:
                tmp.seek(0)
                captured.append(tmp.read(1 << 16).decode("utf-8", "replace"))
            except OSError:
                pass


def _flush_c_streams() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):
        pass


def urdfdom_note(text: str) -> str:
    """urdfdom's ``Error:``/``Warning:`` lines as one line, without their source locations."""
    messages = []
    for line in text.splitlines():
        line = " ".join(line.split())
        if not line or line.startswith("at line "):
            continue
        for prefix in ("Error:", "Warning:"):
            if line.startswith(prefix):
                line = line[len(prefix) :].strip()
        if line and line not in messages:
            messages.append(line)
    note = "; ".join(messages)
    return note if len(note) <= MAX_NOTE_CHARS else note[: MAX_NOTE_CHARS - 3] + "..."


def build_model(xml: str, path: Path) -> tuple[pin.Model, str]:
    """Pinocchio's model of ``xml`` and urdfdom's folded messages ("" if it said nothing)."""
    error: Exception | None = None
    model = None
    with captured_output() as captured:
        try:
            model = pin.buildModelFromXML(xml)
        except Exception as exc:  # Boost.Python raises several kinds; report them as ours
            error = exc
    note = urdfdom_note(captured[0] if captured else "")
    if model is None:
        reason = note or " ".join(str(error).split())
        raise UrdfError(f"Pinocchio cannot build a model: {reason}", path)
    return model, note


def cross_check(model: pin.Model, doc: yourdfpy.Robot, path: Path, note: str = "") -> None:
    """Raise :class:`UrdfError` where ``model`` differs from the file as yourdfpy read it."""
    said = f" (urdfdom: {note})" if note else ""
    links = {ln.name: ln for ln in doc.links}
    joints = {j.name: j for j in doc.joints}
    movable = [j.name for j in doc.joints if j.type != "fixed"]
    built = [model.names[i] for i in range(1, model.njoints)]
    if sorted(built) != sorted(movable):
        missing = sorted(set(movable) - set(built)) or sorted(set(built) - set(movable))
        raise UrdfError(
            f"the model's joints {built} differ from the file's movable joints {movable} "
            f"(joint {missing[0]!r}){said}",
            path,
        )
    by_child = {j.child: j for j in doc.joints}
    body: dict[str, tuple[str, np.ndarray]] = {}

    def body_of(link: str) -> tuple[str, np.ndarray]:
        """The movable joint (or "universe") that carries ``link``, and link -> joint frame."""
        if link not in body:
            joint = by_child.get(link)
            if joint is None or joint.type != "fixed":
                body[link] = ("universe" if joint is None else joint.name, np.eye(4))
            else:  # recursion as deep as the tree, which check_xml bounded
                name, T = body_of(joint.parent)
                body[link] = (name, T @ _origin(joint.origin))
        return body[link]

    for i in range(model.njoints):
        if not np.all(np.isfinite(model.inertias[i].matrix())) or not np.all(
            np.isfinite(model.jointPlacements[i].homogeneous)
        ):
            raise UrdfError(
                f"the model of joint {model.names[i]!r} has non-finite values{said}", path
            )
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    for name in movable:
        _check_joint(model, data, joints[name], body_of, path, said)
    _check_inertias(model, links, body_of, path, said)
    for name in links:
        if not model.existFrame(name):
            raise UrdfError(f"link {name!r} is in the file but not in the model{said}", path)


def _origin(T: np.ndarray | None) -> np.ndarray:
    return np.eye(4) if T is None else np.asarray(T, dtype=float)


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    scale = max(1.0, float(np.max(np.abs(b))) if b.size else 1.0)
    return bool(np.allclose(a, b, rtol=RTOL, atol=RTOL * scale))


def _check_joint(model, data, joint, body_of, path: Path, said: str) -> None:
    jid = model.getJointId(joint.name)
    parent_body, T_parent = body_of(joint.parent)
    expected = T_parent @ _origin(joint.origin)
    if model.names[model.parents[jid]] != parent_body:
        raise UrdfError(
            f"joint {joint.name!r}: the model hangs it on {model.names[model.parents[jid]]!r}, "
            f"the file on {parent_body!r}{said}",
            path,
        )
    if not _close(model.jointPlacements[jid].homogeneous, expected):
        raise UrdfError(
            f"joint {joint.name!r} <origin>: the model places it at "
            f"{np.round(model.jointPlacements[jid].translation, 9).tolist()}, the file at "
            f"{np.round(expected[:3, 3], 9).tolist()} (or their rotations differ){said}",
            path,
        )
    axis = np.asarray(joint.axis if joint.axis is not None else [1.0, 0.0, 0.0], dtype=float)
    axis = axis / np.max(np.abs(axis))  # scaled first: the norm of 1e300 overflows
    axis = axis / np.linalg.norm(axis)
    S = np.asarray(data.joints[jid].S, dtype=float).reshape(6)
    motion = S[:3] if joint.type == "prismatic" else S[3:]
    other = S[3:] if joint.type == "prismatic" else S[:3]
    if not _close(motion, axis) or not _close(other, np.zeros(3)):
        raise UrdfError(
            f"joint {joint.name!r} <axis>: the model moves about {np.round(motion, 9).tolist()}, "
            f"the file says {np.round(axis, 9).tolist()}{said}",
            path,
        )
    limit = joint.limit
    if limit is None or joint.type not in ("revolute", "prismatic"):
        return
    q, v = model.joints[jid].idx_q, model.joints[jid].idx_v
    pairs = (
        ("lower", model.lowerPositionLimit[q], limit.lower or 0.0),
        ("upper", model.upperPositionLimit[q], limit.upper or 0.0),
        ("velocity", model.velocityLimit[v], limit.velocity),
        ("effort", model.effortLimit[v], limit.effort),
    )
    for attr, built, read in pairs:
        if read is not None and not _close(np.array([built]), np.array([read])):
            raise UrdfError(
                f"joint {joint.name!r} <limit> {attr}: the model has {built:g}, the file "
                f"{read:g}{said}",
                path,
            )


def _check_inertias(model, links: dict, body_of, path: Path, said: str) -> None:
    """Per body, the sum of its links' inertias (fixed joints merged) against the model's."""
    parts: dict[str, list[tuple[str, pin.Inertia]]] = {}
    for name, link in links.items():
        carrier, T = body_of(name)
        parts.setdefault(carrier, [])
        inertial = link.inertial
        if inertial is None or inertial.mass is None:
            continue
        T = T @ _origin(inertial.origin)
        local = pin.Inertia(float(inertial.mass), np.zeros(3), np.asarray(inertial.inertia))
        parts[carrier].append((name, pin.SE3(T[:3, :3], T[:3, 3]).act(local)))
    for carrier, items in parts.items():
        jid = 0 if carrier == "universe" else model.getJointId(carrier)
        built = model.inertias[jid].matrix()
        expected = sum((Y.matrix() for _, Y in items), np.zeros((6, 6)))
        if _close(built, expected):
            continue
        culprit = [n for n, Y in items if _close(built, expected - Y.matrix())]
        mass_built, mass_file = model.inertias[jid].mass, float(expected[0, 0])
        if culprit:
            raise UrdfError(
                f"link {culprit[0]!r} <inertial>: the model ignored it (the body moved by "
                f"{carrier!r} has {mass_built:g} kg where the file gives {mass_file:g} kg){said}",
                path,
            )
        names = ", ".join(repr(n) for n, _ in items) or "no link with an <inertial>"
        raise UrdfError(
            f"the body moved by {carrier!r} (links {names}): the model's mass and inertia "
            f"({mass_built:g} kg) differ from the file's ({mass_file:g} kg){said}",
            path,
        )


def check_model_finite(model: pin.Model, path: Path, note: str = "") -> None:
    """Raise :class:`UrdfError` naming the joint or frame whose model quantity is not finite.

    Checked: every body's inertia, every joint placement and frame placement, the position
    limits and their span (upper - lower overflows for limits near +-1.8e308), the velocity
    and effort limits, the armature, damping and Coulomb friction, and the mass matrix and
    gravity torques at the neutral configuration (products of all the above).
    """
    said = f" (urdfdom: {note})" if note else ""

    def refuse(what: str, where: str, value: object) -> None:
        raise UrdfError(f"{where}: the model's {what} is not finite ({value}){said}", path)

    for i in range(model.njoints):
        where = f"joint {model.names[i]!r}" if i else "the fixed base ('universe')"
        if not np.all(np.isfinite(model.inertias[i].matrix())):
            refuse("inertia of the body it moves", where, f"mass {model.inertias[i].mass:g}")
        if not np.all(np.isfinite(model.jointPlacements[i].homogeneous)):
            refuse("placement", where, np.round(model.jointPlacements[i].translation, 6).tolist())
    for frame in model.frames:
        if not np.all(np.isfinite(frame.placement.homogeneous)):
            refuse("placement", f"frame {frame.name!r}", frame.placement.translation.tolist())
    lower = np.asarray(model.lowerPositionLimit, dtype=float)
    upper = np.asarray(model.upperPositionLimit, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        span = upper - lower
    per_dof = {
        "lower position limit": (lower, "q"),
        "upper position limit": (upper, "q"),
        "position range (upper - lower)": (span, "q"),
        "velocity limit": (np.asarray(model.velocityLimit, dtype=float), "v"),
        "effort limit": (np.asarray(model.effortLimit, dtype=float), "v"),
        "armature": (np.asarray(model.armature, dtype=float), "v"),
        "damping": (np.asarray(model.damping, dtype=float), "v"),
        "Coulomb friction": (np.asarray(model.friction, dtype=float), "v"),
    }
    for what, (values, index) in per_dof.items():
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            refuse(what, _joint_of(model, int(bad[0]), index), values[bad[0]])
    data = model.createData()
    q0 = pin.neutral(model)
    with np.errstate(over="ignore", invalid="ignore"):
        M = np.asarray(pin.crba(model, data, q0), dtype=float)
        g = np.asarray(pin.computeGeneralizedGravity(model, data, q0), dtype=float)
    for what, values in (("mass matrix", M), ("gravity torque", g)):
        cells = np.argwhere(~np.isfinite(np.atleast_2d(values)))
        if cells.size:
            refuse(f"{what} at q = neutral", _joint_of(model, int(cells[0][-1]), "v"), "inf or nan")


def _joint_of(model: pin.Model, k: int, index: str) -> str:
    """``joint 'name'`` of the k-th configuration ("q") or velocity ("v") coordinate."""
    for i in range(1, model.njoints):
        start = model.joints[i].idx_q if index == "q" else model.joints[i].idx_v
        size = model.joints[i].nq if index == "q" else model.joints[i].nv
        if start <= k < start + size:
            return f"joint {model.names[i]!r}"
    return f"coordinate {k}"
