"""The dynamic model ``B(q) ddq + C(q, dq) dq + F_v dq + g(q) = tau`` on Pinocchio.

Everything comes from Pinocchio's algorithms on the loaded model (Siciliano et al., ch. 7;
seed section 6.1): CRBA for B (armature k_r^2 I_m included on the diagonal), the
Christoffel-consistent Coriolis matrix, RNEA, ABA and the joint torque regressor. Nothing
here is specific to the SCARA: any robot :func:`scara.load_robot` returns works.

Parameter vector ``pi`` (:func:`parameters`): the 10 inertial parameters of each body in
Pinocchio's order ``[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` (about the
joint frame), then the armature of each joint, then the viscous friction of each joint.
Coulomb friction, when the URDF gives one, is a known term outside ``pi``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import qr

from scara import _kernels
from scara.errors import ScaraError
from scara.robot import Robot

N_INERTIAL = 10  # inertial parameters per body


def mass_matrix(robot: Robot, q: np.ndarray) -> np.ndarray:
    """B(q) (nv, nv), symmetric, armature included [kg m^2, kg]."""
    B = pin.crba(robot.model, robot.data, q)
    return np.triu(B) + np.triu(B, 1).T


def coriolis_matrix(robot: Robot, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """C(q, dq) from Christoffel symbols: dB/dt - 2C is skew-symmetric."""
    return np.array(pin.computeCoriolisMatrix(robot.model, robot.data, q, dq))


def gravity(robot: Robot, q: np.ndarray) -> np.ndarray:
    """g(q) (nv,) [N m, N]."""
    return np.array(pin.computeGeneralizedGravity(robot.model, robot.data, q))


def friction(robot: Robot, dq: np.ndarray) -> np.ndarray:
    """Joint friction F_v dq + F_c sign(dq) (viscous, and Coulomb where the URDF gives it)."""
    out = robot.viscous_friction * dq
    if np.any(robot.coulomb_friction):
        out = out + robot.coulomb_friction * np.sign(dq)
    return out


def inverse_dynamics(robot: Robot, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """tau = B ddq + C dq + g + friction (RNEA, armature included)."""
    return np.array(pin.rnea(robot.model, robot.data, q, dq, ddq)) + friction(robot, dq)


def forward_dynamics(robot: Robot, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """ddq from tau (ABA, armature included, friction subtracted)."""
    return np.array(pin.aba(robot.model, robot.data, q, dq, tau - friction(robot, dq)))


def kinetic_energy(robot: Robot, q: np.ndarray, dq: np.ndarray) -> float:
    """1/2 dq^T B(q) dq, rotor energy (armature) included [J]."""
    return 0.5 * float(dq @ mass_matrix(robot, q) @ dq)


def potential_energy(robot: Robot, q: np.ndarray) -> float:
    """Gravitational potential energy [J] (zero at the base frame)."""
    return float(pin.computePotentialEnergy(robot.model, robot.data, q))


def parameters(robot: Robot) -> np.ndarray:
    """pi: 10 inertial parameters per body, then armature, then viscous friction per joint."""
    m = robot.model
    inertial = [m.inertias[j].toDynamicParameters() for j in range(1, m.njoints)]
    return np.concatenate(inertial + [np.asarray(m.armature), robot.viscous_friction])


def parameter_names(robot: Robot) -> list[str]:
    """Names of the entries of :func:`parameters`."""
    fields = ["m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz"]
    names = [f"{j}.{f}" for j in robot.joint_names for f in fields]
    return (
        names
        + [f"{j}.armature" for j in robot.joint_names]
        + [f"{j}.Fv" for j in robot.joint_names]
    )


def regressor(
    robot: Robot,
    q: np.ndarray,
    dq: np.ndarray,
    dq_r: np.ndarray,
    ddq_r: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Slotine-Li regressor Y with ``Y pi = B ddq_r + C(q, dq) dq_r + F_v dq_r + g``.

    Built from Pinocchio's joint torque regressor Y_0(q, v, a) (for which
    ``Y_0 pi_inertial = rnea(q, v, a)`` without armature). The Christoffel term
    ``C(q, a) b`` is a symmetric bilinear form Gamma(a, b), so it is polarised from
    regressors at single velocities: ``Gamma(a, b) = (h(a + b) - h(a - b)) / 4`` with
    ``h(v) = C(q, v) v``. As h is quadratic (h(c v) = c^2 h(v)) and every Y_0 carries
    gravity once, two regressors suffice:
    ``Y_inertial = 2 Y_0(q, c (dq + dq_r), ddq_r / 2) - Y_0(q, (dq - dq_r) / 2, 0)`` with
    c = 1 / (2 sqrt 2): B ddq_r, then 2 c^2 h(a + b) - h(a - b) / 4 = Gamma(a, b), then
    (2 - 1) g.

    ``out``, an (nv, 10 nb + 2 nv) array of zeros, is filled and returned (no allocation).
    """
    m, d = robot.model, robot.data
    nv = m.nv
    zero = np.zeros(nv)
    shape = (nv, N_INERTIAL * (m.njoints - 1) + 2 * nv)
    Y = np.zeros(shape) if out is None else out
    dq_r = np.ascontiguousarray(dq_r, dtype=float)
    ddq_r = np.ascontiguousarray(ddq_r, dtype=float)
    if Y.shape != shape or Y.dtype != np.float64 or dq_r.shape != (nv,) or ddq_r.shape != (nv,):
        raise ScaraError(
            f"regressor: dq_r and ddq_r must be ({nv},) and out a float array {shape}, got "
            f"{dq_r.shape}, {ddq_r.shape} and {Y.shape}"
        )
    Yp, Ym = regressor_terms(m, d, q, POLAR_C * (dq + dq_r), 0.5 * (dq - dq_r), 0.5 * ddq_r, zero)
    _kernels.polarised_regressor(Yp, Ym, dq_r, ddq_r, Y)
    return Y


POLAR_C = 0.5 / np.sqrt(2.0)  # c of the two-regressor polarisation (see regressor)


def regressor_terms(m, d, q, v_plus, v_minus, half_ddq_r, zero):
    """The two Pinocchio regressors that :func:`regressor` combines, Y_0(q, v_plus,
    half_ddq_r) and Y_0(q, v_minus, 0), with v_plus = c (dq + dq_r), v_minus = (dq - dq_r) / 2,
    half_ddq_r = ddq_r / 2; no checks, for hot loops. Each is a new array."""
    Yp = pin.computeJointTorqueRegressor(m, d, q, v_plus, half_ddq_r)
    return Yp, pin.computeJointTorqueRegressor(m, d, q, v_minus, zero)


@dataclass(frozen=True)
class BaseParameters:
    """Identifiable (base) parameters from a pivoted QR of stacked regressors.

    ``Y pi = Y[:, independent] @ pi_base`` with ``pi_base = pi[independent] + beta @ pi[dependent]``.

    Attributes:
        rank: number of base parameters.
        independent: indices into pi of the base parameters' leading entries.
        dependent: the other indices (unidentifiable alone, or combined into the base ones).
        beta: (rank, len(dependent)) combination matrix.
        names: names of the independent entries.
    """

    rank: int
    independent: np.ndarray
    dependent: np.ndarray
    beta: np.ndarray
    names: list[str]

    def reduce(self, pi: np.ndarray) -> np.ndarray:
        """pi_base from a full parameter vector."""
        return pi[self.independent] + self.beta @ pi[self.dependent]


def base_parameters(
    robot: Robot, n_samples: int = 60, seed: int = 0, tol: float = 1e-8
) -> BaseParameters:
    """Identifiable parameters of ``robot`` from regressors stacked over random states."""
    rng = np.random.default_rng(seed)
    nv = robot.model.nv
    lo = np.where(np.isfinite(robot.q_lower), robot.q_lower, -np.pi)
    hi = np.where(np.isfinite(robot.q_upper), robot.q_upper, np.pi)
    rows = [
        regressor(robot, rng.uniform(lo, hi), *rng.normal(size=(3, nv))) for _ in range(n_samples)
    ]
    W = np.vstack(rows)
    _, R, perm = qr(W, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > tol * diag[0]))
    R1, R2 = R[:rank, :rank], R[:rank, rank:]
    beta = np.linalg.solve(R1, R2)
    beta[np.abs(beta) < 1e-10] = 0.0
    names = parameter_names(robot)
    return BaseParameters(rank, perm[:rank], perm[rank:], beta, [names[i] for i in perm[:rank]])


def perturbed(robot: Robot, relative: float, seed: int = 0) -> Robot:
    """Copy of ``robot`` with each body's mass, centre of mass and rotational inertia scaled
    by independent factors ``1 + relative * U(-1, 1)`` (seeded), for robustness studies.

    The rotational inertia about the centre of mass is scaled as a whole, so it stays
    physical for ``relative < 1``.
    """
    if not 0.0 <= relative < 1.0:
        raise ScaraError(f"relative perturbation must be in [0, 1), got {relative!r}")
    rng = np.random.default_rng(seed)
    other = robot.copy()
    for j in range(1, other.model.njoints):
        I = other.model.inertias[j]
        f = 1.0 + relative * rng.uniform(-1.0, 1.0, size=3)
        other.model.inertias[j] = pin.Inertia(I.mass * f[0], I.lever * f[1], I.inertia * f[2])
    return other
