"""Provenance of a study: what ran, on which files, with which libraries, when.

:func:`collect` returns the ``provenance`` object of ``summary.json``: the package version
(``scara.__version__``, the one place it is written), the URDF, study and trajectory files
with their SHA-256, the versions of Python and of the numerical libraries as imported, the
git commit of the checkout the package runs from (with whether tracked files have
uncommitted changes), and the UTC date. A value that cannot be known is ``null`` with a
sibling ``<key>_null_reason`` (the strict-JSON convention of :mod:`scara.io`); finding no
git, or no checkout, is not an error and prints nothing.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from scara.core.version import __version__

GIT_TIMEOUT = 10.0  # [s] per git call; a hung git (a network file system) is a reason, not a hang
LIBRARIES = ("pinocchio", "numpy", "scipy", "numba")  # imported by the study's runs


def collect(
    urdf: str | Path,
    study: str | Path,
    trajectory: str | Path,
    sha256s: dict[str, str] | None = None,
) -> dict[str, Any]:
    """The provenance of a study on these files (each a path that exists). ``sha256s``: the
    digests of the files already read, by key (``"study_file"``, ``"trajectory_file"``,
    ``"urdf"``), so that the record is of the bytes the study used and no file is read again.

    Returns:
        ``{"scara": "0.1.0", "urdf": {"path", "sha256"}, "study_file": {...},
        "trajectory_file": {...}, "python": ..., "pinocchio": ..., "numpy": ...,
        "scipy": ..., "numba": ..., "git": {"commit", "dirty"} or None (with
        ``git_null_reason``), "date_utc": "2026-01-31T12:00:00+00:00"}``.
    """
    known = sha256s or {}
    out: dict[str, Any] = {
        "scara": __version__,
        "urdf": file_record(urdf, known.get("urdf")),
        "study_file": file_record(study, known.get("study_file")),
        "trajectory_file": file_record(trajectory, known.get("trajectory_file")),
        "python": platform.python_version(),
        **library_versions(),
    }
    git, reason = git_state(Path(__file__).resolve().parents[1])  # the package folder
    out["git"] = git
    if git is None:
        out["git_null_reason"] = reason
    out["date_utc"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    return out


def file_record(path: str | Path, digest: str | None = None) -> dict[str, str]:
    """``{"path": absolute path (links kept as given), "sha256": hex digest of the bytes}``
    (``digest``: of the bytes already read, else the file is read for it)."""
    return {"path": os.path.abspath(path), "sha256": digest or sha256(path)}


def sha256(path: str | Path) -> str:
    """Hex SHA-256 of the file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 16), b""):
            h.update(block)
    return h.hexdigest()


def library_versions() -> dict[str, str]:
    """``__version__`` of each module in :data:`LIBRARIES`, as imported in this process."""
    import importlib

    return {name: str(importlib.import_module(name).__version__) for name in LIBRARIES}


def git_state(package_dir: Path) -> tuple[dict[str, Any] | None, str]:
    """The commit of the checkout whose ``scara/`` is ``package_dir``, or None and why.

    Only a checkout that holds the package itself counts: the folder above ``package_dir``
    has ``.git`` and tracks ``scara/__init__.py``. An installed copy (site-packages, even
    inside a checkout's ``.venv``) has no commit. ``dirty`` is True when tracked files
    differ from the commit (untracked files do not count, as with ``git describe --dirty``).
    git's stderr is discarded and every failure becomes the reason.
    """
    top = package_dir.parent
    if not (top / ".git").exists():
        return None, "the package is not run from a git checkout (an installed copy)"
    git = shutil.which("git")
    if git is None:
        return None, "git is not installed"
    try:
        tracked = _git(git, top, "ls-files", "--", f"{package_dir.name}/__init__.py")
        if not tracked:
            return None, f"{top} does not track the package"
        commit = _git(git, top, "rev-parse", "--verify", "HEAD")
        changes = _git(git, top, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError) as exc:
        return None, f"git failed in {top}: {type(exc).__name__}"
    return {"commit": commit, "dirty": bool(changes)}, ""


def _git(git: str, top: Path, *args: str) -> str:
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0", "LC_ALL": "C"}  # status takes no lock
    done = subprocess.run(
        [git, "-C", str(top), *args],
        stdin=subprocess.DEVNULL,
        capture_output=True,  # stderr read and dropped: git's messages never reach the user
        env=env,
        timeout=GIT_TIMEOUT,
        check=True,
        text=True,
    )
    return done.stdout.strip()
