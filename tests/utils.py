"""Assertion helpers and sample generators shared by the tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scara.robot import DEFAULT_URDF, Robot


def random_q(robot: Robot, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Uniform random configurations inside the joint limits, shape (4,) or (n, 4)."""
    shape = (robot.nq,) if n is None else (n, robot.nq)
    return rng.uniform(robot.q_lower, robot.q_upper, size=shape)


def edited_urdf(tmp_path: Path, old: str, new: str, name: str = "edited.urdf") -> Path:
    """Copy of the reference URDF with one exact text replacement (which must occur)."""
    text = DEFAULT_URDF.read_text()
    assert old in text, f"fixture text {old!r} not in the reference URDF"
    out = tmp_path / name
    out.write_text(text.replace(old, new, 1))
    return out


def assert_close(actual: np.ndarray, expected: np.ndarray, tol: float, what: str) -> None:
    """Max-abs comparison with a message that names the quantity and the error."""
    err = float(np.max(np.abs(np.asarray(actual) - np.asarray(expected))))
    assert err <= tol, f"{what}: max |error| {err:.3e} > tolerance {tol:.1e}"
