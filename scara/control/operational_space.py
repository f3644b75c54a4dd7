"""Operational-space inverse dynamics control with integral action (Siciliano et al., sec. 8.6.2;
seed section 6.4).

``u = B(q) y + n(q, dq)``,
``y = J_A^-1 (xddot_d + KD edot + KP e + KI integral(e) - Jdot_A dq)``, e = x_d - x_e with
the orientation wrapped to (-pi, pi], edot = xdot_d - J_A dq; the integral is accumulated by
explicit Euler at the control rate.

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
from scipy.linalg import lapack

from scara import clik
from scara import kinematics as kin
from scara.control.base import Controller, check_acceleration_gains, diagonal_gain
from scara.errors import ScaraError, SingularityError
from scara.robot import Robot

OMEGA = 10.0  # [rad/s]
DEFAULT_GAINS = {"kp": 3 * OMEGA**2, "kd": 3 * OMEGA, "ki": OMEGA**3}
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
ROWS = np.array(kin.ROWS)
SIN_MIN = clik.SIN_MIN  # |sin th2| below which J_A is not inverted


class OperationalSpaceController(Controller):
    """Inverse dynamics in operational space, optionally with integral action."""

    name = "operational_space"

    def __init__(
        self,
        model: Robot,
        kp: float | np.ndarray = DEFAULT_GAINS["kp"],
        kd: float | np.ndarray = DEFAULT_GAINS["kd"],
        ki: float | np.ndarray = DEFAULT_GAINS["ki"],
    ) -> None:
        super().__init__(model)
        self.kp = diagonal_gain(kp, 4, "KP")
        self.kd = diagonal_gain(kd, 4, "KD")
        self.ki = diagonal_gain(ki, 4, "KI", allow_zero=True)
        self.geo = kin.geometry(model)
        if np.any(self.ki > 0) and np.any(self.ki >= self.kp * self.kd):
            from scara.errors import GainError

            raise GainError(
                f"KI must be < KP KD on every axis (Routh-Hurwitz for s^3 + KD s^2 + KP s + KI), "
                f"got KI = {self.ki.tolist()}, KP KD = {(self.kp * self.kd).tolist()}"
            )

    def prepare(self, reference: object, t: np.ndarray) -> None:
        from scara.trajectory import Trajectory

        if not isinstance(reference, Trajectory):
            raise ScaraError(
                "the operational-space controller tracks a Trajectory "
                f"(scara.trajectory.load), got {type(reference).__name__}"
            )
        self._set_grid(t)
        check_acceleration_gains(self.kp, self.kd, self.dt, "operational-space controller")
        self.traj = reference
        self.x_d, self.xdot_d, self.xddot_d = reference.sample(self.t)
        self.integral = np.zeros(4)
        self.integral_log = np.zeros((len(self.t), 4))
        self._phi = kin.heading_coefficients(self.model)
        self._a1a2 = self.geo.a1 * self.geo.a2
        self._fv = self.model.viscous_friction
        if np.any(self.model.coulomb_friction):
            raise ScaraError("the operational-space controller models viscous friction only")

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        q0 = kin.inverse_kinematics(self.model, self.x_d[0], self.traj.elbow)
        dq0 = np.linalg.solve(kin.analytic_jacobian(self.model, q0), self.xdot_d[0])
        return q0, dq0

    def reference(self, k: int) -> tuple[np.ndarray, np.ndarray | None]:
        return self.x_d[k], None

    def reference_arrays(self) -> tuple[np.ndarray, np.ndarray | None]:
        return self.x_d, None

    def torque(self, k: int, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        m, d, fid = self.model.model, self.data, self.model.ee_frame_id
        J = pin.computeFrameJacobian(m, d, q, fid, LWA).take(ROWS, axis=0)
        pin.computeJointJacobiansTimeVariation(m, d, q, dq)
        Jdot = pin.getFrameJacobianTimeVariation(m, d, fid, LWA).take(ROWS, axis=0)
        e = self.x_d[k] - kin.pose_from_placement(self._phi, q, d.oMf[fid])
        e[3] = kin.wrap_float(e[3])
        edot = self.xdot_d[k] - J @ dq
        s = abs(J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) / self._a1a2  # |sin th2|
        if s < SIN_MIN:
            raise SingularityError(
                f"operational-space controller: J_A singular at t = {self.t[k]:.3f} s, "
                f"q = {np.round(q, 6).tolist()} (|sin th2| = {s:.2e})"
            )
        a = self.xddot_d[k] + self.kd * edot + self.kp * e + self.ki * self.integral - Jdot @ dq
        y = lapack.dgesv(J, a)[2]
        self.integral_log[k] = self.integral
        self.integral = self.integral + self.dt * e
        return pin.rnea(m, d, q, dq, y) + self._fv * dq

    def logs(self) -> dict[str, np.ndarray]:
        return {"error_integral": self.integral_log}

    def gains(self) -> dict[str, object]:
        return {"KP": self.kp.tolist(), "KD": self.kd.tolist(), "KI": self.ki.tolist()}
