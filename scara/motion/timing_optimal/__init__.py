"""Time-optimal timing along a planner path (TOPP-RA) within the URDF's joint limits.

Example::

    >>> import numpy as np
    >>> import scara
    >>> from scara.motion.trajectory import Line
    >>> from scara.motion.timing_optimal import JointPath, time_optimal
    >>> robot = scara.load_robot(payload=2.0)
    >>> a, b = np.array([0.7, 0.0, 0.2, 0.0]), np.array([0.7, 0.0, 0.3, 0.0])
    >>> timing = time_optimal(robot, JointPath(robot, [Line(a, b)]))
    >>> traj = timing.trajectory()  # a Trajectory: for scara.clik.solve and the controllers

:mod:`.path` is the joint path along the primitives, :mod:`.constraints` the torque limits
in TOPP-RA's form (viscous friction bounded soundly), :mod:`.solve` the solver and
:mod:`.timing` its result. TOPP-RA (``toppra``) is imported only when a timing is solved.
"""

from scara.motion.timing_optimal.path import JointPath
from scara.motion.timing_optimal.solve import check_limits, time_optimal
from scara.motion.timing_optimal.timing import OptimalTiming, Piece

__all__ = ["JointPath", "OptimalTiming", "Piece", "check_limits", "time_optimal"]
