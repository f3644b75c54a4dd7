"""The list of what the package wrote into a result folder, and the check that it holds nothing else.

When a result is complete, ``.scara-files`` beside its marker lists every regular file
of it (relative path, size in bytes and SHA-256) and every sub-folder. A folder is then
replaced (:mod:`scara.outdir`) only when its tree is exactly that list, less any file the
user deleted: a file or a folder the user added, a file changed since it was written, a
symbolic link or a special file is the user's, and the replacement is refused naming the
first of them in sorted order (each folder's entries by name, a folder before what it
holds).

Sizes and hashes, not sizes alone: a file edited in place (a note added to ``report.md``,
a figure redrawn) often keeps its size, and it is then the user's work as much as a new
file is. The hashes cost one read of the folder when it is written (its files are still
in the page cache) and one when it is replaced, about 1 s per GB; sizes are compared
first, so a changed size is found without reading.

A folder written by an older version, without the list, cannot be told apart from one
into which the user put files of their own: it is refused unless it holds nothing but its
marker (move it away, or delete it, by hand once).
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scara.core import io

MARKER = ".scara-output"  # in every result folder: {"tool": "scara", "kind", "version", "complete"}
MANIFEST = ".scara-files"  # {"tool": "scara", "files": {path: {"size", "sha256"}}, "folders"}
_CHUNK = 1 << 20  # [bytes] read at a time when hashing


@dataclass(frozen=True)
class Foreign:
    """The first entry of a folder that the package did not write there, as it was written.

    Attributes:
        path: relative to the folder, ``/``-separated.
        why: "added" (not in the list: a file, a folder, a link or a special file),
            "changed" (a listed file whose size or SHA-256 differs), or "unlisted" (the
            folder has no list of its files: written by an older version).
        kind: "file", "folder", "link" or "special".
    """

    path: str
    why: str
    kind: str


def _kind(mode: int) -> str:
    if stat.S_ISREG(mode):
        return "file"
    if stat.S_ISDIR(mode):
        return "folder"
    return "link" if stat.S_ISLNK(mode) else "special"


def _entries(folder: Path, descend: Any = None) -> list[tuple[str, str, int]]:
    """(relative path, kind, size) of everything under ``folder`` but its top-level marker
    and list, never following a link; sub-folders are entered only if ``descend(path)``."""
    found: list[tuple[str, str, int]] = []
    todo = [""]
    while todo:
        rel = todo.pop()
        with os.scandir(folder / rel if rel else folder) as it:
            for entry in it:
                path = f"{rel}/{entry.name}" if rel else entry.name
                if not rel and entry.name in (MARKER, MANIFEST):
                    continue
                st = entry.stat(follow_symlinks=False)
                kind = _kind(st.st_mode)
                found.append((path, kind, st.st_size))
                if kind == "folder" and (descend is None or descend(path)):
                    todo.append(path)
    return sorted(found, key=lambda e: e[0].split("/"))


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    with os.fdopen(fd, "rb") as f:
        while chunk := f.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def write(folder: Path) -> None:
    """List every file and sub-folder of ``folder`` (a result the package just wrote) in
    ``folder/.scara-files``; links and special files are left out (so they count as the
    user's). Written atomically, never through a symbolic link (:func:`scara.io.write_new`)."""
    files: dict[str, dict[str, Any]] = {}
    folders: list[str] = []
    for path, kind, size in _entries(folder):
        if kind == "file":
            files[path] = {"size": size, "sha256": _sha256(folder / path)}
        elif kind == "folder":
            folders.append(path)
    text = json.dumps({"tool": "scara", "files": files, "folders": folders}, indent=1)
    io.write_new(folder, MANIFEST, text + "\n")


def read(folder: Path) -> dict[str, Any] | None:
    """The list of ``folder``'s files, or None when it has none (or one that is not ours: a
    link, unreadable or malformed)."""
    try:
        fd = os.open(folder / MANIFEST, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                return None
            data = json.loads(f.read().decode("utf-8"))
    except (OSError, ValueError):
        return None
    ok = (
        isinstance(data, dict)
        and data.get("tool") == "scara"
        and isinstance(data.get("files"), dict)
        and all(isinstance(v, dict) for v in data["files"].values())
        and isinstance(data.get("folders"), list)
    )
    return data if ok else None


def first_foreign(folder: Path) -> Foreign | None:
    """The first entry (in sorted order) of ``folder`` that the package did not write there
    as it is now, or None when the folder holds only the files of its list (see the module
    docstring). A folder of the user's is reported, not entered.

    Raises:
        OSError: ``folder`` or one of its sub-folders cannot be read.
    """
    listed = read(folder)
    if listed is None:
        entries = _entries(folder, descend=lambda p: False)
        return Foreign(entries[0][0], "unlisted", entries[0][1]) if entries else None
    files, folders = listed["files"], set(listed["folders"])
    for path, kind, size in _entries(folder, descend=folders.__contains__):
        if kind == "folder" and path in folders:
            continue
        if kind != "file" or path not in files:
            return Foreign(path, "added", kind)
        if size != files[path].get("size") or _sha256(folder / path) != files[path].get("sha256"):
            return Foreign(path, "changed", kind)
    return None
