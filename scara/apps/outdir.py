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
For a name so long that a sibling's would pass NAME_MAX (255 bytes), ``<name>`` in the
siblings' names is its head and a hash of it (:func:`sibling`).

None of these is ever created or written through a symbolic link: the lock file is created
with ``O_CREAT | O_EXCL | O_NOFOLLOW`` (one left by a killed run is reopened with
``O_NOFOLLOW`` after checking it is a lone regular file holding a pid), the hidden folders
with ``mkdir`` (which never follows a link) under names checked to be free, and the marker
and the list of files inside them with :func:`scara.io.write_new`. A link in the place of
any of them is a one-line :class:`OutputError` naming it, and nothing is written.

A target that would hold the user's other files is refused whatever the options: the
current folder or one of its parents, the home folder or one of its parents, ``/``, a file,
and any non-empty folder without the marker. ``overwrite`` replaces only a folder that
carries the marker and holds nothing but the files of its list (:mod:`scara.manifest`:
written when the result was complete; a file the user added or changed is refused, and so
is a folder of an older version, which has no list).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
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

from scara.core import io, lockfile, manifest
from scara.core.errors import OutputError
from scara.core.manifest import MARKER

_TMP, _OLD, _LOCK = ".scara-tmp.", ".scara-old.", ".scara-lock."
_STEM_MAX = 235  # [bytes] NAME_MAX (255) less ".scara-tmp." and ".<8 chars>" around the name
DISK_FULL = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}
_AT_FDCWD, _RENAME_EXCHANGE = -100, 2


def _version() -> str:
    from scara.core.version import __version__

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
    cwd = _cwd(out)
    target = Path(os.path.realpath(text))
    if target == Path(target.anchor):
        raise OutputError(f"refusing to write a result to {out}: it is the filesystem root")
    if target == cwd:
        raise OutputError(f"refusing to write a result to {out}: it is the current folder")
    if cwd is not None and target in cwd.parents:
        raise OutputError(f"refusing to write a result to {out}: it contains the current folder")
    try:
        home = Path(os.path.realpath(Path.home()))
    except (RuntimeError, KeyError):  # no HOME and no password entry
        home = None
    if home is not None and (target == home or target in home.parents):
        what = "the home folder" if target == home else "a parent of the home folder"
        raise OutputError(f"refusing to write a result to {out}: it is {what}")
    return target


def _cwd(out: str | Path) -> Path | None:
    """The current folder, or None when it was deleted and ``out`` is absolute (a relative
    ``out`` then has no folder to be relative to: refused, naming the deleted folder)."""
    try:
        return Path(os.path.realpath(os.getcwd()))
    except FileNotFoundError:
        if os.path.isabs(out):
            return None
    try:  # Linux names the deleted folder; elsewhere the shell's $PWD may
        where = " " + os.readlink("/proc/self/cwd").removesuffix(" (deleted)")
    except OSError:
        pwd = os.environ.get("PWD", "")
        where = f" {pwd}" if pwd and not os.path.isdir(pwd) else ""
    raise OutputError(
        f"cannot write the output folder {out}: the current folder{where} no longer exists "
        "(it was deleted); change to an existing folder, or give an absolute --out"
    )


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
    """Refuse ``target`` unless it is absent, empty, or (with ``overwrite``) a marked result
    that holds nothing but the files of its list (:func:`check_replaceable`).

    Returns True when a previous result is there (to be replaced).
    """
    if not _refuse_others(out, target):
        return False
    if not overwrite:
        raise OutputError(
            f"output folder {out} exists and is not empty; pass --overwrite to replace it, "
            "or choose another --out"
        )
    check_replaceable(out, target)
    return True


def _refuse_others(out: str | Path, target: Path) -> bool:
    """Refuse a file or a non-empty folder without the marker; True if a result is there."""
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
    return True


def check_replaceable(out: str | Path, target: Path) -> None:
    """Refuse to replace the result ``target`` when it holds a file or folder the package did
    not write there, or a file changed since (:func:`scara.manifest.first_foreign`), naming
    the first in sorted order; a result of an older version, which has no list of its
    files, is refused unless it holds nothing but its marker (the safe side: its files
    cannot be told from the user's)."""
    try:
        found = manifest.first_foreign(target)
    except OSError as exc:
        where = f" ({exc.filename})" if exc.filename else ""
        raise OutputError(f"cannot read the output folder {out}: {exc.strerror}{where}") from None
    if found is None:
        return
    shown = found.path + ("/" if found.kind == "folder" else "")
    if found.why == "unlisted":
        raise OutputError(
            f"output folder {out} has no list of the files scara wrote there (a result of an "
            f"older version), so they cannot be told from yours (it holds {shown}); refusing to "
            "replace it: move the folder away or delete it yourself, or choose another --out"
        )
    what = {"link": " (a symbolic link)", "special": " (a special file)"}.get(found.kind, "")
    why = "changed since scara wrote it" if found.why == "changed" else "which scara did not write"
    raise OutputError(
        f"output folder {out} holds {shown}{what}, {why}; refusing to replace the folder: "
        f"move {shown} out of it first, or choose another --out"
    )


# ---------------------------------------------------------------- lock


def _lock(out: str | Path, target: Path) -> int:
    """An exclusive flock on ``.scara-lock.<name>`` beside ``target`` (:mod:`scara.lockfile`)."""
    return lockfile.acquire(out, sibling(target, _LOCK))


def _unlock(fd: int, target: Path) -> None:
    lockfile.release(fd, sibling(target, _LOCK))


# ---------------------------------------------------------------- leftovers and removal


def sibling(target: Path, prefix: str, token: str = "") -> Path:
    """The hidden sibling ``<prefix><name>`` (``.<token>`` after it if given) of ``target``.

    ``<name>`` is ``target``'s name, or for a name longer than 235 bytes its head and a
    hash of the whole (``<head>~<12 hex>``, 235 bytes), so that a sibling's name never
    passes NAME_MAX (255 bytes) for a legal name, with a prefix of up to 20 bytes.
    """
    name = target.name
    raw = os.fsencode(name)
    if len(raw) > _STEM_MAX:
        head = name
        while len(os.fsencode(head)) > _STEM_MAX - 13:
            head = head[:-1]
        name = f"{head}~{hashlib.sha256(raw).hexdigest()[:12]}"
    return target.parent / (f"{prefix}{name}.{token}" if token else f"{prefix}{name}")


def _fresh(target: Path, prefix: str) -> Path:
    """A free ``<prefix><name>.<8 random chars>`` beside ``target``; a link there is refused."""
    for _ in range(100):
        path = sibling(target, prefix, secrets.token_hex(4))
        if not os.path.lexists(path):
            return path
        if os.path.islink(path):
            raise io.link_refused(path)
    raise OutputError(f"cannot name a hidden folder beside {target}")  # pragma: no cover


def _siblings(target: Path, prefix: str) -> list[Path]:
    """Hidden folders ``<prefix><name>.<8 chars>`` beside ``target`` (for exactly this name)."""
    pattern = re.compile(re.escape(f"{sibling(target, prefix).name}.") + r"[A-Za-z0-9_]{8}")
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
    aside = _fresh(target, _OLD)
    os.rename(target, aside)
    try:
        _test_hook("after_aside")
        os.rename(work, target)
    except BaseException:  # an error or an interrupt between the two moves: put the old back
        os.rename(aside, target)
        raise
    _test_hook("after_swap")
    with contextlib.suppress(OSError, OutputError):
        trash = _fresh(target, _TMP)
        os.rename(aside, trash)  # from here on a leftover is garbage, never restored
        _remove(trash, hook=True)


def _write_marker(folder: Path, kind: str, complete: bool) -> None:
    text = json.dumps({"tool": "scara", "kind": kind, "version": _version(), "complete": complete})
    io.write_new(folder, MARKER, text + "\n")


def _new_work_folder(target: Path, kind: str) -> Path:
    for _ in range(100):
        work = sibling(target, _TMP, secrets.token_hex(4))
        try:
            os.mkdir(work, 0o777)  # the umask applies, as for any folder the user makes
        except FileExistsError:
            if os.path.islink(work):
                raise io.link_refused(work) from None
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
    _refuse_others(out, target)  # a file or others' folder, before anything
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
        manifest.write(work)
        _write_marker(work, kind, complete=True)
        _test_hook("before_swap")
        if os.path.lexists(target):  # again: the user may have added a file meanwhile
            check_target(out, target, overwrite=True)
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
