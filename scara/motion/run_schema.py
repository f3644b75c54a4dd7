"""The schema of run files (.npz): what each array must be (:class:`ArraySpec`,
:data:`RUN_SCHEMA`) and the check of one array against its spec (:func:`check_array`).

:func:`scara.runfile.check_run_arrays` applies it to a whole run (the lengths ``N`` and
``nv`` taken from ``t`` and ``q``); :func:`scara.runfile.load_npz` reads the file first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scara.core.errors import RunFileError
from scara.motion.json_text import MAX_TEXT, parse_json_text


@dataclass(frozen=True)
class ArraySpec:
    """What one array of a run file must be.

    Attributes:
        shape: per axis ``"N"`` (the samples: the length of ``t``), ``"nv"`` (the joints: the
            columns of ``q``), ``"k"`` (any length >= 1) or a fixed length; ``()`` a scalar.
        kind: ``"float"`` (float64 after loading; integer arrays are converted), ``"int"``
            (integers only), ``"text"`` (a string) or ``"json"`` (a string holding a JSON
            object).
        values: ``"finite"`` (every value finite), ``"nan_ok"`` (NaN marks "not
            available", never +-inf, and not every value NaN), ``"all_or_no_nan"`` (every
            value finite, or every value NaN: the whole array not available) or ``"no_nan"``
            (+inf allowed, never NaN).
        minimum, maximum: allowed range (``minimum`` exclusive with ``positive``).
        bound: largest magnitude of a finite value (positions: :data:`_POS`).
    """

    shape: tuple[str | int, ...]
    kind: str = "float"
    values: str = "finite"
    minimum: float | None = None
    maximum: float | None = None
    positive: bool = False
    bound: float | None = None


#: [rad or m] positions in a run file: within the bound the public functions accept
#: (scara.validate.POSITION_MAX); beyond it no pose or replay means anything
_POS = 1e6


# The keys the package writes (ClikResult.save, SimResult.save); see DESIGN.md.
RUN_SCHEMA: dict[str, ArraySpec] = {
    "t": ArraySpec(("N",)),  # [s], strictly increasing
    "q": ArraySpec(("N", "nv"), bound=_POS),
    "dq": ArraySpec(("N", "nv")),
    "ddq": ArraySpec(("N", "nv")),
    "tau": ArraySpec(("N", "nv")),
    "tau_cmd": ArraySpec(("N", "nv")),  # the commanded torque (tau: the applied one)
    "q_meas": ArraySpec(("N", "nv"), bound=_POS),  # what the controller measured (scara.sensors)
    "dq_meas": ArraySpec(("N", "nv")),
    # NaN marks a whole array as "not available"; the package never writes a partly-NaN one
    "x": ArraySpec(
        ("N", 4), values="all_or_no_nan", bound=_POS
    ),  # all NaN for arms that are not a SCARA
    "x_ref": ArraySpec(
        ("N", 4), values="all_or_no_nan", bound=_POS
    ),  # all NaN: a controller without a pose
    "q_ref": ArraySpec(
        ("N", "nv"), values="all_or_no_nan", bound=_POS
    ),  # all NaN: operational space
    "manipulability": ArraySpec(("N",), minimum=0.0),
    "manipulability_reduced": ArraySpec(("N",), minimum=0.0),
    "effort_limit": ArraySpec(("nv",), values="no_nan", positive=True),
    "q_lower": ArraySpec(
        ("nv",), values="no_nan", bound=_POS
    ),  # the joint limits a CLIK run is held to
    "q_upper": ArraySpec(("nv",), values="no_nan", bound=_POS),
    "joint_limit_steps": ArraySpec(("nv",), kind="int", minimum=0),
    "torque_limit_steps": ArraySpec(("nv",), kind="int", minimum=0),
    "tracked": ArraySpec(("k",), kind="int", minimum=0, maximum=3),
    "scheme": ArraySpec((), kind="text"),
    "meta": ArraySpec((), kind="json"),
    "gains": ArraySpec((), kind="json"),
}
LOG_PREFIX = "log_"  # controller logs: (N, ...) floats, never +-inf


# The logs the package's controllers write (Controller.logs()): computed from the finite
# state of a run that did not diverge, so never NaN. Other logs (a user's controller) may
# mark "not available" with NaN, but a log that holds no number at all is refused.
#: ``log_<key>`` of every key of the registered controllers' ``log_keys`` (the controllers
#: live above this module; tests/test_registry.py holds the two equal).
PACKAGE_LOGS = frozenset({"log_pi_hat", "log_error_integral", "log_w_norm"})

LOG_SPEC = ArraySpec(("N",), values="nan_ok")
MAX_JOINTS = 64  # columns of q a run file may have


def check_dtype(a: np.ndarray, kind: str, key: str, where: str) -> np.ndarray:
    """Array ``key`` of dtype ``kind`` (an :attr:`ArraySpec.kind`, or ``"any"``: numbers, booleans
    or text), floats as float64, integers as int64; never Python objects.

    Raises:
        RunFileError: names ``where``, the array and its dtype.
    """
    k = a.dtype.kind
    if a.dtype.hasobject:
        raise RunFileError(f"{where}: array {key!r} holds Python objects; refused")
    if kind == "float":
        if k not in "fiu":
            raise RunFileError(
                f"{where}: array {key!r} must hold real numbers, got dtype {a.dtype}"
            )
        return a.astype(np.float64, copy=False)
    if kind == "int":
        if k not in "iu":
            raise RunFileError(f"{where}: array {key!r} must hold integers, got dtype {a.dtype}")
        return a.astype(np.int64, copy=False)
    if kind in ("text", "json"):
        if k != "U":
            raise RunFileError(f"{where}: array {key!r} must hold text, got dtype {a.dtype}")
        return a
    if k not in "biufU":
        raise RunFileError(f"{where}: array {key!r} has an unsupported dtype {a.dtype}")
    return a


def check_array(
    a: np.ndarray, spec: ArraySpec, key: str, dims: dict[str, int], where: str
) -> np.ndarray:
    """Array ``key`` checked against ``spec``: dtype, shape (``dims``: the lengths ``"N"`` and
    ``"nv"`` stand for), values (text: length, JSON: a strict JSON object) and range.

    Raises:
        RunFileError: names ``where``, the array and what is wrong.
    """
    a = check_dtype(a, spec.kind, key, where)
    expected = tuple(dims.get(s, s) if isinstance(s, str) else s for s in spec.shape)
    text = "(" + ", ".join(str(s) for s in expected) + ("," if len(expected) == 1 else "") + ")"
    if a.ndim != len(expected) or any(
        (e == "k" and n < 1) or (isinstance(e, int) and n != e) for e, n in zip(expected, a.shape)
    ):
        detail = f"t has {dims['N']} samples" if "N" in spec.shape and "N" in dims else ""
        detail += (", " if detail else "") + (
            f"q has {dims['nv']} joints" if "nv" in spec.shape and "nv" in dims else ""
        )
        raise RunFileError(
            f"{where}: array {key!r} must have shape {text}, got {a.shape}"
            + (f" ({detail})" if detail else "")
        )
    if spec.kind in ("text", "json"):
        value = str(a)
        if len(value) > MAX_TEXT:
            raise RunFileError(f"{where}: array {key!r} holds {len(value)} characters; too long")
        if spec.kind == "json":
            obj = parse_json_text(value, f"{where}: array {key!r}")
            if not isinstance(obj, dict):
                raise RunFileError(f"{where}: array {key!r} must hold a JSON object")
        return a
    _check_values(a, spec, key, where)
    _check_range(a, spec, key, where)
    return a


def _check_values(a: np.ndarray, spec: ArraySpec, key: str, where: str) -> None:
    """The rule :attr:`ArraySpec.values` on the NaN and infinite values of ``a``."""
    bad = None
    if spec.values == "finite":
        bad = ~np.isfinite(a)
    elif spec.values == "nan_ok":
        bad = np.isinf(a)
        if a.size and not np.any(bad) and np.all(np.isnan(a)):
            raise RunFileError(
                f"{where}: array {key!r} is NaN throughout; it holds no value (not a run of "
                "this package, or a diverged one)"
            )
    elif spec.values == "all_or_no_nan":
        inf = np.isinf(a)
        bad = inf if np.any(inf) else (None if np.all(np.isnan(a)) else np.isnan(a))
    elif spec.values == "no_nan":
        bad = np.isnan(a)
    if bad is not None and np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        rule = {
            "finite": "finite",
            "nan_ok": "finite or NaN",
            "all_or_no_nan": "finite (or all NaN: not available)",
            "no_nan": "a number, not NaN",
        }
        raise RunFileError(
            f"{where}: array {key!r}{list(idx)} is {a[idx]}; its values must be {rule[spec.values]}"
        )


def _check_range(a: np.ndarray, spec: ArraySpec, key: str, where: str) -> None:
    """:attr:`ArraySpec.minimum`, ``maximum``, ``positive`` and ``bound`` on the finite values."""
    finite = a[np.isfinite(a)] if spec.kind == "float" else a
    if finite.size:
        lo, hi = finite.min(), finite.max()
        if spec.minimum is not None and (
            lo <= spec.minimum if spec.positive else lo < spec.minimum
        ):
            raise RunFileError(
                f"{where}: array {key!r} holds {lo:g}, below its minimum {spec.minimum:g}"
            )
        if spec.positive and lo <= 0:
            raise RunFileError(f"{where}: array {key!r} holds {lo:g}; its values must be > 0")
        if spec.maximum is not None and hi > spec.maximum:
            raise RunFileError(
                f"{where}: array {key!r} holds {hi:g}, above its maximum {spec.maximum:g}"
            )
        if spec.bound is not None and max(-lo, hi) > spec.bound:
            raise RunFileError(
                f"{where}: array {key!r} holds {hi if hi > -lo else lo:g}, beyond +-"
                f"{spec.bound:g} (rad or m): no joint moves that far"
            )
