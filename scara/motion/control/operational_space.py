"""Operational-space inverse dynamics control with integral action (Siciliano et al., sec. 8.6.2;
seed section 6.4).

``u = B(q) y + n(q, dq)``,
``y = J_A^-1 (xddot_d + KD edot + KP e + KI integral(e) - Jdot_A dq)``, e = x_d - x_e with
the orientation wrapped to (-pi, pi], edot = xdot_d - J_A dq; the integral is accumulated by
explicit Euler at the control rate. The acceleration is the second-order CLIK law with the
integral as an extra term (:func:`scara.clik.second_order.second_order_acceleration`, written
once there); :func:`operational_space_acceleration` adds the pose, the error and the integral.
:func:`integrate_error` advances the integral with anti-windup (on by default): it holds
while the commanded torque exceeds an effort limit of the URDF, where the plant saturates it,
and after a step the plant reports it did not apply as commanded (its applied and commanded
torque logs, bound by the simulator: :meth:`OperationalSpaceController.bind_plant_log`).

The joint reference q_ref (:meth:`OperationalSpaceController.reference_arrays`) is the
closed-form inverse kinematics of x_d with the trajectory's elbow: the configuration the pose
reference implies, for the joint-error metrics and the replay's ghost.

Gains (the seed does not give them): with a perfect model the error obeys
``e''' + KD e'' + KP e' + KI e = 0``; :data:`DEFAULT_GAINS` place a triple pole at
-omega = -10 rad/s: KD = 3 omega, KP = 3 omega^2, KI = omega^3. The plain law keeps KP and
KD and sets KI = 0 (a double pole pair with damping 0.87). Against an uncompensated load
whose force the model misses, the plain law settles where ``B^ J_A^-1 KP e`` balances it:
for the 3 kg payload e_z = 3 * 9.81 / (B^_33 KP) ~ 1.2 cm; the integral removes it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from scara.core.errors import InputError, SingularityError, UnreachablePoseError
from scara.core.kernels import add_friction
from scara.model import kinematics as kin
from scara.model.native import NativeModel
from scara.model.native.calls import frame_jacobians, rnea
from scara.model.robot import Robot
from scara.motion import clik
from scara.motion.clik.base import analytic_jacobian_rows, pose_and_error, sin_theta2
from scara.motion.clik.second_order import WORK_SHAPE, second_order_acceleration
from scara.motion.control.base import (
    CompiledLaw,
    Controller,
    check_acceleration_gains,
    diagonal_gain,
)
from scara.motion.control.tuning import bandwidth, either

OMEGA = 10.0  # [rad/s]
DEFAULT_GAINS = {"kp": 3 * OMEGA**2, "kd": 3 * OMEGA, "ki": OMEGA**3}
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
SIN_MIN = clik.SIN_MIN  # |sin th2| below which J_A is not inverted


#: The law's constants as one record (:func:`law_constants`): Numba reads its fields by name,
#: and the record passes into the compiled law for the price of one array (a named tuple of
#: arrays costs about ten times that at each call).
LAW_CONSTANTS = np.dtype(
    [
        ("KP", "f8", (4, 4)),  # [1/s^2]
        ("KD", "f8", (4, 4)),  # [1/s]
        ("KI", "f8", (4,)),  # [1/s^3] the diagonal of KI
        ("heading", "f8", (4,)),  # scara.kinematics.heading_coefficients
        ("a1a2", "f8"),  # a1 a2 [m^2]
        ("sin_min", "f8"),  # |sin th2| below which J_A is not inverted
    ]
)


def law_constants(KP, KD, KI, heading, a1a2: float, sin_min: float) -> np.ndarray:
    """The constants of :func:`operational_space_acceleration`: a (1,) array of
    :data:`LAW_CONSTANTS`."""
    c = np.zeros(1, LAW_CONSTANTS)
    c["KP"][0], c["KD"][0], c["KI"][0], c["heading"][0] = KP, KD, KI, heading
    c["a1a2"][0], c["sin_min"][0] = a1a2, sin_min
    return c


#: Rows of the law's workspace W (4 columns): the error, its integral, the acceleration y
#: the law commands, the actuators' limits the anti-windup holds at; then the pose x, the
#: integral term KI integral(e) and J_A (four rows), so that the loop allocates nothing.
LAW_ROWS = ("e", "integral", "y", "limit", "x", "bias", "J0", "J1", "J2", "J3")


@njit(cache=True)
def operational_space_acceleration(k, J6, Jdot6, H, q, dq, R, constants, W, work):
    """``y = J_A^-1 (xddot_d + KD edot + KP e + KI integral(e) - Jdot_A dq)`` at step k, into y.

    e = x_d - x_e (orientation wrapped), edot = xdot_d - J_A dq; e, the integral and y are
    rows of the workspace W (:data:`LAW_ROWS`). Returns |sin th2|; below sin_min it stops
    there, y untouched. The integral advances afterwards, once the torque is known
    (:func:`integrate_error`).

    Args:
        J6, Jdot6: (6, 4) the frame Jacobian and its time variation at (q, dq).
        H: (4, 4) the end-effector placement.  R: (N, 12), R[k] = [x_d, xdot_d, xddot_d].
        constants: KP, KD, KI, heading, a1a2, sin_min (:func:`law_constants`).
        work: (4, 8) the solve's scratch (:data:`scara.clik.second_order.WORK_SHAPE`).
    """
    c = constants[0]
    e, integral, y, x, bias, J = W[0], W[1], W[2], W[4], W[5], W[6:10]
    analytic_jacobian_rows(J6, J)
    pose_and_error(R[k, 0:4], H, q, c.heading, x, e)
    s = sin_theta2(J, c.a1a2)
    if s < c.sin_min:
        return s
    for i in range(4):
        bias[i] = c.KI[i] * integral[i]
    second_order_acceleration(J, Jdot6, dq, e, R[k, 4:8], R[k, 8:12], c.KP, c.KD, bias, 0.0, y,
                              work)  # fmt: skip
    return s


@njit(cache=True)
def integrate_error(k, W, tau, dt, log, P):
    """The error integral, logged in log[k], then advanced by explicit Euler,
    ``integral += dt e`` (rows of W, :data:`LAW_ROWS`), unless the actuators are saturated:
    the torque tau the law commands exceeds an actuator's limit (W's row ``limit``) on some
    joint, or the plant applied at the previous step another torque than the one commanded
    (``P[0, k-1] != P[1, k-1]``, the plant's log of applied and commanded torque: a torque
    rate limit, or a plant weaker than the model says). Then it holds (anti-windup by
    conditional integration, or clamping: a saturated plant cannot act on the integral,
    which would otherwise grow as long as the saturation lasts and overshoot when it ends).
    Returns whether it advanced."""
    e, integral, limit = W[0], W[1], W[3]
    advance = True
    for i in range(tau.size):
        if abs(tau[i]) > limit[i]:
            advance = False
        if k > 0 and P[0, k - 1, i] != P[1, k - 1, i]:
            advance = False
    for i in range(integral.size):
        log[k, i] = integral[i]
        if advance:
            integral[i] = integral[i] + dt * e[i]
    return advance


@njit(cache=True)
def finish_torque(k, tau, dq, F, W, dt, log, P):
    """The step's end in one compiled call: ``tau += F_v dq + F_c sign(dq)`` (the model's
    friction compensation, :func:`scara._kernels.add_friction`), then the error integral's
    step with anti-windup on that torque and on what the plant applied
    (:func:`integrate_error`)."""
    add_friction(tau, dq, F)
    return integrate_error(k, W, tau, dt, log, P)


@njit(cache=True)
def operational_space_law(k, q, dq, tau, ctx):
    """u = B^ y + n^ + friction: the frame's Jacobians and placement (one Pinocchio pass),
    y from :func:`operational_space_acceleration`, RNEA, then :func:`finish_torque` (the
    compiled law, :class:`scara.control.base.CompiledLaw`). Returns 1, |sin th2| in
    kin[3][0, 0], where J_A is singular."""
    nat, h, jac, law, y, F, integral = ctx
    J6, Jdot6, H, s_out = jac
    frame_jacobians(nat, h, q, dq, J6, Jdot6, H)
    R, constants, W, work = law
    s = operational_space_acceleration(k, J6, Jdot6, H, q, dq, R, constants, W, work)
    if s < constants[0].sin_min:
        s_out[0, 0] = s
        return 1
    rnea(nat, h, q, dq, y, tau)
    W_, dt, log, P = integral
    finish_torque(k, tau, dq, F, W_, dt, log, P)
    return 0


class OperationalSpaceController(CompiledLaw, Controller):
    """Inverse dynamics in operational space, optionally with integral action."""

    name = "operational_space"
    title = "Operational-space inverse dynamics"
    law = staticmethod(operational_space_law)
    log_keys = ("error_integral",)

    def __init__(
        self,
        model: Robot,
        kp: float | np.ndarray | None = None,
        kd: float | np.ndarray | None = None,
        ki: float | np.ndarray | None = None,
        antiwindup: bool = True,
        bandwidth_hz: float | None = None,
        damping: float | None = None,
    ) -> None:
        """Gains ``kp``, ``kd``, ``ki`` (default :data:`DEFAULT_GAINS`), or KP and KD from
        ``bandwidth_hz`` and ``damping`` with KI = omega^3 unless ``ki`` is given (0: the
        plain law; :meth:`scara.control.tuning.Bandwidth.integral_gains`)."""
        super().__init__(model)
        self.request = bandwidth(bandwidth_hz, damping, "operational-space controller")
        either({"kp": kp, "kd": kd}, self.request, "operational-space controller")
        if self.request is not None:
            kp, kd, ki_bw = self.request.integral_gains()
            ki = ki_bw if ki is None else ki
        kp = DEFAULT_GAINS["kp"] if kp is None else kp
        kd = DEFAULT_GAINS["kd"] if kd is None else kd
        ki = DEFAULT_GAINS["ki"] if ki is None else ki
        if not isinstance(antiwindup, bool | np.bool_):
            from scara.core.errors import GainError

            raise GainError(f"antiwindup must be true or false, got {antiwindup!r}")
        self.antiwindup = bool(antiwindup)
        self.kp = diagonal_gain(kp, 4, "KP", arg="kp")
        self.kd = diagonal_gain(kd, 4, "KD", arg="kd")
        self.ki = diagonal_gain(ki, 4, "KI", allow_zero=True, arg="ki")
        self.geo = kin.geometry(model)
        if np.any(self.ki > 0) and np.any(self.ki >= self.kp * self.kd):
            from scara.core.errors import GainError

            raise GainError(
                f"KI must be < KP KD on every axis (Routh-Hurwitz for s^3 + KD s^2 + KP s + KI), "
                f"got KI = {self.ki.tolist()}, KP KD = {(self.kp * self.kd).tolist()}"
            )

    def prepare(self, reference: object, t: np.ndarray) -> None:
        from scara.motion.trajectory import Trajectory

        if not isinstance(reference, Trajectory):
            raise InputError(
                "the operational-space controller tracks a Trajectory "
                f"(scara.trajectory.load), got {type(reference).__name__}"
            )
        self._set_grid(t)
        check_acceleration_gains(self.kp, self.kd, self.dt, "operational-space controller",
                                 self.sampled_loop())  # fmt: skip
        self.traj = reference
        self.x_d, self.xdot_d, self.xddot_d = reference.sample(self.t)
        self.integral_log = np.zeros((len(self.t), 4))
        # the law's workspace (LAW_ROWS): e, the integral of the error (updated in place), y
        self._W = np.zeros((len(LAW_ROWS), 4))
        self._e, self.integral, self._y = self._W[0], self._W[1], self._W[2]
        self.q_ref = self._joint_reference()
        # the compiled law's arguments: the reference stack R = [x_d, xdot_d, xddot_d], y
        self._R = np.hstack([self.x_d, self.xdot_d, self.xddot_d])
        self._F = self.friction_model()
        self._constants = law_constants(np.diag(self.kp), np.diag(self.kd), self.ki,
                                        kin.heading_coefficients(self.model),
                                        self.geo.a1 * self.geo.a2, SIN_MIN)  # fmt: skip
        self._W[3] = self.model.effort_limit if self.antiwindup else np.inf
        # until the simulator binds its log (bind_plant_log): applied = commanded
        self._plant_log = np.zeros((2, len(self.t), self.model.nq))
        self._pack()

    def bind_plant_log(self, torques: np.ndarray) -> None:
        """The plant's log of applied and commanded torque (2, N, nv), filled as the run goes:
        the anti-windup also holds after a step the plant did not apply as commanded."""
        if self.antiwindup:
            self._plant_log = torques
            self._pack()

    def _pack(self) -> None:
        """The law's ctx (:func:`operational_space_law`)."""
        if getattr(self, "_native", None) is None:
            self._native = NativeModel(self.model)
        nat, h, nv = self._native.nat, self._native.h, self.model.model.nv
        jac = (np.zeros((6, nv)), np.zeros((6, nv)), np.zeros((4, 4)), np.zeros((1, 1)))
        law = (self._R, self._constants, self._W, np.zeros(WORK_SHAPE))
        # finish_torque's arguments after (k, tau, dq, F)
        integral = (self._W, float(self.dt), self.integral_log, self._plant_log)
        self._ctx = (nat, h, jac, law, self._y, self._F, integral)

    def law_error(self, code: int, k: int, q: np.ndarray) -> Exception:
        """J_A singular (code 1) at step k."""
        if code != 1:
            return super().law_error(code, k, q)
        s = self._ctx[2][3][0, 0]
        return SingularityError(
            f"operational-space controller: J_A singular at t = {self.t[k]:.3f} s, "
            f"q = {np.round(q, 6).tolist()} (|sin th2| = {s:.2e})"
        )

    def _joint_reference(self) -> np.ndarray | None:
        """q_ref on the grid: the inverse kinematics of x_d with the trajectory's elbow (None
        where the path leaves the joint limits: no joint reference then)."""
        try:
            return kin.inverse_kinematics_many(self.model, self.x_d, self.traj.elbow)
        except UnreachablePoseError:
            return None

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        q0 = kin.inverse_kinematics(self.model, self.x_d[0], self.traj.elbow)
        dq0 = np.linalg.solve(kin.analytic_jacobian(self.model, q0), self.xdot_d[0])
        return q0, dq0

    def reference(self, k: int) -> tuple[np.ndarray, np.ndarray | None]:
        return self.x_d[k], None if self.q_ref is None else self.q_ref[k]

    def reference_arrays(self) -> tuple[np.ndarray, np.ndarray | None]:
        return self.x_d, self.q_ref

    def logs(self) -> dict[str, np.ndarray]:
        return {"error_integral": self.integral_log}

    def columns_per_step(self) -> int:
        # x_d, xdot_d, xddot_d, their stack R, the error integral log and a margin (the
        # sampler's temporaries are freed before the simulator allocates its arrays; q_ref
        # is counted by the simulator)
        return 12 + 12 + 4 + 2

    def gains(self) -> dict[str, object]:
        out = {"KP": self.kp.tolist(), "KD": self.kd.tolist(), "KI": self.ki.tolist(),
               "antiwindup": self.antiwindup}  # fmt: skip
        if self.request is not None:
            out.update(bandwidth_hz=self.request.bandwidth_hz, damping=self.request.damping)
        return out

    @classmethod
    def log_columns(cls, nv: int) -> int:
        return 4  # the error integral
