"""Atomic file writes and strict JSON (no ``NaN`` or ``Infinity`` in any JSON output)."""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import stat
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from scara.core.errors import InputError, OutputError, ScaraError


class PathArgumentError(OutputError, InputError):
    """An output path argument that is not a path (both an OutputError and an InputError)."""


def check_path_argument(path: Any, what: str = "path", output: bool = False) -> Path:
    """``path`` (a ``str`` or an ``os.PathLike``) as a Path; refuse anything else.

    Refused: other types (``3``, ``None``, a list), bytes, an empty string and a NUL byte.
    With ``output``, a path ending with a separator (``out/``: a folder, not a file) too.

    Raises:
        InputError: for input paths; :class:`PathArgumentError` (an OutputError and an
            InputError) for output paths.
    """
    error: type[ScaraError] = PathArgumentError if output else InputError
    if isinstance(path, bool) or not isinstance(path, str | os.PathLike):
        raise error(f"{what} must be a path (str or os.PathLike), got {type(path).__name__}")
    try:
        text = os.fspath(path)
    except Exception as exc:  # an os.PathLike whose __fspath__ fails
        raise error(f"{what}: {type(path).__name__}.__fspath__ failed: {exc}") from None
    if not isinstance(text, str):
        raise error(f"{what} must be a text path, got {type(text).__name__}")
    if not text:
        raise error(f"{what} is empty")
    if "\0" in text:
        raise error(f"{what} {text[:80]!r} holds a NUL byte")
    if output and isinstance(path, str) and text.endswith(("/", os.sep)):
        raise PathArgumentError(
            f"cannot write {text}: it ends with a separator (a folder); give the path of a file"
        )
    return Path(text)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    The temporary file is made only once ``path`` is known to name a file (not a folder, a
    device or a pipe), so it is always in ``path``'s own folder.

    Raises:
        OutputError: ``path`` is not a path, ends with a separator, names a folder, a device
            or a pipe, or cannot be written.
    """
    path = _writable_target(check_path_argument(path, "the output path", output=True))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
            raise  # a full disk: the output folder's owner reports it (scara.outdir)
        raise ScaraError(f"cannot write {path}: {exc.strerror or exc}") from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~umask)
        try:
            os.replace(tmp, path)
        except (IsADirectoryError, NotADirectoryError) as exc:  # made a folder meanwhile
            raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def link_refused(path: str | os.PathLike) -> OutputError:
    """The one-line refusal to create or write ``path``, a symbolic link (to a file of the
    user's, perhaps: writing through it would replace that file's content)."""
    return OutputError(
        f"refusing to write {os.fspath(path)}: it is a symbolic link, and scara never writes "
        "through one; remove the link or choose another --out"
    )


def write_new(folder: Path, name: str, text: str) -> None:
    """Write ``text`` to ``folder/name`` atomically and never through a symbolic link.

    ``folder`` is opened with ``O_NOFOLLOW``; the text goes to ``name.tmp`` created with
    ``O_CREAT | O_EXCL | O_NOFOLLOW`` inside it (a leftover regular file of an interrupted
    write is removed first), which is then renamed onto ``name``.

    Raises:
        OutputError: ``folder``, ``name`` or ``name.tmp`` is a symbolic link (nothing is
            written).
        OSError: anything else (a full disk), for the output folder's owner to report.
    """
    flags = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        dir_fd = os.open(folder, flags)
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.ENOTDIR) and os.path.islink(folder):
            raise link_refused(folder) from None
        raise
    tmp = f"{name}.tmp"
    try:
        for where in (name, tmp):
            with contextlib.suppress(FileNotFoundError):
                if stat.S_ISLNK(os.lstat(where, dir_fd=dir_fd).st_mode):
                    raise link_refused(folder / where)
        new = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
        try:
            fd = os.open(tmp, new, 0o666, dir_fd=dir_fd)
        except FileExistsError:  # a regular file (a link was refused above): a leftover
            os.unlink(tmp, dir_fd=dir_fd)
            fd = os.open(tmp, new, 0o666, dir_fd=dir_fd)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
            os.replace(tmp, name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp, dir_fd=dir_fd)
            raise
    finally:
        os.close(dir_fd)


def file_kind(path: Path) -> str:
    """What ``path`` is, through symbolic links: "missing", "folder", "file" (a regular one),
    or in words a special file that must never be read ("a named pipe (FIFO)": reading one
    blocks until a writer comes; "a socket", "a device"). A loop of links, a denied
    permission or a NUL in the name is the OSError or ValueError of ``stat``, for the caller
    to report as what it is rather than as a missing file."""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return "missing"
    if stat.S_ISDIR(mode):
        return "folder"
    if stat.S_ISREG(mode):
        return "file"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "a special file"


def _writable_target(path: Path) -> Path:
    """The regular file to replace for ``path``: a symlink's target; never a device, pipe or
    folder (replacing ``/dev/null`` with a regular file, as root, would break the machine)."""
    if not os.path.lexists(path):
        return path
    real = Path(os.path.realpath(path))
    try:
        mode = os.stat(real).st_mode
    except FileNotFoundError:  # a dangling link: write its target
        return real
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(mode):
        kind = "a folder" if stat.S_ISDIR(mode) else "not a regular file (a device or a pipe)"
        raise OutputError(f"cannot write {path}: it is {kind}; give the path of a file")
    return real


def write_text(path: Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------
# strict JSON

NULL_REASON_SUFFIX = "_null_reason"


def write_json(path: Path, obj: Any) -> Path:
    """Write ``obj`` as strict JSON (RFC 8259: no ``NaN``, ``Infinity``), atomically.

    Convention for values that have no finite value: a non-finite float (Python or NumPy,
    alone or inside a list, tuple or array, at any depth) is written as ``null``; in the
    dict that holds it, a sibling key ``"<key>_null_reason"`` says why, e.g.
    ``"max_joint_error": [0.01, null]`` with ``"max_joint_error_null_reason": "[1] not finite
    (nan)"``, or ``"mean": null`` with ``"mean_null_reason": "not finite (inf)"``. (A
    non-finite value directly inside a top-level list has no dict to carry the reason; it
    is only ``null``.) NumPy scalars and arrays become numbers and lists, paths strings.
    The text is serialised with ``allow_nan=False``, so a value that slipped through raises
    instead of writing invalid JSON.

    Raises:
        ScaraError: a value that is not JSON data (the message names its key).
    """
    clean, _ = json_safe(obj)
    try:
        text = json.dumps(clean, indent=2, sort_keys=False, allow_nan=False)
    except (TypeError, ValueError) as exc:  # pragma: no cover - json_safe leaves none
        raise ScaraError(f"cannot write {path} as strict JSON: {exc}") from None
    return write_text(path, text + "\n")


def json_safe(obj: Any, where: str = "", path: str = "") -> tuple[Any, list[str]]:
    """``obj`` as strict-JSON data and the reasons for the ``null`` it introduced.

    Each reason is ``"<position> not finite (<value>)"`` relative to ``obj``; dicts consume
    their entries' reasons into ``<key>_null_reason`` siblings (see :func:`write_json`).
    ``path`` names ``obj`` in an error message (``gains.kp[2]``); entries extend it.
    """
    name = path or where or "value"
    if obj is None or isinstance(obj, bool | str):
        return obj, []
    if isinstance(obj, np.bool_):
        return bool(obj), []
    if isinstance(obj, int | np.integer):
        return int(obj), []
    if isinstance(obj, float | np.floating):
        v = float(obj)
        return (v, []) if math.isfinite(v) else (None, [f"{where} not finite ({v})".strip()])
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in "biuf":
            raise ScaraError(f"{name}: an array of dtype {obj.dtype} is not JSON data")
        return json_safe(obj.tolist(), where, path)
    if isinstance(obj, Path):
        return str(obj), []
    if isinstance(obj, Mapping):
        out: dict[str, Any] = {}
        for k, v in obj.items():
            key = str(k.item() if isinstance(k, np.generic) else k)
            value, reasons = json_safe(v, "", f"{path}.{key}" if path else key)
            out[key] = value
            if reasons and key + NULL_REASON_SUFFIX not in obj:
                shown = "; ".join(reasons[:5])
                more = f"; and {len(reasons) - 5} more" if len(reasons) > 5 else ""
                out[key + NULL_REASON_SUFFIX] = shown + more
        return out, []
    if isinstance(obj, list | tuple):
        items, reasons = [], []
        for i, v in enumerate(obj):
            value, r = json_safe(v, f"{where}[{i}]", f"{path}[{i}]" if path else "")
            items.append(value)
            reasons.extend(r)
        return items, reasons
    raise ScaraError(f"{name}: {type(obj).__name__} is not JSON data")
