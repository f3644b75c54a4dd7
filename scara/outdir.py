"""Output folders: refused when they hold other files, locked while written, swapped atomically.

A result is built in a hidden sibling folder ``.scara-tmp.<name>.<random>`` that carries
the marker file ``.scara-output`` from its first moment. When every file is written the
marker is marked complete and the folder takes the place of ``<name>``:

* with Linux ``renameat2(RENAME_EXCHANGE)`` the two folders swap names in one step, so
  ``<name>`` always holds a complete result; the old one (now under the hidden name) is
  deleted last;
* elsewhere the old folder is moved aside to ``.scara-old.<name>.<random>``, the new one is
  moved in, and the old one is deleted. A kill between the two moves leaves ``<name>``
  missing: the next run restores the moved-aside old result.

The next run on the same folder removes the leftovers of an interrupted one: hidden
siblings named with this module's prefixes for exactly that ``<name>`` that carry the marker
(or are empty); nothing else is ever deleted. While a result is built, an exclusive
``flock`` on ``.scara-lock.<name>`` beside it keeps a second run on the same folder out.

A target that would hold the user's other files is refused whatever the options: the
current folder or one of its parents, the home folder or one of its parents, ``/``, a file,
and any non-empty folder without the marker. ``overwrite`` replaces only a folder that
carries the marker.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import os
import re
import secrets
import shutil
import signal
import stat
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from scara.errors import OutputError

MARKER = ".scara-output"  # in every result folder: {"tool": "scara", "kind", "version", "complete"}
_TMP, _OLD, _LOCK = ".scara-tmp.", ".scara-old.", ".scara-lock."
DISK_FULL = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}
_AT_FDCWD, _RENAME_EXCHANGE = -100, 2


def _version() -> str:
    from scara import __version__

    return __version__


def _test_hook(point: str) -> None:
    """Tests only: ``SCARA_TEST_KILL_AT=<point>`` kills this process there with SIGKILL."""
    if os.environ.get("SCARA_TEST_KILL_AT") == point:
        os.kill(os.getpid(), signal.SIGKILL)


# ---------------------------------------------------------------- checks (no file changed)


def resolve_target(out: str | Path) -> Path:
    """The absolute, symlink-free path of ``out``; refuse the folders that hold other files."""
    text = os.fspath(out)
    if not text.strip():
        raise OutputError("the output folder is an empty name; give a folder with --out")
    target = Path(os.path.realpath(text))
    cwd = Path(os.path.realpath(os.getcwd()))
    if target == Path(target.anchor):
        raise OutputError(f"refusing to write a result to {out}: it is the filesystem root")
    if target == cwd:
        raise OutputError(f"refusing to write a result to {out}: it is the current folder")
    if target in cwd.parents:
        raise OutputError(f"refusing to write a result to {out}: it contains the current folder")
    try:
        home = Path(os.path.realpath(Path.home()))
    except (RuntimeError, KeyError):  # no HOME and no password entry
        home = None
    if home is not None and (target == home or target in home.parents):
        what = "the home folder" if target == home else "a parent of the home folder"
        raise OutputError(f"refusing to write a result to {out}: it is {what}")
    return target


def read_marker(folder: Path) -> dict[str, Any] | None:
    """The marker of a result folder, or None when ``folder`` is not a result of this toolkit."""
    try:
        if folder.is_symlink() or not folder.is_dir():
            return None
        if not stat.S_ISREG(os.lstat(folder / MARKER).st_mode):  # a link to another's marker
            return None
        data = json.loads((folder / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("tool") == "scara" else None


def check_target(out: str | Path, target: Path, overwrite: bool) -> bool:
    """Refuse ``target`` unless it is absent, empty, or (with ``overwrite``) a marked result.

    Returns True when a previous result is there (to be replaced).
    """
    if not os.path.lexists(target):
        return False
    if not target.is_dir():
        raise OutputError(f"output folder {out} is a file, not a folder; choose another --out")
    try:
        empty = not any(os.scandir(target))
    except OSError as exc:
        raise OutputError(f"cannot read the output folder {out}: {exc.strerror}") from None
    if empty:
        return False
    if read_marker(target) is None:
        raise OutputError(
            f"output folder {out} is not empty and is not a result of scara (no {MARKER} "
            "marker); refusing to replace it, choose another --out"
        )
    if not overwrite:
        raise OutputError(
            f"output folder {out} exists and is not empty; pass --overwrite to replace it, "
            "or choose another --out"
        )
    return True


# ---------------------------------------------------------------- lock


_HELD: set[int] = set()  # lock descriptors of this process


def _forget_locks_in_child() -> None:
    """A forked child (a worker) closes its copies: the lock then ends with the parent alone."""
    for fd in _HELD:
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_locks_in_child)


def _lock(out: str | Path, target: Path) -> int:
    """An exclusive non-blocking flock on ``.scara-lock.<name>`` beside ``target``."""
    path = target.parent / f"{_LOCK}{target.name}"
    for _ in range(20):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise OutputError(f"cannot write the output folder {out}: {exc.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            except OSError:
                holder = ""
            os.close(fd)
            who = f" (pid {holder})" if holder.isdigit() else ""
            raise OutputError(
                f"output folder {out} is being written by another scara run{who}; "
                "wait for it to end or choose another --out"
            ) from None
        try:  # the holder before us may have removed the file: lock the one that is there
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            _HELD.add(fd)
            return fd
        os.close(fd)
    raise OutputError(f"cannot lock the output folder {out}: the lock file keeps changing")


def _unlock(fd: int, target: Path) -> None:
    _HELD.discard(fd)
    with contextlib.suppress(OSError):
        os.unlink(target.parent / f"{_LOCK}{target.name}")  # while still holding it
    with contextlib.suppress(OSError):
        fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


# ---------------------------------------------------------------- leftovers and removal


def _siblings(target: Path, prefix: str) -> list[Path]:
    """Hidden folders ``<prefix><name>.<8 chars>`` beside ``target`` (for exactly this name)."""
    pattern = re.compile(re.escape(f"{prefix}{target.name}.") + r"[A-Za-z0-9_]{8}")
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return []
    return [
        Path(e.path)
        for e in entries
        if pattern.fullmatch(e.name) and e.is_dir(follow_symlinks=False)
    ]


def _ours(folder: Path) -> bool:
    """A leftover this module may delete: it carries the marker, or it is empty."""
    if read_marker(folder) is not None:
        return True
    try:
        return not any(os.scandir(folder))
    except OSError:
        return False


def _remove(folder: Path, hook: bool = False) -> None:
    """Delete a result folder, its marker last (an interrupted delete is still recognised)."""
    entries = sorted(os.scandir(folder), key=lambda e: e.name)
    for i, entry in enumerate(e for e in entries if e.name != MARKER):
        if hook and i == 1:
            _test_hook("during_delete")
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path)
        else:
            os.unlink(entry.path)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(folder / MARKER)
    os.rmdir(folder)


def recover(target: Path) -> None:
    """Undo an interrupted replacement: restore a moved-aside old result if ``target`` is
    missing, then delete every leftover of ours beside ``target``. Call with the lock held."""
    olds = [p for p in _siblings(target, _OLD) if (read_marker(p) or {}).get("complete")]
    if not os.path.lexists(target) and olds:
        newest = max(olds, key=lambda p: p.stat().st_mtime)
        os.rename(newest, target)
    for leftover in _siblings(target, _TMP) + _siblings(target, _OLD):
        if _ours(leftover):
            with contextlib.suppress(OSError):
                _remove(leftover)


# ---------------------------------------------------------------- the swap


_RENAMEAT2: Any = None


def _exchange(a: Path, b: Path) -> bool:
    """Swap the names of ``a`` and ``b`` atomically (Linux renameat2); False if unsupported."""
    global _RENAMEAT2
    if not sys.platform.startswith("linux") or os.environ.get("SCARA_TEST_NO_RENAMEAT2"):
        return False
    if _RENAMEAT2 is None:
        try:
            fn = ctypes.CDLL(None, use_errno=True).renameat2  # glibc >= 2.28
        except (OSError, AttributeError):
            _RENAMEAT2 = False
            return False
        fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
        fn.restype = ctypes.c_int
        _RENAMEAT2 = fn
    if _RENAMEAT2 is False:
        return False
    rc = _RENAMEAT2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):  # kernel or filesystem lacks it
        return False
    raise OSError(err, os.strerror(err), os.fspath(b))


def exchange_supported(folder: Path) -> bool:
    """Whether the atomic exchange works in ``folder`` (else the move-aside fallback is used)."""
    a, b = (folder / f".scara-probe.{secrets.token_hex(4)}" for _ in range(2))
    os.mkdir(a)
    os.mkdir(b)
    try:
        return _exchange(a, b)
    finally:
        os.rmdir(a)
        os.rmdir(b)


def _swap_in(work: Path, target: Path) -> None:
    """Put the complete result ``work`` at ``target``; the old result is deleted last."""
    if not os.path.lexists(target):
        os.rename(work, target)
        return
    if _exchange(work, target):  # target now holds the new result, work the old one
        _test_hook("after_swap")
        with contextlib.suppress(OSError):  # what is left of the old one goes at the next run
            _remove(work, hook=True)
        return
    aside = target.parent / f"{_OLD}{target.name}.{secrets.token_hex(4)}"
    os.rename(target, aside)
    try:
        _test_hook("after_aside")
        os.rename(work, target)
    except BaseException:  # an error or an interrupt between the two moves: put the old back
        os.rename(aside, target)
        raise
    _test_hook("after_swap")
    trash = target.parent / f"{_TMP}{target.name}.{secrets.token_hex(4)}"
    with contextlib.suppress(OSError):
        os.rename(aside, trash)  # from here on a leftover is garbage, never restored
        _remove(trash, hook=True)


def _write_marker(folder: Path, kind: str, complete: bool) -> None:
    text = json.dumps({"tool": "scara", "kind": kind, "version": _version(), "complete": complete})
    tmp = folder / f"{MARKER}.tmp"
    tmp.write_text(text + "\n", encoding="utf-8")
    os.replace(tmp, folder / MARKER)


def _new_work_folder(target: Path, kind: str) -> Path:
    for _ in range(100):
        work = target.parent / f"{_TMP}{target.name}.{secrets.token_hex(4)}"
        try:
            os.mkdir(work, 0o777)  # the umask applies, as for any folder the user makes
        except FileExistsError:
            continue
        try:
            _write_marker(work, kind, complete=False)
        except BaseException:
            shutil.rmtree(work, ignore_errors=True)
            raise
        return work
    raise OutputError(f"cannot create a build folder beside {target}")  # pragma: no cover


# ---------------------------------------------------------------- the one entry point


def _file_in_the_way(folder: Path) -> Path | None:
    """The nearest of ``folder`` and its parents that exists, if it is not a folder (``out``
    inside a file: its mkdir says only "File exists" or "Not a directory")."""
    for p in (folder, *folder.parents):
        if os.path.lexists(p):
            return None if p.is_dir() else p
    return None


@contextlib.contextmanager
def locked(out: str | Path) -> Iterator[Path]:
    """Resolve ``out`` (refusing a file or others' folder), lock it and tidy the leftovers of
    an interrupted run; yield its absolute path while the lock is held."""
    target = resolve_target(out)
    check_target(out, target, overwrite=True)  # refuse a file or others' folder before anything
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        blocker = _file_in_the_way(target.parent)
        why = f"{blocker} is a file, not a folder" if blocker else exc.strerror
        raise OutputError(f"cannot write the output folder {out}: {why}") from None
    fd = _lock(out, target)
    try:
        try:
            recover(target)
        except OSError as exc:
            raise OutputError(f"cannot tidy the output folder {out}: {exc.strerror}") from None
        yield target
    finally:
        _unlock(fd, target)


@contextlib.contextmanager
def building(out: str | Path, target: Path, kind: str, had_old: bool) -> Iterator[Path]:
    """With ``target`` locked (:func:`locked`): yield an empty hidden build folder beside it
    and on success swap it in. On any error (or interrupt) the build folder is deleted and a
    previous result under ``out`` is left as it was; a full disk is an :class:`OutputError`."""
    work: Path | None = None
    try:
        work = _new_work_folder(target, kind)
        yield work
        _write_marker(work, kind, complete=True)
        _test_hook("before_swap")
        _swap_in(work, target)
        work = None
    except OSError as exc:
        if exc.errno in DISK_FULL or _within(exc.filename, target.parent):
            raise _output_error(out, exc, had_old) from None
        raise
    finally:
        if work is not None and os.path.lexists(work):
            with contextlib.suppress(OSError):
                _remove(work)


@contextlib.contextmanager
def replacing(out: str | Path, overwrite: bool = False, kind: str = "study") -> Iterator[Path]:
    """Lock ``out``, yield an empty hidden build folder beside it, and on success swap it in.

    On any error (or interrupt) the build folder is deleted and a previous result under
    ``out`` is left as it was; a full disk is reported as :class:`OutputError`.
    """
    with locked(out) as target:
        had_old = check_target(out, target, overwrite)
        with building(out, target, kind, had_old) as work:
            yield work


def _within(filename: object, folder: Path) -> bool:
    if not isinstance(filename, str | bytes | os.PathLike):
        return False
    path = Path(os.path.realpath(os.fsdecode(filename)))
    return path == folder or folder in path.parents


def _output_error(out: str | Path, exc: OSError, had_old: bool) -> OutputError:
    where = f" ({exc.filename})" if exc.filename else ""
    kept = "; the previous result is unchanged" if had_old else ""
    if exc.errno in DISK_FULL:
        return OutputError(
            f"cannot write the output folder {out}: the disk is full or the file size limit was "
            f"reached ({exc.strerror}{where}); the partial output was removed{kept}"
        )
    return OutputError(
        f"cannot write the output folder {out}: {exc.strerror or exc}{where}; "
        f"the partial output was removed{kept}"
    )
