"""Where a campaign's rows live while it runs: a resumable folder beside ``--out``.

While a campaign runs, its rows go in batches to ``.scara-partial.<name>/batches/``: one
Parquet file per flush, each written under a temporary name and renamed into place, so a
kill at any moment leaves whole batches only. The folder also holds the campaign's
fingerprint (``campaign.json``: a hash of everything that decides its rows, and one hash per
part of it, so that a refusal names what changed) and the CLIK references the workers read.
Started again on the same ``--out``, the campaign reads the batches and computes only the
missing (sample, run) pairs; a different campaign is refused (``--overwrite`` starts afresh).
A write that fails (a full disk, a folder deleted meanwhile) is one :class:`OutputError`
naming the file and the cause (:func:`writing`). When every pair is done the rows are
compacted into ``runs.parquet`` of the final result, which replaces ``--out`` atomically
(:func:`scara.outdir.building`); the partial folder is deleted last.

The lock of :func:`scara.outdir.locked` on ``--out`` covers the partial folder too.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from scara.core.errors import OutputError
from scara.core.io import link_refused

PARTIAL = ".scara-partial."
_BATCH = "batch-"


def partial_folder(target: Path) -> Path:
    """The partial folder of the campaign ``target`` (an absolute path): its hidden sibling,
    named within NAME_MAX for any legal name (:func:`scara.outdir.sibling`)."""
    from scara.apps.outdir import sibling

    return sibling(target, PARTIAL)


def fingerprint(parts: Iterable[object]) -> str:
    """A SHA-256 of ``parts``: bytes as they are, paths by their files' contents (``None`` for
    an absent file), anything else by its ``repr``."""
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, Path):
            data = p.read_bytes() if p.is_file() else b"<none>"
        elif isinstance(p, bytes):
            data = p
        else:
            data = repr(p).encode()
        h.update(len(data).to_bytes(8, "little") + data)
    return h.hexdigest()


CAUSES = {
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large (the file size limit was reached)",
    errno.ENOENT: "its folder no longer exists (deleted while the campaign ran?)",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
}


def disk_full(exc: OSError) -> bool:
    """``exc`` says the disk (or the quota, or the file size limit) is full, by its errno or
    only by its text (an ``OSError`` of pyarrow's may say ``[errno 28] No space ...``)."""
    text = str(exc).lower()
    return exc.errno in _FULL or "[errno 28]" in text or "no space left on device" in text


_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


def write_cause(exc: OSError) -> str:
    """The cause of a failed write in words (a full disk: "no space left on device")."""
    if disk_full(exc) and exc.errno not in _FULL:
        return CAUSES[errno.ENOSPC]
    text = " ".join(str(exc).split())
    return CAUSES.get(exc.errno or -1) or exc.strerror or text[:300] or type(exc).__name__


def write_error(path: object, exc: OSError, resumable: bool = False) -> OutputError:
    """One line: the file (``exc``'s own, else ``path``) and the cause; ``resumable``: and
    that the rows already written are kept for the same command to resume from."""
    where = exc.filename if exc.filename is not None else path
    return OutputError(f"cannot write {where}: {write_cause(exc)}{resume_hint(exc, resumable)}")


def resume_hint(exc: OSError | None, resumable: bool = True) -> str:
    """The hint that the rows are kept and the same command resumes (with ``resumable``)."""
    if not resumable:
        return ""
    free = "free some space and " if exc is not None and disk_full(exc) else ""
    return f"; the rows computed so far are kept: {free}run the same command again to resume"


@contextlib.contextmanager
def writing(path: object, resumable: bool = False) -> Iterator[None]:
    """Inside the block an ``OSError`` becomes :func:`write_error` of ``path``."""
    try:
        yield
    except OSError as exc:
        raise write_error(path, exc, resumable) from None


def campaign_parts(cfg: Any) -> dict[str, tuple[str, str]]:
    """name -> (fingerprint, what it is in words) of each part of what decides the campaign's
    rows, all but the number of samples (sample i does not depend on it): the toolkit's
    version, the campaign's seed, uncertainty and saturated_out, the study's dt and payload,
    its ``[control]`` reference, the gains of each CLIK scheme the runs track, the plant and
    sensor options, each run's entry, and the contents of the URDF and of the path file."""
    from dataclasses import replace

    from scara.core.version import __version__
    from scara.model.robot import DEFAULT_URDF

    st, runs = cfg.study, cfg.runs
    urdf, path = Path(st.urdf if st.urdf is not None else DEFAULT_URDF), Path(st.path_file)
    parts: dict[str, tuple[list[Any], str]] = {
        "version": ([__version__], f"the toolkit's version (now {__version__})"),
        "campaign": ([cfg.seed, cfg.uncertainty, cfg.saturated_out],
                     f"the campaign file's seed, [uncertainty] or saturated_out ({cfg.source})"),
        "study": ([st.dt, st.payload], f"the study file's [study] dt or payload ({st.source})"),
        "control": ([st.reference_scheme], "the study file's [control] reference"),
        "plant": ([(r.name, sorted(r.plant.items())) for r in runs],
                  "the plant options (the study file's [plant] or a run's plant)"),
        "sensors": ([(r.name, sorted(r.sensors.items())) for r in runs],
                    "the sensor options (the study file's [sensors] or a run's sensors)"),
        "runs": ([r.name for r in runs], "the campaign's list of runs"),
        "urdf": ([urdf], f"the URDF {urdf}"),
        "path": ([path], f"the path file {path}"),
    }  # fmt: skip
    for ref in sorted({r.reference for r in runs if r.reference is not None}):
        parts[f"clik.{ref}"] = ([sorted(st.clik[ref].items())],
                                f"the study file's [clik.{ref}] gains")  # fmt: skip
    for r in runs:
        entry = replace(r, plant={}, sensors={}, search_path=None)  # where it is: not what
        parts[f"run.{r.name}"] = ([entry], f"run {r.name!r} (its [[runs]] entry)")
    return {name: (fingerprint(values), words) for name, (values, words) in parts.items()}


def campaign_key(cfg: Any, parts: dict[str, tuple[str, str]] | None = None) -> str:
    """The fingerprint of everything that decides the campaign's rows (``parts``, default
    :func:`campaign_parts`)."""
    parts = campaign_parts(cfg) if parts is None else parts
    return fingerprint(sorted((k, h) for k, (h, _) in parts.items()))


class Partial:
    """The rows of an unfinished campaign: ``open`` it, ``rows()`` what is done, ``add`` as
    results arrive (flushed by count or time), ``remove`` at the end."""

    def __init__(self, folder: Path, key: str, batch_rows: int, batch_seconds: float) -> None:
        self.folder, self.key = folder, key
        self.batch_rows, self.batch_seconds = max(1, int(batch_rows)), float(batch_seconds)
        self.pending: list[dict[str, Any]] = []
        self.last_flush = time.monotonic()
        self.count = len(self._batches())

    @classmethod
    def open(
        cls,
        out: str | Path,
        target: Path,
        key: str,
        overwrite: bool,
        batch_rows: int = 64,
        batch_seconds: float = 10.0,
        parts: Mapping[str, tuple[str, str]] | None = None,
    ) -> tuple[Partial, bool]:
        """The partial folder of ``target`` for the campaign ``key``; (partial, resumed).

        With ``overwrite`` an existing one is deleted first. Without, an existing one of the
        same campaign is resumed and one of another campaign is refused, naming the
        ``parts`` (name -> (hash, what it is in words)) whose hash is not the recorded one.

        Raises:
            OutputError: the folder holds another campaign, or cannot be written.
        """
        folder = partial_folder(target)
        hashes = {name: h for name, (h, _) in (parts or {}).items()}
        try:
            if os.path.islink(folder):  # never written, resumed or deleted through a link
                raise link_refused(folder)
            if overwrite and os.path.lexists(folder):
                _delete(folder)
            if os.path.lexists(folder):
                try:
                    meta = json.loads((folder / "campaign.json").read_text(encoding="utf-8"))
                except (OSError, ValueError):
                    meta = {}
                if not isinstance(meta, dict) or meta.get("key") != key:
                    old = meta.get("parts") if isinstance(meta, dict) else None
                    raise OutputError(_refusal(out, folder, parts or {}, old))
                return cls(folder, key, batch_rows, batch_seconds), True
            folder.parent.mkdir(parents=True, exist_ok=True)
            folder.mkdir()  # exclusive: a folder, file or link put there since is an error
            (folder / "batches").mkdir()
            tmp = folder / "campaign.json.tmp"
            meta = {"tool": "scara", "key": key, "parts": hashes}
            tmp.write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
            os.replace(tmp, folder / "campaign.json")
        except OSError as exc:
            raise write_error(folder, exc) from None
        return cls(folder, key, batch_rows, batch_seconds), False

    def _batches(self) -> list[Path]:
        try:
            names = sorted(os.listdir(self.folder / "batches"))
        except FileNotFoundError:
            return []
        return [
            self.folder / "batches" / n
            for n in names
            if n.startswith(_BATCH) and n.endswith(".parquet")
        ]

    def rows(self) -> list[dict[str, Any]]:
        """Every row of the written batches, the first of each (sample, run) pair."""
        seen: dict[tuple[int, str], dict[str, Any]] = {}
        for path in self._batches():
            for row in read_table(path):
                seen.setdefault((int(row["sample"]), str(row["run"])), row)
        return list(seen.values())

    def add(self, row: dict[str, Any]) -> None:
        """Keep ``row``; flush when ``batch_rows`` are pending or ``batch_seconds`` passed."""
        self.pending.append(row)
        full = len(self.pending) >= self.batch_rows
        if full or time.monotonic() - self.last_flush >= self.batch_seconds:
            self.flush()

    def flush(self) -> None:
        """Write the pending rows as one batch file (atomically), if there are any."""
        if self.pending:
            self.count += 1
            name = f"{_BATCH}{self.count:06d}-{os.getpid()}.parquet"
            path = self.folder / "batches" / name
            with writing(path, resumable=True):
                write_table(self.pending, path)
            self.pending = []
        self.last_flush = time.monotonic()

    def remove(self) -> None:
        """Delete the partial folder (the campaign is complete under ``--out``)."""
        with contextlib.suppress(OSError):
            _delete(self.folder)


def _refusal(out: object, folder: Path, parts: Mapping[str, tuple[str, str]], old: object) -> str:
    """The refusal of a resume on another campaign's rows, naming the parts that changed
    (when the folder recorded its parts' hashes) and how to go on."""
    changed = []
    if isinstance(old, dict):
        changed = [words for name, (h, words) in parts.items() if old.get(name) != h]
    what = f": {' and '.join(changed)} changed since it started" if changed else ""
    return (
        f"output folder {out} has an interrupted campaign of another configuration "
        f"({folder.name}){what}; its rows would not match: pass --overwrite to start afresh "
        "(dropping them) or choose a new --out"
    )


def write_table(rows: list[dict[str, Any]], path: Path, columns: list[str] | None = None) -> None:
    """The rows as a Parquet table (pyarrow), written atomically; ``columns`` in that order
    (default: as they first appear)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from scara.core.io import atomic_path

    keys: list[str] = list(columns or [])
    for r in rows:
        keys += [k for k in r if k not in keys]
    table = pa.Table.from_pylist([{k: r.get(k) for k in keys} for r in rows])
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a ``runs.parquet`` (absent values left out of each row)."""
    import pyarrow.parquet as pq

    return [{k: v for k, v in r.items() if v is not None} for r in pq.read_table(path).to_pylist()]


def _delete(folder: Path) -> None:
    """Delete a partial folder, its ``campaign.json`` last (so that an interrupted delete is
    still recognised as ours)."""
    if not (folder / "campaign.json").is_file() and any(os.scandir(folder)):
        raise OutputError(f"{folder} is not a campaign's partial folder; refusing to delete it")
    for entry in os.scandir(folder):
        if entry.name == "campaign.json":
            continue
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path)
        else:
            os.unlink(entry.path)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(folder / "campaign.json")
    os.rmdir(folder)
