"""Progress for people (scara.core.progress): a bar on a terminal, plain lines elsewhere,
and every command run with stderr to a pipe writes no bar frame or cursor code."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import SHORT_PATH

ROOT = Path(__file__).resolve().parents[1]
CONTROL = ("\r", "\x1b")  # a bar's redraw and the terminal's cursor codes


def test_off_a_terminal_a_bar_is_lines_or_nothing(monkeypatch, capsys) -> None:
    from scara.core import progress

    monkeypatch.setattr(progress, "on_terminal", lambda: False)
    assert progress.bar(10, "x", "run", enabled=False, lines=0.1) is None
    assert progress.bar(10, "x", "run") is None  # the caller says it in its own lines
    bar = progress.bar(40, "campaign", "run", lines=0.1)
    for _ in range(40):
        bar.update()
    bar.close()
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 10  # a line per tenth of the runs, the last at 40/40
    assert lines[0].strip().startswith("campaign: 4/40 runs (10 %)")
    assert "40/40 runs (100 %)" in lines[-1]
    assert not any(c in err for c in CONTROL)


def test_a_line_per_stage_with_its_label_and_the_right_plural(monkeypatch, capsys) -> None:
    from scara.core import progress

    monkeypatch.setattr(progress, "on_terminal", lambda: False)
    stages = progress.bar(3, "identify", "stage", lines=0)
    for label in ("excitation", "estimation", "report"):
        stages.set_postfix_str(label)
        stages.update(1)
    one = progress.bar(1, "identify", "stage", lines=0)
    one.update(1)
    lines = capsys.readouterr().err.splitlines()
    assert [ln.split("(t =")[0].strip() for ln in lines] == [
        "identify: 1/3 stages (33 %), excitation",
        "identify: 2/3 stages (67 %), estimation",
        "identify: 3/3 stages (100 %), report",
        "identify: 1/1 stage (100 %)",
    ]


def test_on_a_terminal_a_tqdm_bar(monkeypatch) -> None:
    from tqdm import tqdm

    from scara.core import progress

    monkeypatch.setattr(progress, "on_terminal", lambda: True)
    bar = progress.bar(5, "x", "run", disable=True)
    assert isinstance(bar, tqdm)
    bar.close()


STUDY = """
[study]
path = "short.toml"
[[runs]]
name = "ct"
controller = "computed_torque"
"""
CAMPAIGN = """
[campaign]
study = "study.toml"
samples = 2
seed = 3
[uncertainty]
payload = { dist = "uniform", low = 0.0, high = 2.0 }
"""


def _scara(args: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    """``python -m scara.cli ARGS`` with stdout and stderr to pipes (not terminals)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "100"}
    env.pop("FORCE_COLOR", None)
    return subprocess.run([sys.executable, "-m", "scara.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)  # fmt: skip


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("piped")
    (root / "short.toml").write_text(SHORT_PATH)
    (root / "study.toml").write_text(STUDY)
    (root / "camp.toml").write_text(CAMPAIGN)
    return root


@pytest.mark.slow
@pytest.mark.parametrize(
    "command, args, last",
    [
        ("info", [], None),
        ("study", ["--scenario", "study.toml", "--jobs", "1", "--no-figures", "--out", "s1"],
         "report: s1/report.html"),
        ("study", ["--scenario", "study.toml", "--jobs", "2", "--out", "s2"],
         "report: s2/report.html"),
        ("campaign", ["camp.toml", "--workers", "1", "--out", "c"], "report: c/report.html"),
        ("identify", ["--harmonics", "2", "--base-frequency", "0.2", "--periods", "1",
                      "--no-figures", "--out", "i"],
         "report: i/report.html"),
        ("replay", ["s1/control/ct.npz", "--html", "ct.html"], None),
    ],
    ids=["info", "study-1-job-no-figures", "study-2-jobs", "campaign", "identify", "replay"],
)  # fmt: skip
def test_every_command_with_stderr_to_a_pipe_writes_no_bar_frames(files, command, args, last):
    """Each command, its stderr a pipe: status 0, stage lines at most, no carriage return or
    escape code on stderr or stdout, and the command's last line (``report: ...``)."""
    if command == "replay" and not (files / "s1" / "control" / "ct.npz").exists():
        first = ["study", "--scenario", "study.toml", "--jobs", "1", "--no-figures", "-q"]
        assert _scara([*first, "--out", "s1"], cwd=files).returncode == 0
    proc = _scara([command, *args], cwd=files)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for stream in (proc.stderr, proc.stdout):
        bad = [c for c in CONTROL if c in stream]
        assert not bad, f"{command}: {bad!r} in {stream[-600:]!r}"
    if last is not None:
        assert proc.stdout.strip().splitlines()[-1] == last
