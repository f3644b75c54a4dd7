"""Shared fixtures."""

from __future__ import annotations

import numpy as np
import pytest

import scara


@pytest.fixture(scope="session")
def robot() -> scara.Robot:
    return scara.load_robot()


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
