"""SCARA toolkit: analysis and control of a 4-DOF SCARA arm on Pinocchio.

The package is in layers, each importing only those below it (``tests/test_layers.py``):

=================  ==========================================================================
``scara.cli``      the command line (``scara study``, ``campaign``, ``identify``, ...)
``scara.apps``     applications: the study, the campaign, the identification, their
                   configuration, output folders and provenance
``scara.views``    presentation: figures, reports, the comparison, the replay and its servers
``scara.motion``   trajectories, CLIK, controllers, plant, sensors, the simulation loop, run
                   files, uncertain plants
``scara.model``    the URDF, the Robot, kinematics, manipulability, dynamics, estimates
``scara.core``     foundation: errors, input checks, files, numbers for people, compiled
                   numerics
=================  ==========================================================================

The names the README and the API reference give keep working: ``scara.kinematics`` is
``scara.model.kinematics``, ``scara.control`` is ``scara.motion.control``, and so on
(:data:`MOVED`; the same module object under both names). Submodules load on first use
(``scara.kinematics``, ``scara.load_robot``, ...), so that the ``scara`` command starts, and
handles Ctrl-C and SIGTERM, before Pinocchio and Numba load.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from typing import TYPE_CHECKING, Any

from scara.core.version import __version__

#: Public module names kept where the README and earlier releases put them (``scara.<old>``)
#: -> the module in its layer (``scara.<new>``); a sub-module follows its package.
MOVED: dict[str, str] = {
    "errors": "core.errors",
    "validate": "core.validate",
    "io": "core.io",
    "lockfile": "core.lockfile",
    "manifest": "core.manifest",
    "_kernels": "core.kernels",
    "urdf": "model.urdf",
    "urdf_check": "model.urdf_check",
    "urdf_build": "model.urdf_build",
    "robot": "model.robot",
    "kinematics": "model.kinematics",
    "manipulability": "model.manipulability",
    "dynamics": "model.dynamics",
    "estimates": "model.estimates",
    "trajectory": "motion.trajectory",
    "clik": "motion.clik",
    "control": "motion.control",
    "plant": "motion.plant",
    "sensors": "motion.sensors",
    "simulation": "motion.simulation",
    "runfile": "motion.runfile",
    "gains": "motion.gains",
    "campaign.uncertainty": "model.uncertainty",
    "plots": "views.plots",
    "report": "views.report",
    "comparison": "views.comparison",
    "deviations": "views.deviations",
    "estimates_report": "views.estimates_report",
    "replay": "views.replay",
    "_meshcat_static": "views._meshcat_static",
    "_meshcat_server": "views._meshcat_server",
    "info": "views.info",
    "campaign.figures": "views.campaign_figures",
    "campaign.report": "views.campaign_report",
    "identification.report": "views.identification_report",
    "study": "apps.study",
    "study_config": "apps.study_config",
    "study_runs": "apps.study_runs",
    "outdir": "apps.outdir",
    "provenance": "apps.provenance",
    "campaign": "apps.campaign",
    "identification": "apps.identification",
    "identification.regressor": "motion.identification.regressor",
    "identification.estimation": "motion.identification.estimation",
    "identification.excitation": "motion.identification.excitation",
    "identification.consistency": "motion.identification.consistency",
    "identification.measurement": "motion.identification.measurement",
    "identification.validation": "motion.identification.validation",
}

_SUBMODULES = ("clik", "control", "dynamics", "errors", "kinematics", "simulation", "trajectory")
_FROM_ROBOT = ("Robot", "load_robot")

__all__ = [
    "Robot",
    "__version__",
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
    from scara.core import errors
    from scara.data import path as data_path
    from scara.model import dynamics, kinematics
    from scara.model.robot import Robot, load_robot
    from scara.motion import clik, control, simulation, trajectory


def _target(name: str) -> str | None:
    """The layered module of an old public name ``scara.<old>[.<sub>]``, or None."""
    rel = name[len("scara.") :]
    for old in sorted(MOVED, key=len, reverse=True):
        if rel == old or rel.startswith(old + "."):
            return "scara." + MOVED[old] + rel[len(old) :]
    return None


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports ``scara.<old>`` as the module it moved to (one module, two names)."""

    def find_spec(self, fullname, path=None, target=None):  # type: ignore[no-untyped-def]
        if fullname.startswith("scara.") and _target(fullname) is not None:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):  # type: ignore[no-untyped-def]
        return importlib.import_module(_target(spec.name))  # type: ignore[arg-type]

    def exec_module(self, module) -> None:  # type: ignore[no-untyped-def]
        return None


if not any(isinstance(f, _Alias) for f in sys.meta_path):
    sys.meta_path.insert(0, _Alias())


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES or name in MOVED:
        return importlib.import_module(f"scara.{name}")
    if name in _FROM_ROBOT:
        return getattr(importlib.import_module("scara.model.robot"), name)
    if name == "data_path":  # a shipped data file: scara.data_path("scenarios/seed_path.toml")
        return importlib.import_module("scara.data").path
    raise AttributeError(f"module 'scara' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted((*globals(), *__all__))
