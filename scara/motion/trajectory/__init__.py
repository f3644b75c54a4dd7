"""Operational-space trajectory planning: primitives, timing laws, trajectory, scenarios.

Example::

    >>> import numpy as np
    >>> import scara
    >>> traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    >>> print(f"{traj.duration:.1f} s")
    60.0 s
    >>> s = traj.sample(0.5)  # TrajectorySample: x, xdot, xddot, each [x, y, z, phi]
    >>> print(s.x.round(3), s.xdot.round(3))  # [m, m, m, rad], [m/s, m/s, m/s, rad/s]
    [0.312 0.2   0.    0.061] [0.041 0.    0.    0.213]
    >>> traj.sample(np.linspace(0.0, 60.0, 7)).x.shape  # many instants at once
    (7, 4)
"""

from scara.motion.trajectory.primitives import ARC_RADIUS_TOL, Arc, Line
from scara.motion.trajectory.profile import SpeedProfile, scenario_text
from scara.motion.trajectory.scenario import build, load, parse_angle
from scara.motion.trajectory.timing import GlobalSpline, RestToRest, global_spline_laws
from scara.motion.trajectory.trajectory import Feasibility, Trajectory, TrajectorySample

__all__ = [
    "ARC_RADIUS_TOL",
    "Arc",
    "Feasibility",
    "GlobalSpline",
    "Line",
    "RestToRest",
    "SpeedProfile",
    "Trajectory",
    "TrajectorySample",
    "build",
    "global_spline_laws",
    "load",
    "parse_angle",
    "scenario_text",
]
