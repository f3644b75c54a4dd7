"""Shared fixtures."""

from __future__ import annotations

import signal
import warnings

import numpy as np
import pytest

import scara


def pytest_sessionstart(session) -> None:
    """Build (or load) the compiled loop's Pinocchio shim before the first test, so that a
    fresh machine's one-time build (its two lines on stderr, a minute or two) falls in no
    test that reads a command's output or times it.

    And SIGINT handled as in a terminal: a shell without job control starts a background
    command (``pytest &``, a CI script's) with SIGINT ignored (POSIX), Python keeps it
    ignored, and the processes the Ctrl-C tests start would inherit it and wait for nothing."""
    from scara.model.native.build import library

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    library()


def _interrupt_state() -> tuple[object, bool]:
    """SIGINT's handler and whether the calling thread blocks it."""
    return signal.getsignal(signal.SIGINT), signal.SIGINT in signal.pthread_sigmask(
        signal.SIG_BLOCK, set()
    )


@pytest.fixture(autouse=True)
def _interrupts_as_they_were(request):
    """Each test starts with SIGINT handled as the test process started (Python's handler,
    the signal not blocked): the processes a test starts inherit what a test before it left
    (an ignored or blocked SIGINT would make every later Ctrl-C test wait for nothing), so
    a test that leaves it changed is named in a warning and the state is put back."""
    before = _interrupt_state()
    yield
    after = _interrupt_state()
    if after != before:
        signal.signal(signal.SIGINT, before[0])
        if not before[1]:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        warnings.warn(
            f"{request.node.nodeid} left SIGINT changed (handler, blocked): {before} -> "
            f"{after}; put back",
            stacklevel=1,
        )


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
