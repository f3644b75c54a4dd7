"""The `scara` command line: `info` and its error paths."""

from __future__ import annotations

from pathlib import Path

import pytest

from scara.cli import main
from scara.urdf import write_variant


def test_info_prints_model_derived_tables(capsys) -> None:
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert "joint3  prismatic  [0.5, 1.05] m" in out
    assert "DH table (from the model)" in out
    assert "2     0.5    pi     0      th2" in out
    assert "joint1  100      0.001         0.0001           10         1" in out


def test_info_follows_an_edited_urdf(tmp_path: Path, capsys) -> None:
    path = write_variant(
        tmp_path / "v.urdf",
        a1=0.4,
        a2=0.3,
        d0=0.8,
        masses={"link2": 12.0},
        motors={"joint4": {"rotorInertia": 1e-3}},
    )
    assert main(["info", "--urdf", str(path)]) == 0
    out = capsys.readouterr().out
    assert "0     0      0      0.8    0" in out
    assert "1     0.4    0      0      th1" in out
    assert "link2      12" in out
    assert "joint4  50       0.001" in out and "2.5" in out  # k_r^2 I_m = 2500 * 1e-3


@pytest.mark.parametrize(
    "argv, message",
    [
        (["info", "--urdf", "missing.urdf"], "file not found"),
        (["info", "--payload", "-2"], "payload must be"),
        (["info", "--ee-frame", "nope"], "frame 'nope' not found"),
    ],
)
def test_info_errors_are_one_line_with_nonzero_status(argv, message, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err
