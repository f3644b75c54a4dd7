"""Checks shared by the public functions: arrays of the right shape, finite numbers, budgets.

Every check raises a :class:`~scara.errors.ScaraError` subclass whose message names the
argument, what it was and what is allowed, so that no bare ``ValueError``, ``TypeError``
or NumPy error reaches a user.
"""

from __future__ import annotations

import math
import numbers
import os

import numpy as np

from scara.errors import InputError, ResourceError

MEMORY_FRACTION = 0.5  # of the memory available now, that one run may plan to use
MEMORY_CAP = 8 * 2**30  # [bytes] and never more than this, whatever the machine has


def _describe(x: object) -> str:
    if isinstance(x, np.ndarray):
        return f"an array of shape {x.shape} and dtype {x.dtype}"
    text = repr(x)
    return f"{type(x).__name__} {text[:60]}{'...' if len(text) > 60 else ''}"


def as_array(x: object, shape: tuple[int | None, ...], name: str) -> np.ndarray:
    """``x`` as a finite float64 array of ``shape`` (``None`` matches any length)."""
    if isinstance(x, str | bytes | bool | dict) or x is None:
        raise InputError(
            f"{name} must be numbers of shape {_shape_text(shape)}, got {_describe(x)}"
        )
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"{name} must be numbers of shape {_shape_text(shape)}, got {_describe(x)}"
        ) from None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        raise InputError(f"{name} must have shape {_shape_text(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        where = f"[{', '.join(map(str, bad))}]" if a.ndim else ""
        raise InputError(f"{name}{where} is {a[tuple(bad)]}, not a finite number")
    return a


def as_vector(x: object, n: int, name: str) -> np.ndarray:
    """``x`` as a finite float64 vector of length ``n``."""
    return as_array(x, (n,), name)


def as_scalar(
    x: object, name: str, positive: bool = False, nonnegative: bool = False, unit: str = ""
) -> float:
    """``x`` as a finite float (``positive``: > 0, ``nonnegative``: >= 0)."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real | np.floating | np.integer):
        raise InputError(f"{name} must be a number, got {_describe(x)}")
    v = float(x)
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
        raise InputError(f"{name} must be an integer, got {_describe(x)}")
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


from typing import TYPE_CHECKING, cast  # noqa: E402  (with the helpers below that use it)

_F64 = np.dtype(np.float64)
_NOT_NUMBERS = (str, bytes, bool, np.bool_, dict, set, frozenset)


def as_numbers(x: object, shape: tuple[int | None, ...] | None, name: str) -> np.ndarray:
    """``x`` as a finite float64 array of ``shape`` (``None`` entries: any length; ``shape``
    ``None``: any shape), strict about types.

    Unlike :func:`as_array`, it refuses what NumPy would quietly convert: booleans, strings
    (also numeric ones such as ``"0.5"``), complex numbers and objects (``None`` in a list, a
    ragged list). A float64 array is checked without a copy; a small one costs about a
    microsecond, so public functions on hot-ish paths can afford it.
    """
    if type(x) is np.ndarray and x.dtype == _F64:
        a = x
    else:
        if x is None or isinstance(x, _NOT_NUMBERS):
            raise InputError(f"{name} must be numbers{_of_shape(shape)}, got {_describe(x)}")
        try:
            a = np.asarray(x)
        except (TypeError, ValueError):  # a ragged list, an object NumPy cannot take
            raise InputError(
                f"{name} must be numbers{_of_shape(shape)}, got {_describe(x)}"
            ) from None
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


def as_robot(x: object, name: str = "robot") -> Robot:
    """``x`` if it is a :class:`scara.Robot`, else an :class:`InputError` naming ``name``."""
    if not isinstance(x, _robot_class()):
        raise InputError(
            f"{name} must be a scara.Robot (from scara.load_robot), got {_describe(x)}"
        )
    return cast("Robot", x)


# scara.robot.Robot, imported on first use (scara.robot may import this module)
_ROBOT: list[type] = []
if TYPE_CHECKING:
    from scara.robot import Robot


def _robot_class() -> type:
    if not _ROBOT:
        from scara.robot import Robot

        _ROBOT.append(Robot)
    return _ROBOT[0]


def _of_shape(shape: tuple[int | None, ...] | None) -> str:
    return "" if shape is None else f" of shape {_shape_text(shape)}"
