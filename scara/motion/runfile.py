"""Run files (.npz): written atomically, read defensively against one schema.

Run files are read defensively (:func:`load_npz`): the zip directory and every array's
``.npy`` header are inspected before anything is loaded, so a truncated or corrupt file, a
zip bomb, a pickle or an array too large for memory is refused with a one-line
:class:`~scara.errors.RunFileError` before any allocation; the loaded arrays are then
checked against :data:`RUN_SCHEMA` by :func:`check_run_arrays`. The schema and the check of
one array live in :mod:`scara.motion.run_schema`, the JSON text checks in
:mod:`scara.motion.json_text`; their names import from here as before.
"""

from __future__ import annotations

import math
import os
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from scara.core.errors import InputError, ResourceError, RunFileError
from scara.core.io import atomic_path, check_path_argument, file_kind
from scara.core.validate import check_memory, memory_limit
from scara.motion.json_text import (  # noqa: F401 (as before)
    MAX_JSON_DEPTH,
    MAX_TEXT,
    parse_json_text,
)
from scara.motion.run_schema import (  # noqa: F401 (as before)
    LOG_PREFIX,
    LOG_SPEC,
    MAX_JOINTS,
    PACKAGE_LOGS,
    RUN_SCHEMA,
    ArraySpec,
    check_array,
    check_dtype,
)


def _package_logs() -> frozenset[str]:
    return PACKAGE_LOGS


MAX_MEMBERS = 256
REPLAY_FPS = 25  # frames per second of playback, as scara.replay.FPS
REPLAY_FRAME_BYTES = 16_000  # [bytes] peak per replay frame: the animation's per-link
# transforms as Python objects and the scene's HTML (measured: 14 kB for the seed arm + ghost)


def save_npz(path: str | os.PathLike, arrays: Mapping[str, Any]) -> Path:
    """Write arrays to ``path`` (.npz) atomically, each array deflated at
    :data:`COMPRESS_LEVEL` where that pays (:func:`worth_deflating`), else stored.

    Raises:
        OutputError: ``path`` is not a path (also an InputError), a folder, a device, ends
            with a separator, or cannot be written.
    """
    path = check_path_argument(path, "the run file path", output=True)
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", compresslevel=COMPRESS_LEVEL or None) as zf:
            for key, value in arrays.items():
                value = np.asanyarray(value)
                deflate = COMPRESS_LEVEL > 0 and worth_deflating(value)
                # the entry's method: ZipFile.open(name) takes the file's, set here per entry
                zf.compression = zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED
                with zf.open(f"{key}.npy", "w", force_zip64=True) as fh:
                    np.lib.format.write_array(fh, value, allow_pickle=False)
    return path


#: zlib level of the run files: 1 halves an adaptive run's size (measured: a 60 s adaptive
#: run, 39 MB stored, 18.6 MB at level 1 in 0.7 s, 18.5 MB at the default level 6 in 1.5 s);
#: the arrays are float64 as computed (lossless), readable by ``numpy.load``; 0 stores them
COMPRESS_LEVEL = 1
#: An array is deflated when a sample of it (:data:`DEFLATE_SAMPLE` bytes from its middle)
#: shrinks to at most this fraction of its size. Measured on the seed study's run files:
#: positions, poses and references shrink to 0.45-0.72 at level 1 and the adaptive law's
#: estimates to 0.29, but velocities, accelerations and torques only to 0.86-0.94, while
#: deflating them costs as much time (about 25 MB/s): they are stored.
DEFLATE_WORTH = 0.8
DEFLATE_SAMPLE = 65536  # [bytes]


def worth_deflating(a: np.ndarray) -> bool:
    """Whether deflating ``a`` pays: a small array always (it costs nothing), else when a
    :data:`DEFLATE_SAMPLE`-byte sample of its middle shrinks to at most
    :data:`DEFLATE_WORTH` of its size."""
    if a.nbytes <= 4 * DEFLATE_SAMPLE or a.dtype.hasobject or not a.flags.c_contiguous:
        return True
    raw = a.reshape(-1).view(np.uint8)
    start = (raw.size - DEFLATE_SAMPLE) // 2
    sample = raw[start : start + DEFLATE_SAMPLE].tobytes()
    return len(zlib.compress(sample, COMPRESS_LEVEL)) <= DEFLATE_WORTH * DEFLATE_SAMPLE


def load_npz(
    path: str | Path, required: tuple[str, ...], nv: int | None = None
) -> dict[str, np.ndarray]:
    """Read a run file, checked; raise :class:`RunFileError` if it is not a sound one.

    Refused, each with a one-line message naming the file and the array: a missing path or
    a directory, a file that is not a zip of ``.npy`` arrays (truncated, corrupt, a bare
    pickle), members that are not arrays, encrypted or duplicated, arrays of Python objects
    (pickles are never loaded), headers that declare more data than the member holds or
    than memory allows (zip bombs), arrays missing from ``required``, and anything
    :func:`check_run_arrays` refuses. A time span whose replay at speed 1 would not fit in
    memory (:func:`check_replay_frames`) is refused too. ``nv``: the joints ``q`` must have
    (any from 1 to :data:`MAX_JOINTS` if None).
    """
    try:
        path = check_path_argument(path, "the run file path")
    except InputError as exc:
        raise RunFilePathError(str(exc)) from None
    try:
        kind = file_kind(path)
        if kind == "missing":
            raise RunFileError(f"{path}: file not found")
        if kind == "folder":
            raise RunFileError(f"{path}: is a directory, not a run file (.npz)")
        if kind != "file":
            raise RunFileError(f"{path}: is {kind}, not a run file (.npz)")
        arrays = _read_npz(path)
    except (OSError, ValueError) as exc:  # a loop of links, permissions, a NUL in the name
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise RunFileError(f"{path}: cannot read the run file: {reason}") from None
    missing = [k for k in required if k not in arrays]
    if missing:
        raise RunFileError(
            f"{path}: not a run of this package, missing arrays {missing}; {EXPECTED}"
        )
    out = check_run_arrays(arrays, str(path), nv=nv)
    if "t" in out:
        try:
            check_replay_frames(out["t"], what=f"{path}: array 't' spans")
        except ResourceError as exc:
            raise RunFileError(str(exc)) from None
    return out


class RunFilePathError(RunFileError, InputError):
    """The run file argument is not a path (a RunFileError, as load promises, and an
    InputError: an argument of the wrong type)."""


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a .npz, each member's header checked before its data is read."""
    if not zipfile.is_zipfile(path):
        raise RunFileError(f"{path}: not a .npz run file ({_what_it_is(path)}); {EXPECTED}")
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            _check_members(path, infos)
            headers = {info.filename[:-4]: _header(path, zf, info) for info in infos}
            total = sum(h[2] for h in headers.values())
            try:
                check_memory(total, f"{path}: loading its arrays")
            except ResourceError as exc:
                raise RunFileError(str(exc)) from None
            arrays = {}
            for info in infos:
                with zf.open(info) as fh:
                    arrays[info.filename[:-4]] = np.lib.format.read_array(fh, allow_pickle=False)
    except RunFileError:
        raise
    except Exception as exc:  # zipfile, zlib and numpy report corrupt data in many types
        text = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        raise RunFileError(f"{path}: not a .npz run file (corrupt data: {text})") from None
    return arrays


EXPECTED = (
    "expected a run file (.npz) written by the study, e.g. results/seed-study/control/adaptive.npz"
)
SIGNATURES = [  # leading bytes -> what a file that is not a zip archive is, for the message
    (b"\x93NUMPY", "a single .npy array, not a .npz archive of arrays"),
    (b"\x80", "a Python pickle"),
    (b"{", "JSON text"),
    (b"[", "JSON text"),
    (b"<", "HTML or XML text"),
    (b"\x89PNG", "a PNG image"),
    (b"%PDF", "a PDF document"),
    (b"PK\x03\x04", "a zip archive without its directory: truncated?"),
]


def _what_it_is(path: Path) -> str:
    """What a file that is not a zip archive is, in a few words, from its first bytes."""
    with open(path, "rb") as fh:
        head = fh.read(64)
    if not head:
        return "an empty file"
    for magic, words in SIGNATURES:
        if head.lstrip().startswith(magic):
            return words
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError as exc:  # text, if only a character is cut at the 64th byte
        text = head[: exc.start].decode("utf-8") if exc.start >= len(head) - 3 else "\0"
    if any(c < " " and c not in "\t\n\r\f" for c in text):
        return "not a zip archive: corrupt or of another format"
    return "text, not a zip archive"


def _check_members(path: Path, infos: list[zipfile.ZipInfo]) -> None:
    if not infos:
        raise RunFileError(f"{path}: not a .npz run file (an empty archive)")
    if len(infos) > MAX_MEMBERS:
        raise RunFileError(f"{path}: {len(infos)} members; a run file has at most {MAX_MEMBERS}")
    seen: set[str] = set()
    declared = 0
    for info in infos:
        name = info.filename
        if not name.endswith(".npy") or "/" in name:
            raise RunFileError(f"{path}: member {name[:80]!r} is not an array (.npy)")
        if name in seen:
            raise RunFileError(f"{path}: member {name[:80]!r} appears twice")
        seen.add(name)
        if info.flag_bits & 0x1:
            raise RunFileError(f"{path}: member {name[:80]!r} is encrypted")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise RunFileError(f"{path}: member {name[:80]!r} uses an unsupported compression")
        declared += info.file_size
    limit = memory_limit()
    if declared > limit:
        raise RunFileError(
            f"{path}: its members expand to {declared} bytes, more than the memory limit of "
            f"{limit} bytes (a zip bomb?)"
        )


def _header(path: Path, zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> tuple:
    """(shape, dtype, bytes) from a member's .npy header, consistent with its size."""
    key = info.filename[:-4]
    with zf.open(info) as fh:
        try:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
            else:
                raise ValueError(f"unsupported .npy version {version}")
        except ValueError as exc:
            raise RunFileError(f"{path}: array {key!r} has a bad .npy header ({exc})") from None
        header_len = fh.tell()
    if dtype.hasobject:
        raise RunFileError(
            f"{path}: array {key!r} holds Python objects (a pickle); run files hold numbers and "
            "text only, and pickles are never loaded"
        )
    if dtype.fields is not None or dtype.subdtype is not None:
        raise RunFileError(f"{path}: array {key!r} has a structured dtype {dtype}")
    nbytes = math.prod(int(n) for n in shape) * dtype.itemsize
    held = info.file_size - header_len
    if nbytes != held:
        raise RunFileError(
            f"{path}: array {key!r} declares shape {tuple(shape)} of {dtype} ({nbytes} bytes) "
            f"but holds {held} bytes (truncated or corrupt)"
        )
    return shape, dtype, nbytes


def check_run_arrays(
    arrays: Mapping[str, np.ndarray], where: str = "run", nv: int | None = None
) -> dict[str, np.ndarray]:
    """Check the arrays of a run against :data:`RUN_SCHEMA`; return them, converted.

    Float arrays come back as float64 (integer arrays are converted: an integer time or
    angle is a number; booleans, complex numbers, strings and objects are refused), integer
    arrays as int64, text as 0-d ``str`` arrays. Shapes must agree with ``t`` (N samples,
    at least 2: a run has a start and an end) and ``q`` (``nv`` columns if given, else
    1..:data:`MAX_JOINTS`); ``t`` must be finite and strictly increasing. Keys outside the
    schema and the logs are passed through unchecked beyond their dtype.

    Raises:
        RunFileError: names ``where`` and the offending array.
    """
    out = dict(arrays)
    dims: dict[str, int] = {}
    if "t" in arrays:
        t = np.asarray(arrays["t"])
        if t.ndim != 1 or t.shape[0] < 2:
            raise RunFileError(
                f"{where}: array 't' must have shape (N,) with N >= 2 (a run's start and end), "
                f"got {t.shape}"
            )
        dims["N"] = t.shape[0]
    if "q" in arrays:
        q = np.asarray(arrays["q"])
        if nv is not None and (q.ndim != 2 or q.shape[1] != nv):
            raise RunFileError(f"{where}: array 'q' must have shape (N, {nv}), got {q.shape}")
        if q.ndim != 2 or not 1 <= q.shape[1] <= MAX_JOINTS:
            raise RunFileError(
                f"{where}: array 'q' must have shape (N, nv) with 1 <= nv <= {MAX_JOINTS}, "
                f"got {q.shape}"
            )
        dims["nv"] = q.shape[1]
    for key, a in arrays.items():
        if key in RUN_SCHEMA:
            out[key] = check_array(np.asarray(a), RUN_SCHEMA[key], key, dims, where)
        elif key.startswith(LOG_PREFIX):
            a = np.asarray(a)
            if not 1 <= a.ndim <= 3:
                raise RunFileError(f"{where}: array {key!r} must be (N,), (N, m) or (N, m, p)")
            values = "finite" if key in _package_logs() else "nan_ok"
            spec = ArraySpec(("N",) + ("k",) * (a.ndim - 1), values=values)
            out[key] = check_array(a, spec, key, dims, where)
        else:
            out[key] = check_dtype(np.asarray(a), "any", key, where)
    if "q_lower" in out and "q_upper" in out:
        bad = np.flatnonzero(~(out["q_lower"] <= out["q_upper"]))  # equal: "not given"
        if bad.size:
            j = int(bad[0])
            raise RunFileError(
                f"{where}: arrays 'q_lower' and 'q_upper': joint {j + 1}'s lower limit "
                f"{out['q_lower'][j]:g} is above its upper {out['q_upper'][j]:g}"
            )
    if "t" in out and out["t"].size > 1:
        dt = np.diff(out["t"])
        if not np.all(dt > 0):
            k = int(np.argmax(~(dt > 0)))
            raise RunFileError(
                f"{where}: array 't' must be strictly increasing; t[{k + 1}] = "
                f"{out['t'][k + 1]:g} s follows t[{k}] = {out['t'][k]:g} s"
            )
    return out


def check_replay_frames(
    t: np.ndarray, speed: float = 1.0, fps: int = REPLAY_FPS, what: str = "the replay"
) -> int:
    """Frames of a replay of the times ``t`` at ``speed``; refuse one that would not fit in memory.

    The replay (scara.replay) makes ``duration / speed * fps + 1`` frames of
    :data:`REPLAY_FRAME_BYTES` each. Call it before building the scene.

    Raises:
        ResourceError: with the estimate and the limit (``what`` starts the message).
        InputError: ``speed`` or ``fps`` not a finite number > 0.
    """
    from scara.core.validate import as_scalar

    speed = as_scalar(speed, "speed", positive=True)
    fps_v = as_scalar(fps, "fps", positive=True)
    t = np.asarray(t, dtype=float)
    span = float(t[-1] - t[0]) if t.size else 0.0
    frames = span / speed * fps_v + 1.0
    check_memory(
        frames * REPLAY_FRAME_BYTES,
        f"{what} {span:g} s; its replay at speed {speed:g} ({frames:.3g} frames at {fps_v:g}/s)",
    )
    return max(2, int(frames))
