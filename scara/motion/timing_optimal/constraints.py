"""The joint torque limits along a path in TOPP-RA's canonical form, viscous friction
bounded soundly.

With x = s'^2 and u = s'' (Pham and Pham 2018), the joint torque along q(s) is

    tau(s) = a(s) u + b(s) x + c(s) + V(s) sqrt(x),
    a = B(q) q',  b = B(q) q'' + C(q, q') q',  c = g(q) + F_c sign(q'),  V = F_v q',

from RNEA with the armature (rotor inertia) and the payload in the model. The viscous term
V sqrt(x) is not linear in (u, x), which TOPP-RA needs. ``sqrt`` is concave, so on
0 <= x <= x_max (the velocity limit's bound at s)

    x / sqrt(x_max) <= sqrt(x) <= sqrt(x0) / 2 + x / (2 sqrt(x0))   for every x0 > 0:

the chord from 0 to x_max lies below it, its tangent at any x0 above it. Each joint's
upper torque limit takes the larger of the two bounds of V sqrt(x) (by the sign of V), its
lower limit the smaller: any (u, x) these linear rows accept keeps the true torque within
its limits. The tangent is exact at x0; :func:`scara.motion.timing_optimal.solve.time_optimal`
starts with x0 = x_max and then puts x0 on the previous optimal profile, so each pass
accepts the previous profile and can only be faster. Coulomb friction takes the sign of q'
(the arm moves forward along the path, s' > 0).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from scara.model.robot import Robot

X_FLOOR = 1e-12  # [m^2/s^2] smallest x0 of a tangent (a rest point of the previous profile)


class TorqueRows(NamedTuple):
    """The torque's coefficients along the path at the grid points, each (N, nq)."""

    a: np.ndarray  # [N m s^2/m] of u = s''
    b: np.ndarray  # [N m s^2/m^2] of x = s'^2
    c: np.ndarray  # [N m] gravity and Coulomb friction F_c sign(q')
    V: np.ndarray  # [N m s/m] viscous friction, of s' = sqrt(x)
    c_hi: np.ndarray  # [N m] c with the largest F_c sign(q') of the point and its neighbours
    c_lo: np.ndarray  # [N m] c with the smallest


def torque_rows(robot: Robot, Q: np.ndarray, Qs: np.ndarray, Qss: np.ndarray) -> TorqueRows:
    """a, b, c, V of the module docstring at the joint path's samples (RNEA per sample)."""
    model, data = robot.model, robot.data
    zero = np.zeros(model.nv)
    a, b, c = (np.empty_like(Q) for _ in range(3))
    for k, (q, qs, qss) in enumerate(zip(Q, Qs, Qss)):
        g = pin.rnea(model, data, q, zero, zero)
        a[k] = pin.rnea(model, data, q, zero, qs) - g
        b[k] = pin.rnea(model, data, q, qs, qss) - g
        c[k] = g
    sign = np.sign(Qs)
    padded = np.vstack([sign[:1], sign, sign[-1:]])
    near = np.stack([padded[:-2], padded[1:-1], padded[2:]])
    fc = robot.coulomb_friction
    return TorqueRows(a, b, c + fc * sign, robot.viscous_friction * Qs,
                      c + fc * near.max(axis=0), c + fc * near.min(axis=0))  # fmt: skip


def linear_rows(rows: TorqueRows, x0: np.ndarray, x_max: np.ndarray) -> tuple[np.ndarray, ...]:
    """(a, b, c) of the 2 nq canonical rows [upper; lower] at each grid point, each (N, 2 nq):
    the true torque is at most the upper row's value and at least the lower row's."""
    r0 = np.sqrt(np.maximum(x0, X_FLOOR))[:, None]
    rmax = np.sqrt(np.maximum(x_max, X_FLOOR))[:, None]
    V = rows.V
    tangent_b, tangent_c = V / (2.0 * r0), V * r0 / 2.0  # V times the tangent's coefficients
    chord_b = V / rmax
    pos = V >= 0.0
    b_up = rows.b + np.where(pos, tangent_b, chord_b)
    c_up = rows.c_hi + np.where(pos, tangent_c, 0.0)
    b_lo = rows.b + np.where(pos, chord_b, tangent_b)
    c_lo = rows.c_lo + np.where(pos, 0.0, tangent_c)
    return (np.hstack([rows.a, rows.a]), np.hstack([b_up, b_lo]), np.hstack([c_up, c_lo]))


def acceleration_rows(Qs: np.ndarray, Qss: np.ndarray) -> tuple[np.ndarray, ...]:
    """(a, b, c) of the joint accelerations ddq = q' s'' + q'' s'^2 as [upper; lower] rows."""
    zero = np.zeros_like(Qs)
    return (np.hstack([Qs, Qs]), np.hstack([Qss, Qss]), np.hstack([zero, zero]))


def toppra_constraint(sides: list[tuple[np.ndarray, ...]], effort: np.ndarray) -> Any:
    """A TOPP-RA linear constraint of the rows (a, b, c) of each side (upper rows <= effort,
    lower rows >= -effort), on the first-order interpolation discretisation: the rows of grid
    point k+1 also hold with the s'' of the interval [k, k+1] (Pham and Pham 2018, sec. IV).
    Two sides (the joint path's left and right limits at a grid point) hold both where q''
    jumps, from a line to an arc."""
    from toppra.constraint import DiscretizationType
    from toppra.constraint.linear_constraint import (
        LinearConstraint,
        canlinear_colloc_to_interpolate,
    )

    n = len(effort)
    F = np.diag(np.tile(np.concatenate([np.ones(n), -np.ones(n)]), len(sides)))
    g = np.tile(effort, 2 * len(sides))
    abc = tuple(np.hstack([side[j] for side in sides]) for j in range(3))

    class _Rows(LinearConstraint):
        def __init__(self) -> None:
            super().__init__()
            self.identical = True
            self.set_discretization_type(DiscretizationType.Interpolation)

        def compute_constraint_params(self, path: Any, gridpoints: np.ndarray) -> tuple:
            a, b, c = abc
            return canlinear_colloc_to_interpolate(a, b, c, F, g, None, None, gridpoints,
                                                   identical=True)  # fmt: skip

    return _Rows()
