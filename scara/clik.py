"""Closed-loop inverse kinematics (Siciliano et al., sec. 3.7): four schemes, one result type.

All schemes run in discrete time on the grid t_k = k dt with the error
``e = x_d - x_e`` (orientation component wrapped to (-pi, pi]):

* ``inverse``: dq = J_A^-1 (xdot_d + K e), default K = 100 I.
* ``transpose``: dq = J_A^T K e, default K = I.
* ``pseudoinverse``: x relaxed, J = rows (y, z, phi) of J_A;
  dq = J^+ (xdot_d + K e) + (I - J^+ J) k0 (dw/dq)^T with w = sqrt(det(J J^T)),
  default K = I, k0 = 1.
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from scara import _kernels
from scara import kinematics as kin
from scara.errors import GainError, InputError, ScaraError, SimulationError, SingularityError
from scara.gains import (
    as_gain_matrix,
    check_first_order_bound,
    check_second_order_bound,
    gain_scalar,
)
from scara.robot import Robot
from scara.runfile import load_npz, save_npz
from scara.trajectory import Trajectory
from scara.validate import as_robot, as_scalar, check_memory

SCHEMES = ("inverse", "transpose", "pseudoinverse", "second_order")
DEFAULT_GAINS: dict[str, dict[str, float]] = {
    "inverse": {"K": 100.0},
    "transpose": {"K": 1.0},
    "pseudoinverse": {"K": 1.0, "k0": 1.0},
    "second_order": {"KP": 50.0, "KD": 150.0},
}
SIN_MIN = 1e-3  # |sin th2| below which J_A counts as singular (th2 within 0.057 deg of 0, pi)
RUN_KEYS = ("t", "q", "dq", "ddq", "x", "x_ref", "manipulability")
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: float64 values per step that a run allocates at its peak: Q, DQ, DDQ, X (16), the
#: Jacobians JH (16), the sampled reference and its stack R (24), t, and the temporaries of
#: the sampler and of the manipulability (about 14); tracemalloc measured 68 on the seed path
CLIK_COLUMNS = 16 + 16 + 24 + 1 + 14


@dataclass
class ClikResult:
    """Joint references from a CLIK run, with their metrics.

    Attributes:
        scheme: one of :data:`SCHEMES`.
        t: (N,) [s].  q, dq, ddq: (N, 4) joint positions, velocities, accelerations.
        x: (N, 4) pose reached ``[x, y, z, phi]``.  x_ref: (N, 4) desired pose.
        manipulability: (N,) w of the planar arm, |a1 a2 sin th2| [m^2].
        manipulability_reduced: (N,) w of the (y, z, phi) rows that the pseudoinverse scheme
            maximises.
        tracked: operational components the scheme tracks (0..3 = x, y, z, phi).
        gains: the gains used (scalars or lists).
    """

    scheme: str
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    x: np.ndarray
    x_ref: np.ndarray
    manipulability: np.ndarray
    manipulability_reduced: np.ndarray
    tracked: tuple[int, ...] = (0, 1, 2, 3)
    gains: dict = field(default_factory=dict)

    def error(self) -> np.ndarray:
        """(N, 4) pose error x_ref - x, orientation wrapped to (-pi, pi]."""
        return kin._pose_error(self.x_ref, self.x)

    def position_error(self) -> np.ndarray:
        """(N,) norm of the tracked position components of the error [m]."""
        pos = [i for i in self.tracked if i < 3]
        return np.linalg.norm(self.error()[:, pos], axis=1)

    def metrics(self) -> dict[str, float]:
        """Max and RMS position error [m], max orientation error [rad], mean manipulability."""
        ep = self.position_error()
        out = {
            "max_position_error_m": float(ep.max()),
            "rms_position_error_m": float(np.sqrt(np.mean(ep**2))),
            "max_orientation_error_rad": float(np.abs(self.error()[:, 3]).max()),
            "mean_manipulability": float(self.manipulability.mean()),
            "mean_manipulability_reduced": float(self.manipulability_reduced.mean()),
        }
        if 0 not in self.tracked:
            out["max_relaxed_x_deviation_m"] = float(np.abs(self.error()[:, 0]).max())
        return out

    def save(self, path) -> None:
        """Write the run to ``path`` (.npz) with the DESIGN.md keys."""
        import json

        arrays = {k: getattr(self, k) for k in RUN_KEYS}
        arrays["manipulability_reduced"] = self.manipulability_reduced
        arrays["scheme"] = np.array(self.scheme)
        arrays["tracked"] = np.array(self.tracked)
        arrays["gains"] = np.array(json.dumps(self.gains))
        save_npz(path, arrays)

    @classmethod
    def load(cls, path) -> ClikResult:
        """Read a run written by :meth:`save`, checked (scara.runfile.RUN_SCHEMA).

        Raises:
            RunFileError: the file is missing, corrupt or not a sound run (names the array).
        """
        import json

        from scara.errors import RunFileError

        a = load_npz(path, RUN_KEYS + ("scheme",), nv=4)
        if str(a["scheme"]) not in SCHEMES:
            raise RunFileError(
                f"{path}: array 'scheme' is {str(a['scheme'])[:40]!r}, not one of {SCHEMES}"
            )
        tracked = a.get("tracked", np.arange(4))
        if len(set(tracked.tolist())) != len(tracked):
            raise RunFileError(f"{path}: array 'tracked' repeats a component: {tracked.tolist()}")
        return cls(
            scheme=str(a["scheme"]),
            t=a["t"],
            q=a["q"],
            dq=a["dq"],
            ddq=a["ddq"],
            x=a["x"],
            x_ref=a["x_ref"],
            manipulability=a["manipulability"],
            manipulability_reduced=a.get("manipulability_reduced", np.zeros_like(a["t"])),
            tracked=tuple(int(i) for i in tracked),
            gains=json.loads(str(a["gains"])) if "gains" in a else {},
        )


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
        duration: run only the first ``duration`` seconds [s] (default: the whole trajectory).
        gains: ``K`` (and ``k0`` for the pseudoinverse), or ``KP`` and ``KD``; scalars mean a
            multiple of the identity. Missing gains take :data:`DEFAULT_GAINS`.

    Raises:
        InputError: a wrong argument (type, shape, non-finite; an unknown scheme).
        GainError: a wrong gain or damping, or gains beyond the discrete stability bound.
        NotScaraError: ``robot`` is not an R R P R SCARA.
        ResourceError: the run's arrays would not fit in memory.
        SingularityError, SimulationError: the run met a singularity or diverged (naming
            the scheme, the time and the configuration).
    """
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
    geo = kin.geometry(robot)
    m = 3 if scheme == "pseudoinverse" else 4
    mats = {k: as_gain_matrix(v, m, k) for k, v in g.items() if k != "k0"}
    k0 = gain_scalar(g.get("k0", 0.0), "k0")
    if k0 < 0:
        raise GainError(f"k0 must be >= 0, got {k0!r}")
    if scheme in ("inverse", "pseudoinverse"):
        check_first_order_bound(mats["K"], dt, "K")
    elif scheme == "transpose":  # error map I - dt J J^T K: bound ||J||^2 by its Frobenius norm
        jmax2 = (geo.a1 + geo.a2) ** 2 + geo.a2**2 + 1.0 + 3.0
        check_first_order_bound(mats["K"], dt * jmax2, "K", note=f"with ||J_A||^2 <= {jmax2:.3g}")
    else:
        check_second_order_bound(mats["KP"], mats["KD"], dt)

    span = trajectory.duration
    if duration is not None:
        span = min(span, as_scalar(duration, "duration", positive=True, unit="s"))
    steps_f = span / dt
    check_memory(
        8.0 * (steps_f + 1) * CLIK_COLUMNS,
        f"{scheme} CLIK ({span:g} s at dt = {dt:g} s, {steps_f + 1:.3g} steps)",
    )
    q_start = None if q0 is None else kin._check_q(robot, q0, "q0")
    n = int(round(steps_f)) + 1
    t = np.arange(n) * dt
    ref = trajectory.sample(t)
    q = kin.inverse_kinematics(robot, ref.x[0], trajectory.elbow) if q_start is None else q_start
    # the per-step arithmetic runs in one compiled call (scara._kernels.clik_step) after
    # the Pinocchio calls
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    placement = data.oMf[fid]  # a live view of the frame placement in data
    Q, DQ, DDQ, X = (np.zeros((n, 4)) for _ in range(4))
    JH = np.zeros((n, 4, 4))  # J_A along the run: manipulability is computed from it afterwards
    S = np.zeros((2, 4))
    S[0] = q
    q, dq = S[0], S[1]  # the state, advanced in place by the kernel
    R = np.hstack([ref.x, ref.xdot, ref.xddot])
    K = np.zeros((2, 4, 4))
    K[0, :m, :m] = mats["KP" if scheme == "second_order" else "K"]
    if scheme == "second_order":
        K[1] = mats["KD"]
    C = np.zeros(len(_kernels.CLIK_CONSTANTS))
    C[:5] = dt, sin_min, -1.0 if damping is None else damping, geo.a1, geo.a2
    C[5:] = *kin.heading_coefficients(robot), k0
    code = _kernels.CLIK_SCHEMES.index(scheme)
    moving_joints = _gradient_joints(robot) if scheme == "pseudoinverse" else ()
    moving = np.array(moving_joints, dtype=np.int64)
    D1, D2 = np.zeros((6, 4)), np.zeros((6, 4))
    steps = range(n)
    if progress:
        from tqdm import tqdm

        steps = tqdm(steps, desc=f"CLIK {scheme}", unit="step", mininterval=0.5)
    jac, jac_dot, frame_jac, jac_variation = (
        pin.computeFrameJacobian,
        pin.computeJointJacobiansTimeVariation,
        pin.getFrameJacobian,
        pin.getFrameJacobianTimeVariation,
    )
    step = _kernels.clik_step
    for k in steps:
        if code == 3:  # joint Jacobians and their time variation in one pass, then the frame's
            jac_dot(model, data, q, dq)
            J6 = frame_jac(model, data, fid, LWA)  # also places the frame
            D1 = jac_variation(model, data, fid, LWA)
        else:
            J6 = jac(model, data, q, fid, LWA)  # also places the frame
        if code == 2:
            D1, D2 = _jacobian_partials(model, data, q, fid, moving_joints)
        c = step(k, code, J6, placement.homogeneous, D1, D2, moving, S, R, K, C, Q, DQ, DDQ, X, JH)
        if c >= 0.0:
            # a state that blew up is a divergence, not a singularity
            _check_finite(scheme, t[: k + 1], Q[: k + 1], DQ[: k + 1], robot)
            _check_finite(scheme, t[k : k + 1], q[None], dq[None], robot)
            raise SingularityError(
                f"{scheme} CLIK: J_A is singular at t = {t[k]:.3f} s, "
                f"q = {_fmt(q)} (closeness {c:.2e} < sin_min = {sin_min:g}); "
                "pass damping=... for a damped least-squares inverse"
            )
    _check_finite(scheme, t, Q, DQ, robot)
    if scheme != "second_order":  # the velocity held over [t_k, t_k+1): its difference is ddq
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
        x=X,
        x_ref=ref.x,
        manipulability=W,
        manipulability_reduced=WR,
        tracked=(1, 2, 3) if scheme == "pseudoinverse" else (0, 1, 2, 3),
        gains={k: (np.asarray(v).tolist()) for k, v in g.items()},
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


def reduced_manipulability(robot: Robot, q: np.ndarray) -> float:
    """w = sqrt(det(J J^T)) of the rows (y, z, phi) of J_A."""
    Jr = kin.analytic_jacobian(robot, q)[1:]
    return float(np.sqrt(max(0.0, np.linalg.det(Jr @ Jr.T))))


_BASIS = [np.ascontiguousarray(v) for v in np.eye(4)]


def _moving_partials(robot: Robot) -> tuple[int, ...]:
    """Joints i with dJ_A/dq_i not identically zero (cached per robot).

    Probed at three seeded random configurations; a partial derivative of the (analytic)
    Jacobian that vanishes there vanishes identically (for the SCARA: d3 and th4 move no
    joint axis and leave the frame origin on the th4 axis).
    """
    cached = getattr(robot, "_moving_partials", None)
    if cached is not None:
        return cached
    m, d = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    moving = set()
    for _ in range(3):
        q = rng.uniform(robot.q_lower, robot.q_upper)
        for i in range(4):
            pin.computeJointJacobiansTimeVariation(m, d, q, _BASIS[i])
            dJ = pin.getFrameJacobianTimeVariation(m, d, robot.ee_frame_id, LWA)
            if np.abs(dJ[kin.ROWS]).max() > 1e-12:
                moving.add(i)
    robot._moving_partials = tuple(sorted(moving))  # type: ignore[attr-defined]
    return robot._moving_partials  # type: ignore[attr-defined]


_NO_PARTIAL = np.zeros((6, 4))


def _gradient_joints(robot: Robot) -> tuple[int, ...]:
    """The (at most two) joints whose Jacobian partials the manipulability gradient needs."""
    joints = _moving_partials(robot)
    if len(joints) > 2:
        raise ScaraError(f"the manipulability gradient supports 2 moving joints, got {joints}")
    return joints


def _jacobian_partials(m, d, q, fid, joints) -> tuple[np.ndarray, np.ndarray]:
    """The 6-D frame Jacobian partials dJ/dq_i for the joints i (zeros for a missing one)."""
    out = [_NO_PARTIAL, _NO_PARTIAL]
    for i, j in enumerate(joints):
        pin.computeJointJacobiansTimeVariation(m, d, q, _BASIS[j])
        out[i] = pin.getFrameJacobianTimeVariation(m, d, fid, LWA)
    return out[0], out[1]


def reduced_manipulability_gradient(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(4,) analytic gradient dw/dq of :func:`reduced_manipulability`.

    dw/dq_i = w tr(J^+ dJ/dq_i) with J^+ = J^T (J J^T)^-1, so tr(J^+ dJ_i) is the sum of
    the entries of ((J J^T)^-1 J) * dJ_i; dJ/dq_i comes from Pinocchio's Jacobian time
    variation along the unit velocity e_i (the pseudoinverse scheme's kernel uses the same
    compiled function).
    """
    q = np.ascontiguousarray(kin._check_q(robot, q))
    m, d, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    Jr = np.ascontiguousarray(pin.computeFrameJacobian(m, d, q, fid, LWA)[kin.ROWS][1:])
    A = Jr @ Jr.T
    w = math.sqrt(max(0.0, float(np.linalg.det(A))))
    joints = _gradient_joints(robot)
    D1, D2 = _jacobian_partials(m, d, q, fid, joints)
    grad = np.zeros(4)
    moving = np.array(joints, dtype=np.int64)
    _kernels.reduced_manipulability_gradient(Jr, A, w, D1, D2, moving, grad)
    return grad
