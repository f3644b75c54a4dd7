"""Operational-space trajectory planning: primitives, timing laws, trajectory, scenarios."""

from scara.trajectory.primitives import ARC_RADIUS_TOL, Arc, Line
from scara.trajectory.scenario import build, load, parse_angle
from scara.trajectory.timing import GlobalSpline, RestToRest, global_spline_laws
from scara.trajectory.trajectory import Feasibility, Trajectory, TrajectorySample

__all__ = [
    "ARC_RADIUS_TOL",
    "Arc",
    "Feasibility",
    "GlobalSpline",
    "Line",
    "RestToRest",
    "Trajectory",
    "TrajectorySample",
    "build",
    "global_spline_laws",
    "load",
    "parse_angle",
]
