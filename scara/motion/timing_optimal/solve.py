"""The time-optimal timing s(t) along a joint path: TOPP-RA (Pham and Pham 2018) under the
URDF's effort and velocity limits and, where given, acceleration limits.

The path is cut at its corners (a turn of the tangent: the arm must stop there) into pieces
timed rest to rest, one after the other. Each piece is sampled on a grid of the path
measure that holds every primitive's ends; at each grid point the torque rows of
:mod:`.constraints` bound the full dynamic model's torque (link inertias, the rotor
inertia as armature, the payload, gravity, Coulomb and viscous friction). Viscous friction
is linear in s', not in s'^2: it is bounded by a tangent and a chord of sqrt, so the rows
are conservative (sound); the tangent is then moved onto the optimal profile and the
problem solved again (:data:`PASSES` at most), each pass at least as fast as the one before.
"""

from __future__ import annotations

import numpy as np

from scara.core.errors import InputError, TimingError
from scara.model.robot import Robot
from scara.motion.timing_optimal.constraints import (
    TorqueRows,
    acceleration_rows,
    linear_rows,
    toppra_constraint,
    torque_rows,
)
from scara.motion.timing_optimal.path import JointPath
from scara.motion.timing_optimal.timing import OptimalTiming, Piece

PASSES = 4  # TOPP-RA solves per piece at most (the first with the tangents at x_max)
CONVERGED = 1e-5  # relative change of a piece's time that ends the passes
GRID_STEP = 1e-3  # [m] default spacing of the grid along the path measure
MIN_POINTS = 100  # grid points per piece at least


def check_limits(robot: Robot, acceleration_limit: np.ndarray | None) -> np.ndarray | None:
    """Refuse effort or velocity limits that are unbounded or not positive (a URDF may give
    effort = 0 or leave a limit out); return the acceleration limits checked, or None."""
    for what, lim, unit in (("effort", robot.effort_limit, "N m or N"),
                            ("velocity", robot.velocity_limit, "rad/s or m/s")):  # fmt: skip
        lim = np.asarray(lim, dtype=float)
        bad = np.flatnonzero(~np.isfinite(lim) | ~(lim > 0.0))
        if bad.size:
            i = int(bad[0])
            raise InputError(
                f"{robot.urdf_path.name}: joint {robot.joint_names[i]!r} has {what} limit "
                f"{lim[i]:g} {unit}; a time-optimal timing needs every joint's {what} limit "
                "finite and > 0 in the URDF's <limit>"
            )
    if acceleration_limit is None:
        return None
    acc = np.asarray(acceleration_limit, dtype=float)
    if acc.shape != (robot.nq,) or not np.all(acc > 0.0) or np.any(np.isnan(acc)):
        raise InputError(
            f"acceleration_limit must be {robot.nq} numbers > 0 (inf: none), got {acc.tolist()}"
        )
    return acc


def time_optimal(robot: Robot, path: JointPath, grid_step: float = GRID_STEP,
                 acceleration_limit: np.ndarray | None = None) -> OptimalTiming:  # fmt: skip
    """The fastest timing of ``path`` within the limits of ``robot`` (see the module docstring).

    Args:
        robot: the arm, its payload included (its effort, velocity and friction data).
        path: the joint path (its ``robot`` gives the kinematics).
        grid_step: spacing of the grid along the path measure [m].
        acceleration_limit: (nq,) joint acceleration limits [rad/s^2 or m/s^2] (inf: none).

    Raises:
        InputError: a limit is unbounded or not positive, a bad ``grid_step``.
        TimingError: no timing is feasible: the arm cannot hold a pose of the path at rest
            (names the joint and the place), or TOPP-RA finds no controllable profile.
    """
    acc = check_limits(robot, acceleration_limit)
    if not (isinstance(grid_step, float | int) and 0.0 < grid_step < path.length):
        raise InputError(f"grid_step must be in (0, {path.length:.4g}) m, got {grid_step!r}")
    cuts = [0, *path.corners(), len(path.primitives)]
    pieces, t0 = [], 0.0
    for a, b in zip(cuts[:-1], cuts[1:]):
        piece = _solve_piece(robot, path, path.bounds[a], path.bounds[b], grid_step, acc, t0)
        pieces.append(piece)
        t0 = piece.t[-1]
    return OptimalTiming(path=path, pieces=pieces, effort_limit=robot.effort_limit.copy(),
                         velocity_limit=robot.velocity_limit.copy(),
                         acceleration_limit=acc)  # fmt: skip


def _grid(path: JointPath, s0: float, s1: float, step: float) -> np.ndarray:
    inner = path.bounds[(path.bounds > s0) & (path.bounds < s1)]
    knots = np.concatenate([[s0], inner, [s1]])
    parts = [np.linspace(a, b, max(2, int(np.ceil((b - a) / step)) + 1))[:-1]
             for a, b in zip(knots[:-1], knots[1:])]  # fmt: skip
    grid = np.concatenate([*parts, [s1]])
    if len(grid) < MIN_POINTS:
        grid = np.union1d(np.linspace(s0, s1, MIN_POINTS), knots)
    return grid


def _check_static(robot: Robot, path: JointPath, grid: np.ndarray, c: np.ndarray) -> None:
    """The arm must at least hold each pose at rest: |g(q)| below the effort limit."""
    over = np.abs(c) >= robot.effort_limit
    if np.any(over):
        k, i = (int(v) for v in np.argwhere(over)[0])
        x, _, _ = path.poses(grid[k : k + 1])
        unit = "N m" if robot.joint_kind(i) == "R" else "N"
        raise TimingError(
            f"joint {robot.joint_names[i]!r} needs {abs(c[k, i]):.4g} {unit} to hold the arm "
            f"at rest at pose {np.round(x[0], 4).tolist()} (payload {robot.payload:g} kg), "
            f"above its effort limit of {robot.effort_limit[i]:g} {unit}: no timing is feasible"
        )


def _side(path: JointPath, grid: np.ndarray, side: str) -> tuple[np.ndarray, ...]:
    """The joint path at the grid of a piece from ``side``; the piece's first point from
    the right and its last from the left whatever ``side`` (the piece lies between them)."""
    Q, Qs, Qss = (a.copy() for a in path.joints(grid, side))
    first, last = path.joints(grid[:1], "right"), path.joints(grid[-1:], "left")
    for a, f, e in zip((Q, Qs, Qss), first, last):
        a[0], a[-1] = f[0], e[0]
    return Q, Qs, Qss


def _solve_piece(robot: Robot, path: JointPath, s0: float, s1: float, step: float,
                 acc: np.ndarray | None, t0: float) -> Piece:  # fmt: skip
    import toppra

    grid = _grid(path, s0, s1, step)
    sides = [_side(path, grid, "left"), _side(path, grid, "right")]
    rows = [torque_rows(robot, *side) for side in sides]
    _check_static(robot, path, grid, rows[1].c)
    Qs = np.maximum(np.abs(sides[0][1]), np.abs(sides[1][1]))
    with np.errstate(divide="ignore"):
        x_max = np.min((robot.velocity_limit / Qs) ** 2, axis=1)
    x_max = np.minimum(x_max, 1e12)
    adapter = _ToppraPath(path, grid, sides[1])
    vlim = np.stack([-robot.velocity_limit, robot.velocity_limit], axis=1)
    fixed = [toppra.constraint.JointVelocityConstraint(vlim)]  # q' is continuous in a piece
    if acc is not None:  # q'' jumps where the curvature does: both sides, as the torque
        fixed.append(toppra_constraint([acceleration_rows(side[1], side[2]) for side in sides],
                                       np.where(np.isfinite(acc), acc, 1e300)))  # fmt: skip

    def run(sides: list[TorqueRows], x0: np.ndarray) -> np.ndarray | None:
        abc = [linear_rows(r, x0, x_max) for r in sides]
        torque = toppra_constraint(abc, robot.effort_limit)
        algo = toppra.algorithm.TOPPRA([*fixed, torque], adapter, gridpoints=grid,
                                       solver_wrapper="seidel")  # fmt: skip
        _, sd, _ = algo.compute_parameterization(0.0, 0.0)
        return None if sd is None else np.maximum(sd, 0.0)

    # a first pass without viscous friction places the tangents (it is not itself sound)
    sd = run([r._replace(V=np.zeros_like(r.V)) for r in rows], x_max)
    best = None
    for _ in range(PASSES if sd is not None else 0):
        assert sd is not None
        sd_next = run(rows, sd**2)
        if sd_next is None:
            break
        piece = Piece.from_profile(grid, sd_next, t0, rows, Qs)
        done = best is not None and piece.duration > best.duration * (1.0 - CONVERGED)
        if best is None or piece.duration < best.duration:
            best = piece
        if done:
            break
        sd = sd_next
    if best is None:
        raise TimingError(
            f"TOPP-RA finds no feasible timing of the path from s = {s0:.4g} m to {s1:.4g} m: "
            "the limits cannot start or stop the arm there (its controllable set is empty)"
        )
    return best


class _ToppraPath:
    """The joint path as TOPP-RA's geometric path (evaluated once on the grid)."""

    def __init__(self, path: JointPath, grid: np.ndarray, joints: tuple) -> None:
        self._path, self._grid, self._joints = path, grid, joints
        self.dof = path.robot.nq
        self.path_interval = np.array([grid[0], grid[-1]])

    def __call__(self, s: np.ndarray | float, order: int = 0) -> np.ndarray:
        s_arr = np.atleast_1d(np.asarray(s, dtype=float))
        if s_arr.shape == self._grid.shape and np.array_equal(s_arr, self._grid):
            out = self._joints[order]
        else:
            out = self._path.joints(s_arr)[order] if order < 3 else np.zeros((len(s_arr), self.dof))
        return out[0] if np.ndim(s) == 0 else out
