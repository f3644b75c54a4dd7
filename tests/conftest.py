"""Shared fixtures."""

from __future__ import annotations

import numpy as np
import pytest

import scara


def pytest_sessionstart(session) -> None:
    """Build (or load) the compiled loop's Pinocchio shim before the first test, so that a
    fresh machine's one-time build (its two lines on stderr, a minute or two) falls in no
    test that reads a command's output or times it."""
    from scara.model.native.build import library

    library()


@pytest.fixture(scope="session")
def robot() -> scara.Robot:
    return scara.load_robot()


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


SHORT_PATH = """
name = "short"
duration = 3.0
waypoints = [[0.30, 0.20, 0.0, "0"], [0.35, 0.20, 0.0, "pi/12"], [0.40, 0.20, 0.1, "pi/10"],
             [0.40, 0.15, 0.1, "pi/8"]]
blends = [{ at = 2, dt = 0.2 }]
"""


@pytest.fixture(scope="session")
def short_study(tmp_path_factory):
    """The whole study on a 3 s path (every section, figures, replays and report)."""
    from scara.study import run_study

    root = tmp_path_factory.mktemp("study")
    scenario = root / "short_path.toml"
    scenario.write_text(SHORT_PATH)
    out = root / "out"
    summary = run_study(scenario=scenario, out=out, progress=False)
    return out, summary, scenario
