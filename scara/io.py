"""Atomic file writes and run files (.npz) with checked keys."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from scara.errors import RunFileError, ScaraError


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise ScaraError(f"cannot write {path}: {exc.strerror or exc}") from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path: Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def write_json(path: Path, obj: Any) -> Path:
    return write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def save_npz(path: Path, arrays: Mapping[str, Any]) -> Path:
    """Write arrays to ``path`` (.npz) atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{k: np.asarray(v) for k, v in arrays.items()})  # type: ignore[arg-type]
    return path


def load_npz(path: str | Path, required: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Read a run file; raise :class:`RunFileError` if it is not one (missing keys, bad file)."""
    path = Path(path)
    if not path.is_file():
        raise RunFileError(f"{path}: file not found")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError) as exc:
        raise RunFileError(f"{path}: not a .npz run file ({exc})") from None
    missing = [k for k in required if k not in arrays]
    if missing:
        raise RunFileError(f"{path}: not a run of this package, missing arrays {missing}")
    n = arrays["t"].shape[0] if "t" in arrays else None
    for k in required:
        a = arrays[k]
        if n is not None and a.ndim == 2 and a.shape[0] != n:
            raise RunFileError(f"{path}: array {k!r} has {a.shape[0]} rows, t has {n}")
    return arrays
