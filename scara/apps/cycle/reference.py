"""The joint reference of the time-optimal cycle: the joint path TOPP-RA timed, sampled.

The timing's joint motion is exact (closed-form inverse kinematics along the path, q' and
q'' from the Jacobian, s(t) piecewise quadratic), so it needs no CLIK: a CLIK scheme would
lag it where the optimal profile switches its acceleration (the second-order scheme of the
seed study by 0.3 mm at the optimal timing of the standard cycle). It is stored as a run
file of :class:`~scara.clik.ClikResult` with the scheme ``"inverse"`` (the Jacobian-inverse
scheme in its limit of infinite gain) and no gains, so ``scara replay`` shows it.
"""

from __future__ import annotations

import numpy as np

from scara.model import kinematics as kin
from scara.model.robot import Robot
from scara.motion.clik.result import ClikResult
from scara.motion.timing_optimal import OptimalTiming


def exact_reference(robot: Robot, timing: OptimalTiming, dt: float = 1e-3) -> ClikResult:
    """q, dq, ddq of ``timing`` every ``dt`` [s], with the poses reached and desired."""
    n = int(round(timing.duration / dt)) + 1
    t = np.arange(n) * dt
    q, dq, ddq = timing.joint_motion(t)
    x_ref = timing.trajectory().sample(t).x
    x = np.array([kin.pose(robot, qk) for qk in q])
    geo = kin.geometry(robot)
    w = np.abs(geo.a1 * geo.a2 * np.sin(q[:, 1]))
    return ClikResult(scheme="inverse", t=t, q=q, dq=dq, ddq=ddq, x=x, x_ref=x_ref,
                      manipulability=w, manipulability_reduced=np.zeros(n), gains={},
                      q_lower=robot.q_lower.copy(), q_upper=robot.q_upper.copy())  # fmt: skip
