"""Figures (Matplotlib, object-oriented API: no pyplot state, no display needed).

Every figure the package makes is drawn and saved in one style, the style sheet
``scara/data/scara.mplstyle`` (:func:`styled`, :func:`save`), with one colour-blind-safe
palette (:func:`palette`). A run keeps its colour in every figure: :func:`run_colours` colours
it by its place in the study (:func:`run_order`), and :func:`legend_labels` names it in words
and symbols (``Robust control, ε = 0.005``), never by its identifier. Log-scale error plots
take their lower limit from the data (:func:`log_lower_limit`). Text a user wrote (names,
paths, a plug-in's title) is drawn through :func:`literal`: never read as mathtext.

One module per subject, every name re-exported here: :mod:`~scara.views.plots.style` (the
style sheet, the palette, literal text, saving), :mod:`~scara.views.plots.legend` (a run's
colour and label), :mod:`~scara.views.plots.errors` (log-scale error figures),
:mod:`~scara.views.plots.kinematics` (manipulability ellipses and manipulability),
:mod:`~scara.views.plots.trajectory` (paths and time series), :mod:`~scara.views.plots.clik`
(the CLIK runs), :mod:`~scara.views.plots.control` (the controller runs: errors, torques,
accelerations), :mod:`~scara.views.plots.estimates` (the adaptive parameter estimates).
"""

import importlib
from typing import Any

#: Where each name lives: imported at first use (PEP 562), so that importing the package
#: does not import Matplotlib (about 0.7 s) for a run that draws no figure.
_SUBMODULE = {
    "clik_error_figure": "clik",
    "clik_manipulability_figure": "clik",
    "LIMIT_DRAWN": "control",
    "control_error_figure": "control",
    "joint_acceleration_figure": "control",
    "torque_figure": "control",
    "error_axis": "errors",
    "log_lower_limit": "errors",
    "parameter_estimate_figure": "estimates",
    "parameter_estimate_figures": "estimates",
    "EllipseScale": "kinematics",
    "arm_xy": "kinematics",
    "ellipse_scale": "kinematics",
    "ellipsoid_figure": "kinematics",
    "manipulability_figure": "kinematics",
    "save_ellipsoid_figures": "kinematics",
    "save_manipulability_figure": "kinematics",
    "clik_label": "legend",
    "legend_labels": "legend",
    "run_colours": "legend",
    "run_order": "legend",
    "STYLE_SHEET": "style",
    "literal": "style",
    "palette": "style",
    "save": "style",
    "style_params": "style",
    "styled": "style",
    "F": "style",
    "WaypointLabel": "trajectory",
    "time_series_figure": "trajectory",
    "trajectory_3d_figure": "trajectory",
    "trajectory_time_figure": "trajectory",
    "waypoint_labels": "trajectory",
}


def __getattr__(name: str) -> Any:
    module = _SUBMODULE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


#: Every name above but the decorator's type variable F (importable, as before).
__all__ = sorted(name for name in _SUBMODULE if name != "F")
