"""The notebooks run from top to bottom (with a short duration), show figures and leave no
process behind (the quick start's Meshcat server is stopped by its own last cell)."""

from __future__ import annotations

import time
from pathlib import Path

import nbformat
import psutil
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))


def test_there_are_six_notebooks() -> None:
    assert [p.name for p in NOTEBOOKS] == [
        "00_quickstart.ipynb",
        "01_kinematics.ipynb",
        "02_trajectory_clik.ipynb",
        "03_dynamics_control.ipynb",
        "04_identification.ipynb",
        "05_cycle_time.ipynb",
    ]


def _descendants() -> set[int]:
    return {p.pid for p in psutil.Process().children(recursive=True)}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes_and_shows_figures(path: Path, monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("SCARA_NOTEBOOK_DURATION", "2.0")
    monkeypatch.setenv("SCARA_NOTEBOOK_OUT", str(tmp_path))  # what a notebook writes
    monkeypatch.setenv("MPLBACKEND", "Agg")
    before = _descendants()
    nb = nbformat.read(path, as_version=4)
    NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    ).execute()
    images = [
        o
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if "image/png" in o.get("data", {})
    ]
    assert len(images) >= 2
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert errors == []
    deadline = time.monotonic() + 10.0  # the kernel is shut down; nothing outlives it
    while (left := _descendants() - before) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not left, [psutil.Process(pid).cmdline() for pid in left if psutil.pid_exists(pid)]
