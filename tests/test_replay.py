"""Meshcat replay: standalone HTML from the study, and a headless-Chromium look at it."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from scara.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=800,600",
    "--virtual-time-budget=5000",
]


def test_replay_html_is_standalone(short_study) -> None:
    out, _, _ = short_study
    html = (out / "replay" / "adaptive.html").read_text()
    assert not re.search(r"<script[^>]+src=", html)  # every script inline: opens offline
    assert "embedded-json" in html and len(html) > 100_000


def test_cli_replay_writes_html(short_study, tmp_path, capsys) -> None:
    out, _, _ = short_study
    target = tmp_path / "r.html"
    assert (
        main(
            [
                "replay",
                str(out / "control" / "robust_eps_0.005.npz"),
                "--html",
                str(target),
                "--speed",
                "2",
            ]
        )
        == 0
    )
    assert target.stat().st_size > 100_000
    assert "frames" in capsys.readouterr().out


COMMAND = re.compile(
    r'fetch\("data:[^"]*"\)\s*\.then\(res => res\.arrayBuffer\(\)\)\s*'
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)


def _screenshot(page: Path, shot: Path, profile: Path) -> np.ndarray:
    cmd = [
        CHROMIUM,
        *FLAGS,
        f"--user-data-dir={profile}",
        f"--screenshot={shot}",
        page.resolve().as_uri(),
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    return imread(shot)[..., :3]


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium not installed (apt-get install chromium)")
def test_headless_chromium_shows_the_arm(short_study, tmp_path) -> None:
    out, _, _ = short_study
    page = out / "replay" / "operational_space_integral.html"
    html = page.read_text()
    assert len(COMMAND.findall(html)) > 10  # the scene and its animation, as Meshcat commands
    empty = tmp_path / "empty.html"
    empty.write_text(COMMAND.sub("", html))  # the same viewer with nothing in the scene
    shot = _screenshot(page, tmp_path / "shot.png", tmp_path / "p1")
    blank = _screenshot(empty, tmp_path / "blank.png", tmp_path / "p2")
    differ = np.abs(shot - blank).max(axis=2) > 0.1
    rows, cols = np.nonzero(differ)
    assert differ.sum() > 5000  # the arm covers about 3 % of the 800 x 600 view
    assert rows.max() - rows.min() > 150  # column and quill: a tall object, not a stray line
    assert cols.max() - cols.min() > 50
