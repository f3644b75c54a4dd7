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

from scara.views.plots.clik import clik_error_figure, clik_manipulability_figure
from scara.views.plots.control import (
    LIMIT_DRAWN,
    control_error_figure,
    joint_acceleration_figure,
    torque_figure,
)
from scara.views.plots.errors import error_axis, log_lower_limit
from scara.views.plots.estimates import parameter_estimate_figure, parameter_estimate_figures
from scara.views.plots.kinematics import (
    EllipseScale,
    arm_xy,
    ellipse_scale,
    ellipsoid_figure,
    manipulability_figure,
    save_ellipsoid_figures,
    save_manipulability_figure,
)
from scara.views.plots.legend import clik_label, legend_labels, run_colours, run_order
from scara.views.plots.style import STYLE_SHEET, literal, palette, save, style_params, styled
from scara.views.plots.style import F as F  # the decorator's type variable, as before
from scara.views.plots.trajectory import (
    WaypointLabel,
    time_series_figure,
    trajectory_3d_figure,
    trajectory_time_figure,
    waypoint_labels,
)

__all__ = [
    "LIMIT_DRAWN",
    "STYLE_SHEET",
    "EllipseScale",
    "WaypointLabel",
    "arm_xy",
    "clik_error_figure",
    "clik_label",
    "clik_manipulability_figure",
    "control_error_figure",
    "ellipse_scale",
    "ellipsoid_figure",
    "error_axis",
    "joint_acceleration_figure",
    "legend_labels",
    "literal",
    "log_lower_limit",
    "manipulability_figure",
    "palette",
    "parameter_estimate_figure",
    "parameter_estimate_figures",
    "run_colours",
    "run_order",
    "save",
    "save_ellipsoid_figures",
    "save_manipulability_figure",
    "style_params",
    "styled",
    "time_series_figure",
    "torque_figure",
    "trajectory_3d_figure",
    "trajectory_time_figure",
    "waypoint_labels",
]
