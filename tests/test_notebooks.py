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


@pytest.mark.slow
@pytest.mark.parametrize("how", ["kernel in its folder", "path given to the kernel"])
def test_the_quickstart_writes_beside_itself(how: str, monkeypatch, tmp_path) -> None:
    """Without SCARA_NOTEBOOK_OUT, the quick start writes its replay into results/ beside the
    notebook: run in its folder (as Jupyter starts a kernel), or from another folder with its
    path given to the kernel (JPY_SESSION_NAME, as Jupyter Server sets it); nothing lands
    in the folder the kernel runs in."""
    import shutil

    monkeypatch.setenv("SCARA_NOTEBOOK_DURATION", "1.0")
    monkeypatch.delenv("SCARA_NOTEBOOK_OUT", raising=False)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    folder, elsewhere = tmp_path / "notebooks", tmp_path / "elsewhere"
    folder.mkdir()
    elsewhere.mkdir()
    copy = folder / "00_quickstart.ipynb"
    shutil.copy(NOTEBOOKS[0], copy)
    cwd = folder
    if how == "path given to the kernel":
        monkeypatch.setenv("JPY_SESSION_NAME", str(copy))
        cwd = elsewhere
    nb = nbformat.read(copy, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(cwd)}}).execute()  # fmt: skip
    assert (folder / "results" / "quickstart" / "adaptive.html").is_file()
    assert list(elsewhere.iterdir()) == [] and not (tmp_path / "results").exists()
