"""Closed-loop inverse kinematics (Siciliano et al., sec. 3.7): four schemes, one result type.

Example::

    >>> import scara
    >>> from scara import clik
    >>> robot = scara.load_robot()
    >>> traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    >>> ref = clik.solve(robot, traj, "second_order", dt=1e-3, duration=0.5)  # ClikResult
    >>> ref.q.shape  # joint positions at t = 0, 1 ms, ..., 0.5 s
    (501, 4)
    >>> ref.metrics()["max_position_error_m"] < 1e-5
    True
    >>> sorted(clik.SCHEMES)
    ['inverse', 'pseudoinverse', 'second_order', 'transpose']

All schemes run in discrete time on the grid t_k = k dt with the error
``e = x_d - x_e`` (orientation component wrapped to (-pi, pi]):

* ``inverse``: dq = J_A^-1 (xdot_d + K e), default K = 100 I.
* ``transpose``: dq = J_A^T K e, default K = I.
* ``pseudoinverse``: x relaxed, J = rows (y, z, phi) of J_A;
  dq = J^+ (xdot_d + K e) + (I - J^+ J) (k0 (dw_m/dq)^T + k_range (dw_r/dq)^T) with
  w_m = sqrt(det(J J^T)) the reduced manipulability and
  w_r = -1/(2n) sum_i ((q_i - qbar_i) / (q_iM - q_im))^2 the distance from the URDF joint
  limits (Siciliano eq. 3.58), default K = I, k0 = 1, k_range = 0 (manipulability alone).
* ``second_order``: ddq = J_A^-1 (xddot_d + KD edot + KP e - Jdot_A dq), edot = xdot_d - J_A dq,
  defaults KP = 50 I, KD = 150 I.

Integration rule: first-order schemes use explicit Euler, ``q_{k+1} = q_k + dt dq_k`` (the
seed's rule); the second-order scheme holds ddq_k over the step and integrates it exactly,
``q_{k+1} = q_k + dt dq_k + dt^2/2 ddq_k``, ``dq_{k+1} = dq_k + dt ddq_k``.

Singularities: J_A is inverted only while ``|det J_A| / (a1 a2) = |sin th2|`` stays above
``sin_min`` (default :data:`SIN_MIN`); for the pseudoinverse scheme, whose reduced Jacobian
loses rank elsewhere (c1 = c12 = 0), the measure is ``w_r / (a1 + a2)``. Below it the
run stops with a :class:`~scara.errors.SingularityError`, unless ``damping=lambda0`` asks for a
damped least-squares inverse ``J^T (J J^T + lambda^2 I)^-1`` with the variable damping
``lambda^2 = lambda0^2 (1 - (s / sin_min)^2)`` for ``s = |sin th2| < sin_min`` and 0 above
(Siciliano et al., sec. 3.7.1 and Chiaverini's damped least squares).

Each scheme is one class in its own module, with its law compiled there
(:mod:`scara.clik.inverse`, :mod:`~scara.clik.transpose`, :mod:`~scara.clik.pseudoinverse`,
:mod:`~scara.clik.second_order`; the shared pieces in :mod:`scara.clik.base`);
:data:`SCHEMES` maps each name to its class.
"""

from __future__ import annotations

import numpy as np

from scara.core.errors import GainError, InputError, SimulationError, SingularityError
from scara.core.validate import as_scalar, check_memory
from scara.model import kinematics as kin
from scara.model.robot import Robot, as_robot
from scara.motion.clik.base import ClikRun, Scheme
from scara.motion.clik.inverse import Inverse
from scara.motion.clik.pseudoinverse import (
    Pseudoinverse,
    reduced_manipulability,
    reduced_manipulability_gradient,
)
from scara.motion.clik.registry import SCHEMES
from scara.motion.clik.result import RUN_KEYS, ClikResult
from scara.motion.clik.second_order import SecondOrder
from scara.motion.clik.transpose import Transpose
from scara.motion.gains import as_gain_matrix, gain_scalar
from scara.motion.trajectory import Trajectory

__all__ = [
    "Inverse",
    "Pseudoinverse",
    "SecondOrder",
    "Transpose",
    "DEFAULT_GAINS",
    "SCHEMES",
    "SIN_MIN",
    "RUN_KEYS",
    "ClikResult",
    "Scheme",
    "reduced_manipulability",
    "reduced_manipulability_gradient",
    "solve",
]

#: The schemes by name, in the study's order: name -> class (a :class:`Scheme`).
DEFAULT_GAINS: dict[str, dict[str, float]] = {
    name: dict(cls.default_gains) for name, cls in SCHEMES.items()
}
SIN_MIN = 1e-3  # |sin th2| below which J_A counts as singular (th2 within 0.057 deg of 0, pi)
#: float64 values per step that a run allocates at its peak: Q, DQ, DDQ, X (16), the
#: Jacobians JH (16), the sampled reference and its stack R (24), t, and the temporaries of
#: the sampler and of the manipulability (about 14); tracemalloc measured 68 on the seed path
CLIK_COLUMNS = 16 + 16 + 24 + 1 + 14


def solve(
    robot: Robot,
    trajectory: Trajectory,
    scheme: str,
    dt: float = 1e-3,
    q0: np.ndarray | None = None,
    damping: float | None = None,
    sin_min: float = SIN_MIN,
    progress: bool = False,
    duration: float | None = None,
    **gains: float | np.ndarray,
) -> ClikResult:
    """Run a CLIK scheme along ``trajectory``.

    Args:
        scheme: ``"inverse"``, ``"transpose"``, ``"pseudoinverse"`` or ``"second_order"``.
        dt: step [s].
        q0: start configuration; default the closed-form inverse kinematics of the first pose
            with the trajectory's elbow choice (``"positive"``: th2 > 0 for the seed).
        damping: lambda0 [m] of the damped least-squares inverse near singularities; None
            stops the run there instead.
        sin_min: singularity threshold on |sin th2|.
        progress: show a tqdm progress bar.
        duration: run only the first ``duration`` seconds [s], at most the trajectory's
            (default: the whole trajectory).
        gains: ``K`` (and ``k0``, ``k_range`` for the pseudoinverse), or ``KP`` and ``KD``;
            scalars mean a multiple of the identity. Missing gains take :data:`DEFAULT_GAINS`.
            ``k0`` and ``k_range`` (scalars >= 0) weight the pseudoinverse's null-space
            objectives, the reduced manipulability and the joint-range distance (eq. 3.58):
            ``k0 > 0, k_range = 0`` (the default) the first alone, ``k0 = 0, k_range > 0`` the
            second alone, both > 0 their weighted sum.

    Raises:
        InputError: a wrong argument (type, shape, non-finite; an unknown scheme).
        GainError: a wrong gain or damping, or gains beyond the discrete stability bound.
        NotScaraError: ``robot`` is not an R R P R SCARA.
        ResourceError: the run's arrays would not fit in memory.
        SingularityError, SimulationError: the run met a singularity or diverged (naming
            the scheme, the time and the configuration).
    """
    law, g = _law(robot, trajectory, scheme, dt, damping, sin_min, progress, gains)
    cls, dt, sin_min = type(law), law.dt, law.sin_min
    t, ref, q_start = _grid(robot, trajectory, scheme, dt, duration, q0)
    run, S = _workspace(robot, trajectory, ref, q_start)
    q, dq = S  # the state, advanced in place by the scheme's compiled step
    law.bind(run)
    from scara.core.progress import on_terminal

    bar = None
    if progress and on_terminal():  # no bar frames in a log
        from tqdm import tqdm

        bar = tqdm(total=len(t), desc=f"CLIK {scheme}", unit="step", mininterval=0.5)
    try:
        k, c = _steps(law, len(t), bar)
    finally:
        if bar is not None:
            bar.close()
    if c >= 0.0:
        # a state that blew up is a divergence, not a singularity
        _check_finite(scheme, t[: k + 1], run.Q[: k + 1], run.DQ[: k + 1], robot)
        _check_finite(scheme, t[k : k + 1], q[None], dq[None], robot)
        raise SingularityError(
            f"{scheme} CLIK: J_A is singular at t = {t[k]:.3f} s, "
            f"q = {_fmt(q)} (closeness {c:.2e} < sin_min = {sin_min:g}); "
            "pass damping=... for a damped least-squares inverse"
        )
    return _result(robot, scheme, cls, g, t, ref, run, dt)


#: Steps between two returns of a compiled CLIK run to Python (signals, the progress bar):
#: at most a few tens of milliseconds of the slowest scheme.
CHUNK = 20000


def _steps(law: Scheme, n: int, bar=None) -> tuple[int, float]:
    """Steps 0 .. n - 1 of the bound scheme ``law``: compiled, CHUNK steps per call, when it
    has a compiled law (:attr:`Scheme.law`), else stepped from Python. Returns (k, closeness)
    of the step that stopped at a singularity, or (n, -1.0)."""
    if law.law is None:
        for k in range(n):
            c = law.step(k)
            if bar is not None:
                bar.update(1)
            if c >= 0.0:
                return k, c
        return n, -1.0
    from scara.motion.clik.base import compiled_steps

    ctx = law.law_context()
    runner = compiled_steps(law.law, ctx)
    for k0 in range(0, n, CHUNK):
        k1 = min(n, k0 + CHUNK)
        k, c = runner(law.law, ctx, k0, k1)
        if bar is not None:
            bar.update(k1 - k0)
        if c >= 0.0:
            return k, c
    return n, -1.0


def _law(robot, trajectory, scheme, dt, damping, sin_min, progress, gains):
    """:func:`solve`'s arguments checked, and the scheme's law built with its gains (checked
    against the discrete stability bounds); (law, the gains with their defaults)."""
    if not isinstance(scheme, str) or scheme not in SCHEMES:
        raise InputError(
            f"unknown CLIK scheme {scheme!r}; choose one of {', '.join(SCHEMES)} (argument scheme)"
        )
    robot = as_robot(robot)
    if not isinstance(trajectory, Trajectory):
        raise InputError(
            "trajectory must be a scara.trajectory.Trajectory (scara.trajectory.load), "
            f"got {type(trajectory).__name__}"
        )
    dt = as_scalar(dt, "dt", positive=True, unit="s")
    sin_min = as_scalar(sin_min, "sin_min", positive=True)
    if sin_min >= 1.0:
        raise InputError(f"sin_min must be in (0, 1) (a bound on |sin th2|), got {sin_min:g}")
    if progress is not None and not isinstance(progress, bool | np.bool_):
        raise InputError(f"progress must be True or False, got {progress!r}")
    unknown = set(gains) - set(DEFAULT_GAINS[scheme])
    if unknown:
        raise GainError(
            f"{scheme} takes gains {sorted(DEFAULT_GAINS[scheme])}, not {sorted(unknown)}"
        )
    if damping is not None:
        damping = gain_scalar(damping, "damping", unit="m")
        if damping <= 0:
            raise GainError(f"damping must be > 0 m (or None), got {damping!r}")
    g = {**DEFAULT_GAINS[scheme], **gains}
    cls = SCHEMES[scheme]
    weights = {}  # the pseudoinverse's null-space weights: scalars >= 0, not gain matrices
    for name in ("k0", "k_range"):
        weights[name] = gain_scalar(g.get(name, 0.0), name)
        if weights[name] < 0:
            raise GainError(f"{name} must be >= 0, got {weights[name]!r}")
    check_null_space_weights(robot, weights, dt)
    mats = {k: as_gain_matrix(v, cls.task_size, k) for k, v in g.items() if k not in weights}
    extra = {"k_range": weights["k_range"]} if "k_range" in g else {}
    law = cls(robot, mats, weights["k0"], dt, sin_min, damping, **extra)
    law.check_gains()
    return law, g


def _grid(robot, trajectory, scheme, dt, duration, q0):
    """The run's time grid (the path, or its first ``duration`` seconds), checked against the
    memory budget, the sampled reference on it, and the checked start ``q0`` (or None)."""
    span = trajectory.duration
    if duration is not None:
        d = as_scalar(duration, "duration", positive=True, unit="s")
        if d > span + 0.5 * dt:  # a CLIK run follows its path: nothing to follow after it
            raise InputError(
                f"duration = {d:g} s is longer than the trajectory ({span:g} s); give at most "
                "its duration (or none)"
            )
        span = min(span, d)
    steps_f = span / dt
    check_memory(
        8.0 * (steps_f + 1) * CLIK_COLUMNS,
        f"{scheme} CLIK ({span:g} s at dt = {dt:g} s, {steps_f + 1:.3g} steps)",
    )
    q_start = None if q0 is None else kin._check_q(robot, q0, "q0")
    n = int(round(steps_f)) + 1
    t = np.arange(n) * dt
    return t, trajectory.sample(t), q_start


def _workspace(robot, trajectory, ref, q_start):
    """The run's arrays (:class:`ClikRun`) and its state S = [q; dq], q from ``q_start`` or
    the closed-form inverse kinematics of the first pose with the path's elbow."""
    n = len(ref.x)
    q = kin.inverse_kinematics(robot, ref.x[0], trajectory.elbow) if q_start is None else q_start
    S = np.zeros((2, 4))
    S[0] = q
    run = ClikRun(
        S=S,
        R=np.hstack([ref.x, ref.xdot, ref.xddot]),
        Q=np.zeros((n, 4)),
        DQ=np.zeros((n, 4)),
        DDQ=np.zeros((n, 4)),
        X=np.zeros((n, 4)),
        JH=np.zeros((n, 4, 4)),  # J_A along the run: manipulability is computed from it afterwards
        heading=np.array(kin.heading_coefficients(robot)),
    )
    return run, S


def _result(robot, scheme, cls, g, t, ref, run, dt) -> ClikResult:
    """The run's result: the logged joints, ddq for a first-order scheme (the difference of
    the held velocity), the planar and the reduced manipulability from the logged J_A."""
    Q, DQ, DDQ, JH = run.Q, run.DQ, run.DDQ, run.JH
    _check_finite(scheme, t, Q, DQ, robot)
    if not cls.second_order:  # the velocity held over [t_k, t_k+1): its difference is ddq
        DDQ[:-1] = np.diff(DQ, axis=0) / dt
    W = np.abs(np.linalg.det(JH[:, :2, :2]))
    Jr = JH[:, 1:, :]
    WR = np.sqrt(np.maximum(0.0, np.linalg.det(Jr @ Jr.transpose(0, 2, 1))))
    return ClikResult(
        scheme=scheme,
        t=t,
        q=Q,
        dq=DQ,
        ddq=DDQ,
        x=run.X,
        x_ref=ref.x,
        manipulability=W,
        manipulability_reduced=WR,
        tracked=cls.tracked,
        gains={k: (np.asarray(v).tolist()) for k, v in g.items()},
        q_lower=robot.q_lower.copy(),
        q_upper=robot.q_upper.copy(),
    )


def check_null_space_weights(robot: Robot, weights: dict[str, float], dt: float) -> None:
    """Upper bounds on the pseudoinverse's null-space weights at ``dt``.

    The null-space term is a gradient ascent of its objective by explicit Euler, q += dt k
    dw/dq. For the joint-range objective (quadratic, curvature 1 / (n range_i^2)) it is
    stable iff ``k_range dt < 2 n range_i^2`` on every joint with a finite range; for the
    manipulability, whose curvature on the arm is of order one per rad^2, ``k0 dt`` is held
    below 1 (one step moves q by at most the gradient itself). Beyond either, the run would
    only diverge or chatter.
    """
    k0, kr = weights.get("k0", 0.0), weights.get("k_range", 0.0)
    if k0 * dt > 1.0:
        raise GainError(
            f"k0 = {k0:g} is too large for dt = {dt:g} s: k0 dt = {k0 * dt:.3g} must be at most "
            f"1 (the largest k0 here is {1.0 / dt:.4g})"
        )
    span = robot.q_upper - robot.q_lower
    span = span[np.isfinite(span) & (span > 0)]
    if kr and span.size:
        k_max = 2.0 * robot.nq * float(np.min(span)) ** 2 / dt
        if kr >= k_max:
            raise GainError(
                f"k_range = {kr:g} is beyond the stability bound of the joint-range ascent at "
                f"dt = {dt:g} s: k_range < 2 n min(range^2) / dt = {k_max:.4g}"
            )


def _check_finite(scheme: str, t: np.ndarray, Q: np.ndarray, DQ: np.ndarray, robot: Robot) -> None:
    """A SimulationError naming the scheme, the first time and joint where q or dq is not finite."""
    if np.isfinite(Q).all() and np.isfinite(DQ).all():
        return
    bad = ~(np.isfinite(Q) & np.isfinite(DQ))
    k, i = (int(v) for v in np.argwhere(bad)[0])
    raise SimulationError(
        f"{scheme} CLIK diverged at t = {t[k]:.3f} s: joint {robot.joint_names[i]!r} is not "
        f"finite (q = {_fmt(Q[k])}, dq = {_fmt(DQ[k])}); "
        "likely cause: gains or damping too large for dt, or a reference out of reach"
    )


def _fmt(v: np.ndarray) -> str:
    """A vector in 6 significant digits (np.round overflows to inf near 1e303)."""
    return "[" + ", ".join(f"{float(x):.6g}" for x in v) + "]"
