"""Run files as written (scara.motion.runfile.save_npz): each array deflated where that pays,
stored where it does not, and read back exactly by numpy.load."""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from scara.motion import runfile


def _ratio(a: np.ndarray) -> float:
    """The whole array's deflated size over its size, at the run files' level."""
    raw = np.ascontiguousarray(a).tobytes()
    return len(zlib.compress(raw, runfile.COMPRESS_LEVEL)) / len(raw)


def test_each_array_is_deflated_only_where_it_shrinks(tmp_path: Path, rng) -> None:
    """Noise (as a velocity or a torque log: float64 mantissas) barely shrinks and is stored;
    a smooth log (a time grid, a slowly moving position) and a small array are deflated. The
    sample's verdict agrees with the whole array's ratio on either side of DEFLATE_WORTH.
    Every array reads back bit for bit (lossless either way)."""
    n = 60001
    arrays = {
        "noise": rng.standard_normal((n, 4)),
        "t": np.arange(n) * 1e-3,
        "smooth": np.round(np.sin(np.linspace(0, 6, n))[:, None] * np.ones(4), 6),
        "small": rng.standard_normal(16),
        "meta": np.array('{"name": "x"}'),
    }
    path = runfile.save_npz(tmp_path / "run.npz", arrays)
    with zipfile.ZipFile(path) as zf:
        method = {i.filename[:-4]: i.compress_type for i in zf.infolist()}
    assert method["noise"] == zipfile.ZIP_STORED
    assert _ratio(arrays["noise"]) > runfile.DEFLATE_WORTH
    for key in ("t", "smooth"):
        assert method[key] == zipfile.ZIP_DEFLATED, key
        assert _ratio(arrays[key]) < runfile.DEFLATE_WORTH, key
    assert method["small"] == method["meta"] == zipfile.ZIP_DEFLATED
    with np.load(path) as back:
        assert set(back.files) == set(arrays)
        for key, value in arrays.items():
            assert back[key].dtype == value.dtype and np.array_equal(back[key], value), key


def test_level_zero_stores_everything(tmp_path: Path, monkeypatch) -> None:
    """COMPRESS_LEVEL = 0 stores every array (no deflate at all)."""
    monkeypatch.setattr(runfile, "COMPRESS_LEVEL", 0)
    path = runfile.save_npz(tmp_path / "run.npz", {"t": np.arange(100000) * 1e-3})
    with zipfile.ZipFile(path) as zf:
        assert [i.compress_type for i in zf.infolist()] == [zipfile.ZIP_STORED]
