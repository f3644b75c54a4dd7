"""SCARA toolkit: analysis and control of a 4-DOF SCARA arm on Pinocchio.

Submodules load on first use (``scara.kinematics``, ``scara.load_robot``, ...), so that the
``scara`` command starts, and handles Ctrl-C and SIGTERM, before Pinocchio and Numba load.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_SUBMODULES = ("clik", "control", "dynamics", "errors", "kinematics", "simulation", "trajectory")
_FROM_ROBOT = ("Robot", "load_robot")

__all__ = [
    "Robot",
    "clik",
    "control",
    "data_path",
    "dynamics",
    "errors",
    "kinematics",
    "load_robot",
    "simulation",
    "trajectory",
]

if TYPE_CHECKING:  # pragma: no cover
    from scara import clik, control, dynamics, errors, kinematics, simulation, trajectory
    from scara.data import path as data_path
    from scara.robot import Robot, load_robot


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f"scara.{name}")
    if name in _FROM_ROBOT:
        return getattr(importlib.import_module("scara.robot"), name)
    if name == "data_path":  # a shipped data file: scara.data_path("scenarios/seed_path.toml")
        return importlib.import_module("scara.data").path
    raise AttributeError(f"module 'scara' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted((*globals(), *__all__))
