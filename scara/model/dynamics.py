"""The dynamic model ``B(q) ddq + C(q, dq) dq + F_v dq + g(q) = tau`` on Pinocchio.

Example::

    >>> import numpy as np
    >>> import scara
    >>> from scara import dynamics as dyn
    >>> robot = scara.load_robot()
    >>> q, dq = np.array([0.3, 0.9, 0.7, 0.2]), np.zeros(4)  # [rad, rad, m, rad], at rest
    >>> B = dyn.mass_matrix(robot, q)  # (4, 4), armature included
    >>> bool(np.allclose(B, B.T) and np.all(np.linalg.eigvalsh(B) > 0))
    True
    >>> print(f"{dyn.gravity(robot, q)[2]:.2f}")  # g(q) on the vertical joint 3 [N]
    -58.86
    >>> tau = dyn.inverse_dynamics(robot, q, dq, np.zeros(4))  # RNEA; at rest, g(q)
    >>> bool(np.allclose(tau, dyn.gravity(robot, q)))
    True
    >>> len(dyn.parameters(robot))  # 10 per body, then armature and friction per joint
    48

Everything comes from Pinocchio's algorithms on the loaded model (Siciliano et al., ch. 7;
seed section 6.1): CRBA for B (armature k_r^2 I_m included on the diagonal), the
Christoffel-consistent Coriolis matrix, RNEA, ABA and the joint torque regressor. Nothing
here is specific to the SCARA: any robot :func:`scara.load_robot` returns works.

Parameter vector ``pi`` (:func:`parameters`): the 10 inertial parameters of each body in
Pinocchio's order ``[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` (about the
joint frame), then the armature of each joint, then the viscous friction of each joint.
Coulomb friction, when the URDF gives one, is a known term outside ``pi``.

Every public function checks its arguments (a :class:`~scara.Robot`, finite float vectors of
the robot's size, joint positions within +-:data:`~scara.validate.POSITION_MAX`;
:mod:`scara.validate`, about a microsecond each) and checks that its result is finite: finite
inputs so large that the result overflows (a velocity of 1e200 squared), or a model changed
after loading to hold a NaN, give an :class:`~scara.errors.InputError` naming the input (or
the model's entry) instead of a NaN or inf. The hot loops call Pinocchio directly instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit
from scipy.linalg import qr

from scara.core.errors import InputError
from scara.core.validate import (
    as_int,
    as_numbers,
    as_positions,
    as_scalar,
    check_memory,
    finite_float,
    finite_result,
    model_fault,
)
from scara.model.robot import Robot, as_robot

N_INERTIAL = 10  # inertial parameters per body


def _q(robot: Robot, q: object, name: str = "q") -> np.ndarray:
    """``q`` as finite joint positions (nq,) of ``robot`` within +-POSITION_MAX."""
    return as_positions(q, as_robot(robot).model.nq, name)


def _vec(robot: Robot, x: object, name: str) -> np.ndarray:
    """``x`` as a finite float vector (nv,) of ``robot`` (an InputError naming ``name``)."""
    return as_numbers(x, (as_robot(robot).model.nv,), name)


def mass_matrix(robot: Robot, q: np.ndarray) -> np.ndarray:
    """B(q) (nv, nv), symmetric, armature included [kg m^2, kg]."""
    q = _q(robot, q)
    return finite_result(_mass_matrix(robot, q), "mass_matrix", "B(q)", {"q": q}, robot)


def _mass_matrix(robot: Robot, q: np.ndarray) -> np.ndarray:
    B = pin.crba(robot.model, robot.data, q)
    return np.triu(B) + np.triu(B, 1).T


def coriolis_matrix(robot: Robot, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """C(q, dq) from Christoffel symbols: dB/dt - 2C is skew-symmetric."""
    q, dq = _q(robot, q), _vec(robot, dq, "dq")
    C = np.array(pin.computeCoriolisMatrix(robot.model, robot.data, q, dq))
    return finite_result(C, "coriolis_matrix", "C(q, dq)", {"q": q, "dq": dq}, robot)


def gravity(robot: Robot, q: np.ndarray) -> np.ndarray:
    """g(q) (nv,) [N m, N]."""
    q = _q(robot, q)
    g = np.array(pin.computeGeneralizedGravity(robot.model, robot.data, q))
    return finite_result(g, "gravity", "g(q)", {"q": q}, robot)


def friction(robot: Robot, dq: np.ndarray) -> np.ndarray:
    """Joint friction F_v dq + F_c sign(dq) (viscous, and Coulomb where the URDF gives it).

    ``dq`` is one velocity (nv,), giving (nv,), or by design a batch of them (N, nv) with
    any N >= 0, giving (N, nv): a batch of one, (1, nv), gives (1, nv).
    """
    nv = as_robot(robot).model.nv
    dq = as_numbers(dq, None, "dq")
    if dq.ndim not in (1, 2) or dq.shape[-1] != nv:
        raise InputError(f"dq must have shape ({nv},) or (N, {nv}), got {dq.shape}")
    return finite_result(_friction(robot, dq), "friction", "the friction", {"dq": dq}, robot)


def _friction(robot: Robot, dq: np.ndarray) -> np.ndarray:
    out = robot.viscous_friction * dq
    if np.any(robot.coulomb_friction):
        out = out + robot.coulomb_friction * np.sign(dq)
    return out


def inverse_dynamics(robot: Robot, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """tau = B ddq + C dq + g + friction (RNEA, armature included)."""
    q, dq, ddq = _q(robot, q), _vec(robot, dq, "dq"), _vec(robot, ddq, "ddq")
    tau = np.array(pin.rnea(robot.model, robot.data, q, dq, ddq)) + _friction(robot, dq)
    return finite_result(tau, "inverse_dynamics", "tau", {"q": q, "dq": dq, "ddq": ddq}, robot)


def forward_dynamics(robot: Robot, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """ddq from tau (ABA, armature included, friction subtracted)."""
    q, dq, tau = _q(robot, q), _vec(robot, dq, "dq"), _vec(robot, tau, "tau")
    ddq = np.array(pin.aba(robot.model, robot.data, q, dq, tau - _friction(robot, dq)))
    return finite_result(ddq, "forward_dynamics", "ddq", {"q": q, "dq": dq, "tau": tau}, robot)


def kinetic_energy(robot: Robot, q: np.ndarray, dq: np.ndarray) -> float:
    """1/2 dq^T B(q) dq, rotor energy (armature) included [J]."""
    q, dq = _q(robot, q), _vec(robot, dq, "dq")
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below
        e = 0.5 * float(dq @ _mass_matrix(robot, q) @ dq)
    return finite_float(e, "kinetic_energy", "the kinetic energy", {"q": q, "dq": dq}, robot)


def potential_energy(robot: Robot, q: np.ndarray) -> float:
    """Gravitational potential energy [J] (zero at the base frame)."""
    q = _q(robot, q)
    e = float(pin.computePotentialEnergy(robot.model, robot.data, q))
    return finite_float(e, "potential_energy", "the potential energy", {"q": q}, robot)


def parameters(robot: Robot) -> np.ndarray:
    """pi: 10 inertial parameters per body, then armature, then viscous friction per joint.

    Raises:
        InputError: the model holds a non-finite number (changed after loading), named.
    """
    m = as_robot(robot).model
    inertial = [m.inertias[j].toDynamicParameters() for j in range(1, m.njoints)]
    pi = np.concatenate(inertial + [np.asarray(m.armature), robot.viscous_friction])
    if not np.isfinite(pi).all():
        raise InputError(
            f"parameters: {model_fault(robot) or 'the model has a non-finite parameter'}"
        )
    return pi


def parameter_names(robot: Robot) -> list[str]:
    """Names of the entries of :func:`parameters`."""
    as_robot(robot)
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

    Raises:
        InputError: a bad argument, or finite velocities so large that Y overflows (it is
            quadratic in dq and dq_r); ``out`` then holds the non-finite Y.
    """
    m, d = as_robot(robot).model, robot.data
    nv = m.nv
    zero = np.zeros(nv)
    shape = (nv, N_INERTIAL * (m.njoints - 1) + 2 * nv)
    q, dq = _q(robot, q), _vec(robot, dq, "dq")
    dq_r = np.ascontiguousarray(_vec(robot, dq_r, "dq_r"))
    ddq_r = np.ascontiguousarray(_vec(robot, ddq_r, "ddq_r"))
    if out is None:
        Y = np.zeros(shape)
    elif type(out) is not np.ndarray or out.dtype != np.float64 or out.shape != shape:
        raise InputError(
            f"regressor: out must be a float64 numpy.ndarray of shape {shape} (not a subclass), "
            f"got {type(out).__name__} {getattr(out, 'shape', '')} of "
            f"{getattr(out, 'dtype', 'no dtype')}"
        )
    elif not out.flags.c_contiguous or not out.flags.writeable:
        raise InputError("regressor: out must be a writeable C-contiguous array")
    else:
        Y = out
    v_plus, v_minus, half_ddq_r = np.empty(nv), np.empty(nv), np.empty(nv)
    polarisation_arguments(dq, dq_r, ddq_r, v_plus, v_minus, half_ddq_r)
    Yp, Ym = regressor_terms(m, d, q, v_plus, v_minus, half_ddq_r, zero)
    polarised_regressor(Yp, Ym, dq_r, ddq_r, Y)
    if not np.isfinite(Y).all():  # about 2 us for the SCARA's (4, 48)
        inputs = {"q": q, "dq": dq, "dq_r": dq_r, "ddq_r": ddq_r}
        finite_result(Y, "regressor", "Y", inputs, robot)
    return Y


POLAR_C = 0.5 / np.sqrt(2.0)  # c of the two-regressor polarisation (see regressor)


@njit(cache=True)
def polarisation_arguments(dq, dq_r, ddq_r, v_plus, v_minus, half_ddq_r):
    """The velocities and acceleration of the two regressors :func:`regressor` combines:
    v_plus = c (dq + dq_r), v_minus = (dq - dq_r) / 2, half_ddq_r = ddq_r / 2, c = 1 / (2 sqrt 2)
    (:data:`POLAR_C`), written into the three (nv,) arrays."""
    for i in range(dq.size):
        v_plus[i] = POLAR_C * (dq[i] + dq_r[i])
        v_minus[i] = 0.5 * (dq[i] - dq_r[i])
        half_ddq_r[i] = 0.5 * ddq_r[i]


@njit(cache=True)
def polarised_regressor(Yp, Ym, dq_r, ddq_r, Y):
    """Y = [2 Yp - Ym, diag(ddq_r), diag(dq_r)] from the two terms of :func:`regressor_terms`.

    Yp = Y_0(q, v_plus, ddq_r / 2), Ym = Y_0(q, v_minus, 0) (see :func:`regressor`); the
    armature and viscous-friction columns are diagonal. Writes the inertial block and the
    diagonals of Y (nv, 10 nb + 2 nv), whose other entries must be zero.
    """
    nv, n_in = Yp.shape
    for i in range(nv):
        for j in range(n_in):
            Y[i, j] = 2.0 * Yp[i, j] - Ym[i, j]
        Y[i, n_in + i] = ddq_r[i]
        Y[i, n_in + nv + i] = dq_r[i]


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
        pi = as_numbers(pi, (len(self.independent) + len(self.dependent),), "pi")
        with np.errstate(over="ignore", invalid="ignore"):  # checked just below
            out = pi[self.independent] + self.beta @ pi[self.dependent]
        return finite_result(out, "BaseParameters.reduce", "pi_base", {"pi": pi})


def base_parameters(
    robot: Robot, n_samples: int = 60, seed: int = 0, tol: float = 1e-8
) -> BaseParameters:
    """Identifiable parameters of ``robot`` from regressors stacked over random states."""
    nv = as_robot(robot).model.nv
    fault = model_fault(robot)
    if fault:
        raise InputError(f"base_parameters: {fault}")
    n_samples = as_int(n_samples, "n_samples", minimum=1)
    seed = as_int(seed, "seed", minimum=0)
    tol = as_scalar(tol, "tol", positive=True)
    if tol >= 1.0:
        raise InputError(f"tol must be in (0, 1) (relative to the largest pivot), got {tol:g}")
    n_par = N_INERTIAL * (robot.model.njoints - 1) + 2 * nv
    check_memory(8.0 * 3 * n_samples * nv * n_par, f"base_parameters with {n_samples} samples")
    rng = np.random.default_rng(seed)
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
    with np.errstate(all="ignore"):
        beta = np.linalg.solve(R1, R2)
    if not np.isfinite(beta).all():
        raise InputError(
            f"base_parameters: tol = {tol:g} keeps {rank} pivots down to "
            f"{diag[rank - 1]:.3g} (of {diag[0]:.3g}): the combination matrix is not finite; "
            "use a larger tol"
        )
    beta[np.abs(beta) < 1e-10] = 0.0
    names = parameter_names(robot)
    return BaseParameters(rank, perm[:rank], perm[rank:], beta, [names[i] for i in perm[:rank]])


def smallest_diagonal_inertia(model: Robot, n_samples: int = 200, seed: int = 0) -> np.ndarray:
    """min over sampled configurations of each B_ii (armature included) [kg m^2 or kg].

    Raises:
        InputError: not a Robot, or ``n_samples`` < 1, or ``seed`` not a whole number >= 0.
    """
    model = as_robot(model)
    n_samples = as_int(n_samples, "n_samples", minimum=1)
    seed = as_int(seed, "seed", minimum=0)
    rng = np.random.default_rng(seed)
    qs = rng.uniform(model.q_lower, model.q_upper, size=(n_samples, model.nq))
    qs[0] = np.where(model.joint_kind_array() == "P", model.q_lower, 0.0)
    return np.min([np.diag(mass_matrix(model, q)) for q in qs], axis=0)


def perturbed(robot: Robot, relative: float, seed: int = 0) -> Robot:
    """Copy of ``robot`` with each body's mass, centre of mass and rotational inertia scaled
    by independent factors ``1 + relative * U(-1, 1)`` (seeded), for robustness studies.

    The rotational inertia about the centre of mass is scaled as a whole, so it stays
    physical for ``relative < 1``.
    """
    as_robot(robot)
    fault = model_fault(robot)
    if fault:
        raise InputError(f"perturbed: {fault}")
    relative = as_scalar(relative, "relative")
    if not 0.0 <= relative < 1.0:
        raise InputError(f"relative perturbation must be in [0, 1), got {relative!r}")
    seed = as_int(seed, "seed", minimum=0)
    rng = np.random.default_rng(seed)
    other = robot.copy()
    for j in range(1, other.model.njoints):
        I = other.model.inertias[j]
        f = 1.0 + relative * rng.uniform(-1.0, 1.0, size=3)
        other.model.inertias[j] = pin.Inertia(I.mass * f[0], I.lever * f[1], I.inertia * f[2])
    return other
