"""Where a campaign's rows live while it runs: a resumable folder beside ``--out``.

While a campaign runs, its rows go in batches to ``.scara-partial.<name>/batches/``: one
Parquet file per flush, each written under a temporary name and renamed into place, so a
kill at any moment leaves whole batches only. The folder also holds the campaign's
fingerprint (``campaign.json``: a hash of everything that decides its rows) and the CLIK
references the workers read. Started again on the same ``--out``, the campaign reads the
batches and computes only the missing (sample, run) pairs; a different campaign is refused
(``--overwrite`` starts afresh). When every pair is done the rows are compacted into
``runs.parquet`` of the final result, which replaces ``--out`` atomically
(:func:`scara.outdir.building`); the partial folder is deleted last.

The lock of :func:`scara.outdir.locked` on ``--out`` covers the partial folder too.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from scara.errors import OutputError

PARTIAL = ".scara-partial."
_BATCH = "batch-"


def partial_folder(target: Path) -> Path:
    """The partial folder of the campaign ``target`` (an absolute path)."""
    return target.parent / f"{PARTIAL}{target.name}"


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
    ) -> tuple[Partial, bool]:
        """The partial folder of ``target`` for the campaign ``key``; (partial, resumed).

        With ``overwrite`` an existing one is deleted first. Without, an existing one of the
        same campaign is resumed and one of another campaign is refused.

        Raises:
            OutputError: the folder holds another campaign, or cannot be written.
        """
        folder = partial_folder(target)
        try:
            if overwrite and os.path.lexists(folder):
                _delete(folder)
            if os.path.lexists(folder):
                try:
                    meta = json.loads((folder / "campaign.json").read_text(encoding="utf-8"))
                except (OSError, ValueError):
                    meta = {}
                if meta.get("key") != key:
                    raise OutputError(
                        f"output folder {out} has an interrupted campaign of another "
                        f"configuration ({folder.name}); pass --overwrite to start afresh"
                    )
                return cls(folder, key, batch_rows, batch_seconds), True
            (folder / "batches").mkdir(parents=True)
            tmp = folder / "campaign.json.tmp"
            tmp.write_text(json.dumps({"tool": "scara", "key": key}) + "\n", encoding="utf-8")
            os.replace(tmp, folder / "campaign.json")
        except OSError as exc:
            raise OutputError(f"cannot write the output folder {out}: {exc.strerror}") from None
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
        from scara.campaign.runner import read_table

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
            from scara.campaign.runner import write_table

            self.count += 1
            name = f"{_BATCH}{self.count:06d}-{os.getpid()}.parquet"
            write_table(self.pending, self.folder / "batches" / name)
            self.pending = []
        self.last_flush = time.monotonic()

    def remove(self) -> None:
        """Delete the partial folder (the campaign is complete under ``--out``)."""
        with contextlib.suppress(OSError):
            _delete(self.folder)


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
