"""What the CLIK schemes share: the :class:`Scheme` base class and the compiled pieces of a step.

A scheme is an object with one readable law: its module defines the compiled step (Pinocchio's
Jacobians in, the state advanced and the step logged), and its class says which Pinocchio
calls the step needs, its default gains and their stability bound. :func:`scara.clik.solve`
validates the arguments, allocates the run's arrays and calls ``scheme.step(k)`` on the grid.

Every step starts from the same pieces, written once here: the analytic Jacobian J_A (rows
vx, vy, vz, wz of the frame Jacobian), the pose and its error ``e = x_d - x_e`` (orientation
wrapped to (-pi, pi]), the closeness ``|sin th2| = |det J_A| / (a1 a2)`` to the singularity
and the variable damping of the damped least-squares inverse; first-order schemes end with
the explicit Euler step ``q_{k+1} = q_k + dt dq_k``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar, NamedTuple

import numpy as np
import pinocchio as pin
from numba import njit

from scara.core.kernels import wrap
from scara.model import kinematics as kin
from scara.model.robot import Robot

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
ROWS = tuple(kin.ROWS)  # rows of a 6-D frame Jacobian that form the analytic Jacobian


class ClikRun(NamedTuple):
    """The arrays one run shares between :func:`scara.clik.solve` and its scheme.

    Attributes:
        S: (2, 4) the state [q; dq], advanced in place by the step.
        R: (N, 12) the reference on the grid, R[k] = [x_d, xdot_d, xddot_d].
        Q, DQ, DDQ, X: (N, 4) logged joints, velocities, accelerations and poses.
        JH: (N, 4, 4) logged analytic Jacobians (for the manipulability afterwards).
        heading: (4,) :func:`scara.kinematics.heading_coefficients`.
    """

    S: np.ndarray
    R: np.ndarray
    Q: np.ndarray
    DQ: np.ndarray
    DDQ: np.ndarray
    X: np.ndarray
    JH: np.ndarray
    heading: np.ndarray


#: A scheme's constants as one record (:meth:`Scheme.constants`): the compiled steps read its
#: fields by name, and the record passes into them for the price of one array (a named tuple
#: costs about ten times that at each call, and separate floats about a third each).
CONSTANTS = np.dtype(
    [
        ("dt", "f8"),  # [s] the step
        ("sin_min", "f8"),  # the singularity threshold on the closeness
        ("damping", "f8"),  # lambda0 [m] of the damped inverse; < 0: none, stop there
        ("a1a2", "f8"),  # a1 a2 [m^2]: |det J_A| / (a1 a2) = |sin th2|
        ("reach", "f8"),  # a1 + a2 [m]: the pseudoinverse scheme's closeness w / (a1 + a2)
        ("k0", "f8"),  # the null-space gain of the pseudoinverse scheme
        ("heading", "f8", (4,)),  # scara.kinematics.heading_coefficients
    ]
)


def constants(
    dt: float,
    sin_min: float,
    damping: float,
    a1a2: float,
    reach: float,
    k0: float,
    heading: np.ndarray,
) -> np.ndarray:
    """A (1,) array of :data:`CONSTANTS` (what the compiled steps read as ``c[0].dt``, ...)."""
    c = np.zeros(1, CONSTANTS)
    row = c[0]
    row["dt"], row["sin_min"], row["damping"] = dt, sin_min, damping
    row["a1a2"], row["reach"], row["k0"], row["heading"] = a1a2, reach, k0, heading
    return c


class Scheme(ABC):
    """A CLIK scheme: gains, the Pinocchio calls of a step and its compiled law.

    Class attributes:
        name: the key in :data:`scara.clik.SCHEMES`.
        default_gains: gain name -> default (scalars mean a multiple of the identity).
        task_size: rows of the gain matrices (the operational components tracked).
        tracked: operational components the scheme tracks (0..3 = x, y, z, phi).
        second_order: True when the step integrates an acceleration (else ddq is taken
            from the differences of dq after the run).
    """

    name: ClassVar[str]
    default_gains: ClassVar[dict[str, float]]
    task_size: ClassVar[int] = 4
    tracked: ClassVar[tuple[int, ...]] = (0, 1, 2, 3)
    second_order: ClassVar[bool] = False

    def __init__(
        self,
        robot: Robot,
        gains: dict[str, np.ndarray],
        k0: float,
        dt: float,
        sin_min: float,
        damping: float | None,
    ) -> None:
        self.robot = robot
        self.gains = gains
        self.k0 = k0
        self.dt = dt
        self.sin_min = sin_min
        self.damping = -1.0 if damping is None else damping  # < 0: stop at a singularity
        self.geo = kin.geometry(robot)
        self.model, self.data, self.fid = robot.model, robot.model.createData(), robot.ee_frame_id
        self.placement = self.data.oMf[self.fid]  # a live view of the frame placement in data

    @abstractmethod
    def check_gains(self) -> None:
        """Refuse gains beyond the scheme's discrete stability bound (a GainError)."""

    @abstractmethod
    def bind(self, run: ClikRun) -> None:
        """Keep what :meth:`step` touches (the run's arrays, the scheme's constants)."""

    @abstractmethod
    def step(self, k: int) -> float:
        """One step at t_k: -1, or the closeness to the singularity where it stops (the step
        is then not taken)."""

    #: The compiled step ``law(k, ctx) -> float`` (a ``numba.njit(cache=True)`` function:
    #: Pinocchio through :mod:`scara.model.native.calls`, then the scheme's step), returning
    #: what :meth:`step` returns; ``ctx`` is :meth:`law_context` after :meth:`bind`. None: the
    #: run is stepped from Python (:meth:`step`).
    law: ClassVar[Any] = None
    _ctx: tuple = ()

    def law_context(self) -> tuple:
        """The compiled law's ``ctx`` (after :meth:`bind`)."""
        return self._ctx

    def native(self):
        """The robot's model in Pinocchio's C++ library (one per scheme, kept while it runs)."""
        from scara.model.native import NativeModel

        if getattr(self, "_native", None) is None:
            self._native = NativeModel(self.robot)
        return self._native

    def constants(self, run: ClikRun) -> np.ndarray:
        """The run's :data:`CONSTANTS` record."""
        geo = self.geo
        return constants(self.dt, self.sin_min, self.damping, geo.a1 * geo.a2, geo.a1 + geo.a2,
                         self.k0, run.heading)  # fmt: skip

    def hot(self, run: ClikRun) -> tuple[Any, ...]:
        """The arrays every step logs into, in the compiled steps' order."""
        return run.Q, run.DQ, run.DDQ, run.X, run.JH


@njit(cache=True)
def analytic_jacobian_rows(J6, J):
    """J_A = the rows vx, vy, vz, wz of the 6-D frame Jacobian J6, into J (4, 4)."""
    for r in range(4):
        for j in range(4):
            J[r, j] = J6[ROWS[r], j]


@njit(cache=True)
def pose_and_error(x_d, H, q, heading, x, e):
    """x = the pose at the placement H (:func:`scara.kinematics.pose_from_homogeneous`) and
    e = x_d - x with its orientation component wrapped to (-pi, pi]."""
    kin.pose_from_homogeneous(H, q, heading, x)
    for i in range(4):
        e[i] = x_d[i] - x[i]
    e[3] = wrap(e[3])


@njit(cache=True)
def sin_theta2(J, a1a2):
    """|sin th2| = |det J_A| / (a1 a2), from the planar 2 x 2 block of J_A."""
    return abs(J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) / a1a2


@njit(cache=True)
def variable_damping(s, sin_min, damping):
    """lambda^2 = lambda0^2 (1 - (s / sin_min)^2) for s < sin_min, 0 above; -1 when
    ``damping`` < 0 (none) and s < sin_min: the run stops there."""
    if s >= sin_min:
        return 0.0
    if damping < 0.0:
        return -1.0
    return damping * damping * (1.0 - (s / sin_min) ** 2)


@njit(cache=True)
def log_step(k, q, x, J, Q, X, JH):
    """Q[k] = q, X[k] = x, JH[k] = J."""
    for i in range(4):
        Q[k, i] = q[i]
        X[k, i] = x[i]
        for j in range(4):
            JH[k, i, j] = J[i, j]


@njit(cache=True)
def euler_step(k, dt, q, dq, dq_k, DQ):
    """Log DQ[k] = dq_k, then dq = dq_k and q += dt dq_k (explicit Euler)."""
    for i in range(4):
        DQ[k, i] = dq_k[i]
        dq[i] = dq_k[i]
        q[i] = q[i] + dt * dq_k[i]


def run_steps(law, ctx, k0, k1):
    """``law(k, ctx)`` for k = k0 .. k1 - 1 (a scheme's compiled step, :attr:`Scheme.law`):
    (k, closeness) at the first step that stops at a singularity, else (k1, -1.0)."""
    for k in range(k0, k1):
        c = law(k, ctx)
        if c >= 0.0:
            return k, c
    return k1, -1.0


_RUNNERS: dict = {}


def compiled_steps(law, ctx):
    """:func:`run_steps` compiled (or loaded from Numba's cache) for a law taking this
    ``ctx``: its ``law`` argument a first-class function, so one compiled loop serves every
    scheme of that signature (as :func:`scara.motion.loop.compiled_run`)."""
    from numba import typeof, types

    ftype = types.FunctionType(types.float64(types.int64, typeof(ctx)))
    law.compile(ftype.signature.args)
    sig = (ftype, typeof(ctx), types.int64, types.int64)
    runner = _RUNNERS.get(sig)
    if runner is None:
        runner = _RUNNERS[sig] = njit(sig, cache=True)(run_steps)
    return runner
