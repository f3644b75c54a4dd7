"""Checks shared by the public functions: arrays of the right shape, finite numbers, budgets.

Every check raises a :class:`~scara.errors.ScaraError` subclass whose message names the
argument, what it was and what is allowed, so that no bare ``ValueError``, ``TypeError``
or NumPy error reaches a user.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping

import numpy as np

from scara.core.errors import InputError, ResourceError

MEMORY_FRACTION = 0.5  # of the memory available now, that one run may plan to use
MEMORY_CAP = 8 * 2**30  # [bytes] and never more than this, whatever the machine has


def describe(x: object) -> str:
    """``x`` in a message, on one line: its type and a short repr (an array: its shape and
    dtype)."""
    if isinstance(x, np.ndarray):
        return f"an array of shape {x.shape} and dtype {x.dtype}"
    text = " ".join(repr(x).split())  # one line, whatever the repr spans
    return f"{type(x).__name__} {text[:60]}{'...' if len(text) > 60 else ''}"


def _unmasked(x: object, name: str) -> object:
    """The data of a masked array with nothing masked; an InputError if an entry is masked
    (``np.asarray`` would silently use the hidden value underneath)."""
    if isinstance(x, np.ma.MaskedArray):
        mask = np.ma.getmaskarray(x)
        if mask.any():
            where = np.argwhere(mask)[0]
            raise InputError(
                f"{name} is a masked array with {int(mask.sum())} masked "
                f"{'entry' if mask.sum() == 1 else 'entries'} (the first at "
                f"[{', '.join(map(str, where))}]): masked values are refused, fill or drop them"
            )
        return np.ma.getdata(x)
    return x


def as_array(x: object, shape: tuple[int | None, ...], name: str) -> np.ndarray:
    """``x`` as a finite float64 array of ``shape`` (``None`` matches any length)."""
    if isinstance(x, str | bytes | bool | dict) or x is None:
        raise InputError(f"{name} must be numbers of shape {_shape_text(shape)}, got {describe(x)}")
    x = _unmasked(x, name)
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"{name} must be numbers of shape {_shape_text(shape)}, got {describe(x)}"
        ) from None
    except Exception as exc:  # an array-like whose own conversion fails
        raise InputError(_conversion_failed(x, name, exc)) from exc
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        raise InputError(f"{name} must have shape {_shape_text(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        where = f"[{', '.join(map(str, bad))}]" if a.ndim else ""
        raise InputError(f"{name}{where} is {a[tuple(bad)]}, not a finite number")
    return a


def _conversion_failed(x: object, name: str, exc: Exception) -> str:
    text = " ".join(str(exc).split())[:200]
    return f"{name}: converting {describe(x)} to numbers failed ({type(exc).__name__}: {text})"


def as_vector(x: object, n: int, name: str) -> np.ndarray:
    """``x`` as a finite float64 vector of length ``n``."""
    return as_array(x, (n,), name)


def as_scalar(
    x: object, name: str, positive: bool = False, nonnegative: bool = False, unit: str = ""
) -> float:
    """``x`` as a finite float (``positive``: > 0, ``nonnegative``: >= 0)."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real | np.floating | np.integer):
        raise InputError(f"{name} must be a number, got {describe(x)}")
    try:
        v = float(x)
    except OverflowError:  # an integer beyond the float range
        raise InputError(f"{name} = {describe(x)} is too large") from None
    u = f" {unit}" if unit else ""
    if not math.isfinite(v):
        raise InputError(f"{name} must be a finite number{u}, got {v}")
    if positive and v <= 0:
        raise InputError(f"{name} must be > 0{u}, got {v:g}")
    if nonnegative and v < 0:
        raise InputError(f"{name} must be >= 0{u}, got {v:g}")
    return v


def as_int(x: object, name: str, minimum: int | None = None) -> int:
    """``x`` as a Python int (not a bool, not a float), at least ``minimum``."""
    if isinstance(x, bool) or not isinstance(x, numbers.Integral):
        raise InputError(f"{name} must be an integer, got {describe(x)}")
    v = int(x)
    if minimum is not None and v < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {v}")
    return v


def memory_limit() -> int:
    """Bytes one run may plan to allocate: half the memory available now, at most 8 GiB."""
    avail = None
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
        except (ValueError, OSError, AttributeError):
            avail = MEMORY_CAP
    return int(min(MEMORY_FRACTION * avail, MEMORY_CAP))


def check_memory(n_bytes: float, what: str) -> None:
    """Refuse, before any work, a run whose arrays would need more than :func:`memory_limit`."""
    limit = memory_limit()
    if not math.isfinite(n_bytes) or n_bytes > limit:
        raise ResourceError(
            f"{what} would need about {_bytes_text(n_bytes)} of memory; the limit here is "
            f"{_bytes_text(limit)} (shorten the duration or use a larger step)"
        )


def _bytes_text(n: float) -> str:
    if not math.isfinite(n):
        return "an unbounded amount"
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return (
        "("
        + ", ".join("N" if s is None else str(s) for s in shape)
        + ("," if len(shape) == 1 else "")
        + ")"
    )


_F64 = np.dtype(np.float64)
_NOT_NUMBERS = (str, bytes, bool, np.bool_, dict, set, frozenset)


def as_numbers(x: object, shape: tuple[int | None, ...] | None, name: str) -> np.ndarray:
    """``x`` as a finite float64 array of ``shape`` (``None`` entries: any length; ``shape``
    ``None``: any shape), strict about types.

    Unlike :func:`as_array`, it refuses what NumPy would quietly convert: booleans, strings
    (also numeric ones such as ``"0.5"``), complex numbers and objects (``None`` in a list, a
    ragged list), and a masked array with masked entries (NumPy would use the hidden values).
    A float64 array is checked without a copy; a small one costs about a microsecond, so
    public functions on hot-ish paths can afford it.
    """
    if type(x) is np.ndarray and x.dtype == _F64:
        a = x
    else:
        if x is None or isinstance(x, _NOT_NUMBERS):
            raise InputError(f"{name} must be numbers{_of_shape(shape)}, got {describe(x)}")
        x = _unmasked(x, name)
        try:
            a = np.asarray(x)
        except (TypeError, ValueError):  # a ragged list, an object NumPy cannot take
            raise InputError(
                f"{name} must be numbers{_of_shape(shape)} (a regular array, not a ragged "
                f"sequence), got {describe(x)}"
            ) from None
        except Exception as exc:  # an array-like whose own conversion fails
            raise InputError(_conversion_failed(x, name, exc)) from exc
        if a.dtype.kind not in "iuf":
            what = {"b": "booleans", "U": "strings", "S": "bytes", "c": "complex numbers"}.get(
                a.dtype.kind, "objects that are not numbers"
            )
            raise InputError(f"{name} must be real numbers{_of_shape(shape)}, got {what}")
        a = np.asarray(a, dtype=_F64)
    if shape is not None and (
        a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape))
    ):
        raise InputError(f"{name} must have shape {_shape_text(shape)}, got {a.shape}")
    # a sum of finite numbers is finite unless it overflows: then look entry by entry
    finite = math.isfinite(sum(a.ravel().tolist())) if a.size <= 64 else False
    if not finite and not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        where = f"[{', '.join(map(str, bad))}]" if a.ndim else ""
        raise InputError(
            f"{name}{where} is {a[tuple(bad)]}: non-finite entries are refused, "
            "expected finite numbers"
        )
    return a


def _of_shape(shape: tuple[int | None, ...] | None) -> str:
    return "" if shape is None else f" of shape {_shape_text(shape)}"


# --- joint positions: a bound on the magnitude ------------------------------------------------

POSITION_MAX = 1e6
"""[rad or m] largest |q_i| (and |x_i| of a pose) the public functions accept.

No joint of an arm turns 160,000 times or slides 1000 km, and beyond this the numbers stop
meaning anything: at |th| = 1e6 rad sin and cos have already lost 6 of their 16 digits (the
spacing of floats there is 1.2e-10 rad) and the loss grows in proportion (at 1e16 rad no digit
is left, and sin(1e300) is noise); a prismatic coordinate d multiplies the rounding error of
the rotations (1e-16 d) into the position. Within the bound every kinematic result keeps an
absolute error below about 1e-10 (rad or m).
"""


def as_positions(x: object, n: int, name: str) -> np.ndarray:
    """``x`` as finite joint positions (n,) (see :func:`as_numbers`), each within
    +-:data:`POSITION_MAX` (rad or m); an :class:`InputError` naming ``name`` otherwise."""
    if type(x) is np.ndarray and x.dtype == _F64 and x.shape == (n,):  # the fast path
        v = x.tolist()
        if (
            math.isfinite(sum(v))
            and max(v, default=0.0) <= POSITION_MAX
            and min(v, default=0.0) >= -POSITION_MAX
        ):
            return x
    a = as_numbers(x, (n,), name)
    v = a.tolist()
    if v and (max(v) > POSITION_MAX or min(v) < -POSITION_MAX):
        i = int(np.argmax(np.abs(a)))
        raise InputError(
            f"{name}[{i}] = {v[i]:.6g} is beyond +-{POSITION_MAX:g} (rad or m): the input is "
            "too large (no joint moves that far, and there sin/cos and the placement have "
            "lost their precision)"
        )
    return a


TORQUE_MAX = 1e9
"""[N m or N] largest external torque or force the simulator takes as a disturbance: no
actuator of an arm comes near it, and a larger one only makes the run diverge."""


def as_torques(x: object, n: int, name: str) -> np.ndarray:
    """``x`` as finite joint torques (n,), each within +-:data:`TORQUE_MAX`."""
    a = as_numbers(x, (n,), name)
    if a.size and float(np.max(np.abs(a))) > TORQUE_MAX:
        i = int(np.argmax(np.abs(a)))
        raise InputError(
            f"{name}[{i}] = {float(a[i]):.6g} is beyond +-{TORQUE_MAX:g} (N m or N): no arm's "
            "actuator comes near it"
        )
    return a


def within_bound(a: np.ndarray, name: str, unit: str = "rad or m") -> np.ndarray:
    """``a`` (finite, any shape) if every entry is within +-:data:`POSITION_MAX`."""
    if a.size and float(np.max(np.abs(a))) > POSITION_MAX:
        bad = np.argwhere(np.abs(a) > POSITION_MAX)[0]
        where = f"[{', '.join(map(str, bad))}]" if a.ndim else ""
        raise InputError(
            f"{name}{where} = {float(a[tuple(bad)]):.6g} is beyond +-{POSITION_MAX:g} ({unit}): "
            "the result would have lost its precision"
        )
    return a


# --- results: finite, or an error that says which input made them non-finite ------------------

BIG = 1e150  # an input beyond this may overflow once squared (1e300) or multiplied


def compact(x: object) -> str:
    """A short one-line text for an array in a message: its entries up to 8, else its shape."""
    a = np.asarray(x, dtype=float)
    if a.size > 8:
        big = float(np.max(np.abs(a[np.isfinite(a)]), initial=0.0))
        return f"an array of shape {a.shape} (largest finite |entry| {big:.3g})"
    return np.array2string(
        a, separator=", ", max_line_width=10**6, formatter={"float_kind": lambda v: f"{v:.6g}"}
    )


def finite_result(
    out: np.ndarray,
    where: str,
    what: str,
    inputs: Mapping[str, object],
    robot: object = None,
) -> np.ndarray:
    """``out`` if every entry is finite (about a microsecond for a small array).

    Otherwise the inputs, which the caller has checked finite, overflowed (or the model of
    ``robot`` holds a non-finite number): an :class:`InputError` that names the input that
    made ``what`` non-finite, e.g. ``"mass_matrix: B(q) is not finite at q = [...]"``.
    """
    if out.size <= 64 and math.isfinite(sum(out.ravel().tolist())):
        return out
    if np.isfinite(out).all():
        return out
    raise InputError(non_finite_message(where, what, inputs, robot))


def finite_float(
    v: float, where: str, what: str, inputs: Mapping[str, object], robot: object = None
) -> float:
    """:func:`finite_result` for one float."""
    if math.isfinite(v):
        return v
    raise InputError(non_finite_message(where, what, inputs, robot))


def non_finite_message(
    where: str, what: str, inputs: Mapping[str, object], robot: object = None
) -> str:
    """Why ``what`` came out non-finite from finite ``inputs``: a non-finite number in the
    robot's model, else the largest inputs (those beyond :data:`BIG`, or the largest one)."""
    fault = model_fault(robot) if robot is not None else ""
    if fault:
        return f"{where}: {what} is not finite because {fault}"
    size = {k: _magnitude(v) for k, v in inputs.items()}
    culprits = [k for k, m in size.items() if m >= BIG] or (
        [max(size, key=lambda k: size[k])] if size else []
    )
    named = ", ".join(f"{k} = {compact(inputs[k])}" for k in culprits)
    if not named:
        return f"{where}: {what} is not finite"
    return (
        f"{where}: {what} is not finite at {named}: "
        f"{'this input is' if len(culprits) == 1 else 'these inputs are'} too large "
        "(finite, but the result overflows)"
    )


def _magnitude(x: object) -> float:
    a = np.asarray(x, dtype=float)
    return float(np.max(np.abs(a), initial=0.0))


def model_fault(robot: object) -> str:
    """A description of the first non-finite number in ``robot``'s model (inertias, joint
    placements, armature, friction, gravity), or "" if it has none. Loading refuses such a
    model; this finds one changed afterwards (``robot.model.inertias[1].mass = nan``)."""
    model = getattr(robot, "model", None)
    if model is None:
        return ""
    src = getattr(getattr(robot, "urdf_path", None), "name", "the robot")
    names = list(model.names)
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        for field, value in (
            ("mass", inertia.mass),
            ("centre of mass", inertia.lever),
            ("rotational inertia", inertia.inertia),
        ):
            if not np.isfinite(value).all():
                return (
                    f"the model of {src} has a non-finite inertia: the body of joint "
                    f"{names[j]!r} has {field} {compact(value)}"
                )
        M = model.jointPlacements[j]
        if not (np.isfinite(M.translation).all() and np.isfinite(M.rotation).all()):
            return f"the model of {src} has a non-finite placement of joint {names[j]!r}"
    for field in ("armature", "damping", "gravity"):
        value = getattr(model, field, None)
        value = getattr(value, "linear", value)  # gravity is a Motion
        if value is not None and not np.isfinite(np.asarray(value, dtype=float)).all():
            return f"the model of {src} has a non-finite {field} {compact(value)}"
    for field in ("viscous_friction", "coulomb_friction"):
        value = getattr(robot, field, None)
        if value is not None and not np.isfinite(np.asarray(value, dtype=float)).all():
            return f"{src} has a non-finite {field.replace('_', ' ')} {compact(value)}"
    for frame in model.frames:
        M = frame.placement
        if not (np.isfinite(M.translation).all() and np.isfinite(M.rotation).all()):
            return f"the model of {src} has a non-finite placement of frame {frame.name!r}"
    return ""
