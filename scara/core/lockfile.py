"""The lock of an output folder: an exclusive ``flock`` on a lock file beside it.

The lock file is created with ``O_CREAT | O_EXCL | O_NOFOLLOW``; one that a killed run
left is reopened with ``O_NOFOLLOW`` only when it is a lone regular file (one link) that
holds nothing but a pid, as this module writes. A symbolic link in its place (to a file of
the user's, which opening it would truncate) and any other file are refused, one line each,
and left as they are. The holder writes its pid into the file, for the message of a second
run that finds the folder locked, and removes the file before it unlocks.

A forked child (a worker) closes its copies of the lock descriptors, so that the lock ends
with the process that took it.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
from pathlib import Path

from scara.core import io
from scara.core.errors import OutputError

_HELD: set[int] = set()  # lock descriptors of this process
_MOST = 32  # [bytes] a lock file holds a pid and a newline


def _forget_locks_in_child() -> None:
    """A forked child (a worker) closes its copies: the lock then ends with the parent alone."""
    for fd in _HELD:
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_locks_in_child)


def _open(out: str | Path, path: Path) -> int:
    """The lock file ``path``, created with O_EXCL, or the one a killed run left, never
    through a symbolic link. FileNotFoundError: it was removed meanwhile (try again)."""
    flags = os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        return os.open(path, flags | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        st = os.lstat(path)
    except OSError as exc:
        raise OutputError(f"cannot write the output folder {out}: {exc.strerror}") from None
    if stat.S_ISLNK(st.st_mode):
        raise io.link_refused(path)
    if stat.S_ISREG(st.st_mode) and st.st_nlink == 1 and st.st_size <= _MOST:
        try:
            fd = os.open(path, flags)
        except FileNotFoundError:
            raise
        except OSError as exc:
            if exc.errno == errno.ELOOP:  # made a link since the lstat
                raise io.link_refused(path) from None
            raise OutputError(f"cannot write the output folder {out}: {exc.strerror}") from None
        text = os.pread(fd, _MOST, 0).decode("ascii", "replace").strip()
        if os.path.samestat(os.fstat(fd), st) and (text == "" or text.isdigit()):
            return fd
        os.close(fd)
    raise OutputError(
        f"cannot lock the output folder {out}: {path} is not a lock file of scara (one holds "
        "only a pid); move it away, or choose another --out"
    )


def acquire(out: str | Path, path: Path) -> int:
    """An exclusive non-blocking flock on the lock file ``path`` of the folder ``out``; its
    descriptor, for :func:`release`.

    Raises:
        OutputError: another run holds the lock (one line naming ``out`` and the holder's
            pid when it has written it), ``path`` is a symbolic link or not a lock file, or
            it cannot be created.
    """
    for _ in range(20):
        try:
            fd = _open(out, path)
        except FileNotFoundError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.pread(fd, _MOST, 0).decode("ascii", "replace").strip()
            except OSError:
                holder = ""
            os.close(fd)
            who = f" (pid {holder})" if holder.isdigit() else ""
            raise OutputError(
                f"output folder {out} is being written by another scara run{who}; "
                "wait for it to end or choose another --out"
            ) from None
        try:  # the holder before us may have removed the file: lock the one that is there
            same = os.path.samestat(os.fstat(fd), os.lstat(path))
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


def release(fd: int, path: Path) -> None:
    """Remove the lock file ``path`` (if it is still the one locked) and unlock ``fd``."""
    _HELD.discard(fd)
    with contextlib.suppress(OSError):
        if os.path.samestat(os.fstat(fd), os.lstat(path)):
            os.unlink(path)  # while still holding it
    with contextlib.suppress(OSError):
        fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)
