"""Exciting joint trajectories: finite Fourier series optimised for the base regressor's
condition number (Swevers, Ganseman, Tukel, De Schutter and Van Brussel 1997).

Each joint follows a finite Fourier series of ``H`` harmonics of the base frequency
``f`` [Hz], ``w = 2 pi f``:

``q_i(t) = q0_i + sum_l [a_il / (w l) sin(w l t) - b_il / (w l) cos(w l t)]``,

so that ``dq_i = sum_l [a_il cos(w l t) + b_il sin(w l t)]``. The trajectory is periodic
with period ``1 / f``; it starts and ends at rest (``dq = ddq = 0`` at ``t = 0``) because the
last harmonic's coefficients are set from the others, ``a_iH = -sum_l<H a_il`` and
``b_iH = -sum_l<H l b_il / H``: the free variables are, per joint, ``q0_i``,
``a_i1 .. a_i,H-1`` and ``b_i1 .. b_i,H-1``.

:func:`design` chooses them with SciPy's SLSQP to minimise the condition number of the base
regressor stacked over one period (:mod:`scara.identification.regressor`), subject to the
URDF's position, velocity and effort limits, each with a margin, checked on the sampled
period with the model's torque (its regressor times its parameters, Coulomb friction
included). The objective and the constraints of a candidate come from one evaluation (the
regressor along the period, one Pinocchio call of about 10 us per sample), kept for the
last :data:`CACHE_SIZE` candidates: SLSQP's finite differences ask for the objective and
the constraints at the same points, so each point is computed once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

from scara.core.errors import InputError
from scara.core.validate import as_int, as_scalar
from scara.model import dynamics as dyn
from scara.model.robot import Robot, as_robot
from scara.motion.identification.regressor import base_regressor, joint_torques, stacked_regressor

#: Fractions of the URDF limits the designed trajectory may use: joint range (about its
#: middle), velocity limit, effort limit (the model's torque; room for an unknown payload and
#: for the tracking controller's corrections).
DEFAULT_MARGINS = {"position": 0.85, "velocity": 0.8, "effort": 0.6}
SAMPLES_PER_PERIOD_OF_TOP_HARMONIC = 24  # design grid: samples per period of harmonic H
#: candidates whose objective and constraints are kept: SLSQP's finite differences ask for
#: the objective and the constraints at the same points, one after the other
CACHE_SIZE = 256


@dataclass(frozen=True)
class FourierExcitation:
    """A periodic joint trajectory (see the module docstring).

    Attributes:
        base_frequency: f [Hz]; the period is 1 / f.
        q0: (nv,) offsets [rad or m].
        a, b: (nv, H) the coefficients [rad/s or m/s] (the last column follows the others).
        duration: [s] of the experiment (whole periods).
    """

    base_frequency: float
    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    duration: float

    @property
    def harmonics(self) -> int:
        return int(self.a.shape[1])

    @property
    def period(self) -> float:
        return 1.0 / self.base_frequency

    @property
    def bandwidth(self) -> float:
        """The highest harmonic's frequency, H f [Hz]."""
        return self.harmonics * self.base_frequency

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, dq, ddq), each (len(t), nv), at the times ``t`` [s] (closed form)."""
        t = np.asarray(t, dtype=float)
        w = 2.0 * math.pi * self.base_frequency
        wl = w * np.arange(1, self.harmonics + 1)  # (H,)
        s, c = np.sin(np.outer(t, wl)), np.cos(np.outer(t, wl))  # (N, H)
        q = self.q0 + s @ (self.a / wl).T - c @ (self.b / wl).T
        dq = c @ self.a.T + s @ self.b.T
        ddq = -s @ (self.a * wl).T + c @ (self.b * wl).T
        return q, dq, ddq

    def start(self) -> np.ndarray:
        """q(0) [rad or m] (at rest)."""
        return self.sample(np.zeros(1))[0][0]

    def to_dict(self) -> dict[str, object]:
        return {
            "base_frequency_hz": self.base_frequency,
            "harmonics": self.harmonics,
            "duration_s": self.duration,
            "q0": self.q0.tolist(),
            "a": self.a.tolist(),
            "b": self.b.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> FourierExcitation:
        return cls(float(d["base_frequency_hz"]), np.array(d["q0"], dtype=float),
                   np.array(d["a"], dtype=float), np.array(d["b"], dtype=float),
                   float(d["duration_s"]))  # fmt: skip

    def reference(self, robot: Robot, dt: float):
        """The trajectory as a joint reference (a :class:`scara.clik.ClikResult` whose
        ``x_ref`` is the pose of ``robot`` along it) on the grid ``0, dt, .., duration``,
        for the joint-space controllers."""
        from scara.motion.clik import ClikResult
        from scara.motion.simulation import poses

        n = int(round(self.duration / dt)) + 1
        t = np.arange(n) * dt
        q, dq, ddq = self.sample(t)
        x = poses(robot, q)
        if not np.isfinite(x).all():  # not a SCARA: the frame's position and its yaw
            x = _frame_poses(robot, q)
        zero = np.zeros(n)
        return ClikResult("excitation", t, q, dq, ddq, x, x.copy(), zero, zero,
                          q_lower=robot.q_lower, q_upper=robot.q_upper)  # fmt: skip


def _frame_poses(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(N, 4) [x, y, z, yaw] of the end-effector frame along q, for any arm (the yaw
    unwrapped): what a joint-space controller logs as its reference pose."""
    import pinocchio as pin

    m, d, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    out = np.empty((len(q), 4))
    for k in range(len(q)):
        pin.framesForwardKinematics(m, d, q[k])
        M = d.oMf[fid]
        out[k, :3] = M.translation
        out[k, 3] = math.atan2(M.rotation[1, 0], M.rotation[0, 0])
    out[:, 3] = np.unwrap(out[:, 3])
    return out


def _unpack(z: np.ndarray, nv: int, H: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q0, a, b) from the free variables z = [q0 (nv), a (nv, H-1), b (nv, H-1)]."""
    q0 = z[:nv]
    af = z[nv : nv + nv * (H - 1)].reshape(nv, H - 1)
    bf = z[nv + nv * (H - 1) :].reshape(nv, H - 1)
    a = np.hstack([af, -af.sum(axis=1, keepdims=True)])
    ls = np.arange(1, H)
    b = np.hstack([bf, -(bf * ls).sum(axis=1, keepdims=True) / H])
    return q0, a, b


def _pack(q0: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.concatenate([q0, a[:, :-1].ravel(), b[:, :-1].ravel()])


@dataclass
class ExcitationDesign:
    """What :func:`design` found.

    Attributes:
        excitation: the optimised trajectory.
        initial: the unoptimised start (random coefficients scaled into the limits).
        condition_initial, condition_optimised: of the base regressor on the design grid.
        limits_used: per constraint ("position", "velocity", "effort"), the largest fraction
            of the URDF limit over the joints on a 1 kHz grid of one period.
        iterations, seconds, converged, message: the optimiser's account.
    """

    excitation: FourierExcitation
    initial: FourierExcitation
    condition_initial: float
    condition_optimised: float
    limits_used: dict[str, list[float]] = field(default_factory=dict)
    iterations: int = 0
    seconds: float = 0.0
    converged: bool = False
    message: str = ""

    def summary(self) -> dict[str, object]:
        return {
            "condition_initial": self.condition_initial,
            "condition_optimised": self.condition_optimised,
            "limits_used": self.limits_used,
            "iterations": self.iterations,
            "seconds": self.seconds,
            "converged": self.converged,
            "message": self.message,
            "excitation": self.excitation.to_dict(),
        }


class _Problem:
    """Objective and constraints of one candidate, evaluated together and cached."""

    def __init__(self, robot, basis, H, f, margins, coulomb):
        self.robot, self.basis, self.H, self.f = robot, basis, H, f
        self.nv = nv = robot.model.nv
        n = SAMPLES_PER_PERIOD_OF_TOP_HARMONIC * H
        self.t = np.arange(n) / (n * f)  # one period
        self.pi = dyn.parameters(robot)
        self.fc = robot.coulomb_friction if coulomb else np.zeros(nv)
        mid = 0.5 * (robot.q_lower + robot.q_upper)
        half = 0.5 * (robot.q_upper - robot.q_lower)
        finite = np.isfinite(half)
        self.mid = np.where(finite, mid, 0.0)
        self.half = np.where(finite, half * margins["position"], np.inf)
        vlim = np.where(np.isfinite(robot.velocity_limit), robot.velocity_limit, np.inf)
        self.vmax = vlim * margins["velocity"]
        self.tmax = robot.effort_limit * margins["effort"]
        self._cache: dict[bytes, tuple[float, np.ndarray]] = {}
        self.evaluations = 0

    def excitation(self, z: np.ndarray, duration: float) -> FourierExcitation:
        q0, a, b = _unpack(z, self.nv, self.H)
        return FourierExcitation(self.f, q0.copy(), a, b, duration)

    def _evaluate(self, z: np.ndarray) -> None:
        key = z.tobytes()
        if key in self._cache:  # SLSQP asks for the objective and the constraints apart
            self.cond, self.cons = self._cache[key]
            return
        self.evaluations += 1
        ex = self.excitation(z, 1.0 / self.f)
        q, dq, ddq = ex.sample(self.t)
        q_safe = np.clip(q, self.robot.q_lower, self.robot.q_upper)  # the regressor checks
        W = stacked_regressor(self.robot, q_safe, dq, ddq)
        tau = joint_torques(W, self.pi, dq, self.fc)
        Wb = base_regressor(W, self.basis)
        s = np.linalg.svd(Wb, compute_uv=False)
        self.cond = float(s[0] / s[-1]) if s[-1] > 0 else 1e300
        pos = np.abs(q - self.mid).max(axis=0) / self.half
        vel = np.abs(dq).max(axis=0) / self.vmax
        eff = np.abs(tau).max(axis=0) / self.tmax
        self.cons = 1.0 - np.concatenate([pos, vel, eff])
        if len(self._cache) >= CACHE_SIZE:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = (self.cond, self.cons)

    def objective(self, z: np.ndarray) -> float:
        self._evaluate(z)
        return math.log(self.cond)

    def constraints(self, z: np.ndarray) -> np.ndarray:
        self._evaluate(z)
        return self.cons


def _feasible(problem: _Problem, z: np.ndarray, steps: int = 8) -> np.ndarray | None:
    """``z``, or its coefficients scaled down (offsets kept) until every limit holds (a
    bisection on the scale); None if even a small scale does not. Evaluates ``problem`` at
    the returned point last."""
    nv = problem.nv
    if np.min(problem.constraints(z)) >= 0.0:
        return z.copy()
    lo, hi, good = 0.0, 1.0, None
    for _ in range(steps):
        s = 0.5 * (lo + hi)
        zs = np.concatenate([z[:nv], s * z[nv:]])
        if np.min(problem.constraints(zs)) >= 0.0:
            lo, good = s, zs
        else:
            hi = s
    if good is not None:
        problem.constraints(good)
    return good


def condition_number(robot: Robot, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                     basis: dyn.BaseParameters | None = None) -> float:  # fmt: skip
    """Condition number of the base regressor stacked over the samples (N, nv) given."""
    basis = dyn.base_parameters(robot) if basis is None else basis
    Wb = base_regressor(stacked_regressor(robot, q, dq, ddq), basis)
    return float(np.linalg.cond(Wb))


def limits_used(robot: Robot, ex: FourierExcitation, coulomb: bool = True,
                rate: float = 1000.0) -> dict[str, list[float]]:  # fmt: skip
    """Per joint, the largest fraction of the URDF's joint range (about its middle),
    velocity and effort limits that one period of ``ex`` uses on a grid of ``rate`` Hz
    (torque: the model's, Coulomb friction included if ``coulomb``)."""
    t = np.arange(int(math.ceil(ex.period * rate))) / rate
    q, dq, ddq = ex.sample(t)
    W = stacked_regressor(robot, np.clip(q, robot.q_lower, robot.q_upper), dq, ddq)
    fc = robot.coulomb_friction if coulomb else np.zeros(robot.model.nv)
    tau = joint_torques(W, dyn.parameters(robot), dq, fc)
    mid, half = 0.5 * (robot.q_lower + robot.q_upper), 0.5 * (robot.q_upper - robot.q_lower)
    pos = np.abs(q - mid).max(axis=0) / half
    return {
        "position": pos.tolist(),
        "velocity": (np.abs(dq).max(axis=0) / robot.velocity_limit).tolist(),
        "effort": (np.abs(tau).max(axis=0) / robot.effort_limit).tolist(),
    }


def _margins(margins: dict[str, float] | None) -> dict[str, float]:
    """:data:`DEFAULT_MARGINS` with those of ``margins`` in their place, each checked.

    Raises:
        InputError: an unknown margin, or one outside (0, 1].
    """
    m = dict(DEFAULT_MARGINS)
    for key, value in (margins or {}).items():
        if key not in m:
            raise InputError(f"unknown margin {key!r}; known: {', '.join(m)}")
        v = as_scalar(value, f"margin {key}", positive=True)
        if v > 1.0:
            raise InputError(f"margin {key} must be in (0, 1] (a fraction of the limit), got {v}")
        m[key] = v
    return m


def _problem(robot: Robot, H: int, f: float, margins: dict[str, float] | None,
             basis: dyn.BaseParameters | None) -> _Problem:  # fmt: skip
    """The design problem of ``robot`` (H harmonics of f [Hz], Coulomb friction in the
    torque), its margins and limits checked.

    Raises:
        InputError: a bad margin, or an effort limit that is not finite and positive.
    """
    m = _margins(margins)
    if not (np.all(np.isfinite(robot.effort_limit)) and np.all(robot.effort_limit > 0)):
        raise InputError("the excitation needs finite effort limits on every joint")
    basis = dyn.base_parameters(robot) if basis is None else basis
    return _Problem(robot, basis, H, f, m, coulomb=True)


def _start(problem: _Problem, seed: int) -> np.ndarray:
    """The unoptimised start: random coefficients decaying with the harmonic, offsets at the
    middle of the ranges, scaled until every limit is at most half used (at most 60 times by
    0.8). ``problem`` holds the condition number of the last point it evaluated."""
    nv, H, f = problem.nv, problem.H, problem.f
    rng = np.random.default_rng(seed)
    reach = np.where(np.isfinite(problem.half), problem.half * 2 * math.pi * f, np.inf)
    span = np.minimum(problem.vmax, reach)
    span = np.where(np.isfinite(span), span, 1.0)
    af = rng.uniform(-1, 1, (nv, H - 1)) * span[:, None] / np.arange(1, H)
    bf = rng.uniform(-1, 1, (nv, H - 1)) * span[:, None] / np.arange(1, H)
    z0 = np.concatenate([problem.mid, af.ravel(), bf.ravel()])
    for _ in range(60):
        used = 1.0 - problem.constraints(z0)
        if used.max() <= 0.5:
            break
        z0 = np.concatenate([problem.mid, 0.8 * z0[nv:]])
        z0[:nv] = problem.mid + (z0[:nv] - problem.mid)
    return z0


#: the search stops once its best condition number has improved by less than PLATEAU_RTOL
#: (relative) over the last PLATEAU_WINDOW iterations: on the seed arm's defaults it is then
#: within 0.2 % of where 150 iterations take it, in half the time
PLATEAU_WINDOW = 20
PLATEAU_RTOL = 1e-3


class _Plateau(Exception):
    """Raised by :class:`_Candidates` to stop SLSQP: the best condition number levelled off."""


class _Candidates:
    """SLSQP's callback. Its iterates may leave the limits far behind (the first steps by 100
    times): each iterate, scaled back inside if need be, is a candidate, and the best (the
    lowest condition number, ``cond`` at ``z``) is kept. Counts the iterations, moves the
    progress bar ``bar`` if there is one, and stops the search (:class:`_Plateau`) once the
    best has improved by less than :data:`PLATEAU_RTOL` over :data:`PLATEAU_WINDOW`
    iterations."""

    def __init__(self, problem: _Problem, z0: np.ndarray, cond0: float, bar=None) -> None:
        self.problem, self.bar = problem, bar
        self.iterations = 0
        self.cond, self.z = cond0, z0.copy()
        self.best: list[float] = [cond0]  # the best after each iteration (0: the start)

    def __call__(self, z: np.ndarray) -> None:
        self.iterations += 1
        zf = _feasible(self.problem, z)
        if zf is not None and self.problem.cond < self.cond:
            self.cond, self.z = self.problem.cond, zf
        self.best.append(self.cond)
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(cond=f"{self.problem.cond:.4g}")
        if len(self.best) > PLATEAU_WINDOW:
            before = self.best[-PLATEAU_WINDOW - 1]
            if before - self.cond <= PLATEAU_RTOL * before:
                raise _Plateau(
                    f"the condition number improved by less than {100 * PLATEAU_RTOL:g} % over "
                    f"the last {PLATEAU_WINDOW} iterations ({before:.5g} to {self.cond:.5g})"
                )


class _Search(NamedTuple):
    """What :func:`_optimise` found.

    Attributes:
        z: the free variables chosen (``problem`` evaluated there last).
        cond: the base regressor's condition number at ``z`` on the design grid.
        iterations, seconds, converged, message: the optimiser's account.
    """

    z: np.ndarray
    cond: float
    iterations: int
    seconds: float
    converged: bool
    message: str


def _optimise(problem: _Problem, z0: np.ndarray, cond0: float, max_iterations: int,
              progress: bool) -> _Search:  # fmt: skip
    """SLSQP from ``z0`` (of condition number ``cond0``): its last iterate if it holds every
    limit and is no worse than the best candidate (:class:`_Candidates`), else that one."""
    from scara.core.progress import bar as progress_bar

    # on a terminal only: in a log, the identification's line per stage says it
    bar = progress_bar(max_iterations, "excitation", "it", progress, leave=False)
    candidates = _Candidates(problem, z0, cond0, bar)
    start = time.perf_counter()
    try:
        res = minimize(
            problem.objective,
            z0,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": problem.constraints}],
            options={"maxiter": max_iterations, "ftol": 1e-6},
            callback=candidates,
        )
        z, converged, message = res.x, bool(res.success), str(res.message)
    except _Plateau as stop:  # levelled off: the best candidate, a converged search
        z, converged, message = candidates.z, True, str(stop)
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - start
    if np.min(problem.constraints(z)) < 0.0 or problem.cond > candidates.cond:
        z = candidates.z
    problem.constraints(z)
    return _Search(z, problem.cond, candidates.iterations, seconds, converged, message)


def design(
    robot: Robot,
    harmonics: int = 5,
    base_frequency: float = 0.1,
    periods: int = 2,
    seed: int = 0,
    margins: dict[str, float] | None = None,
    max_iterations: int = 150,
    progress: bool = False,
    basis: dyn.BaseParameters | None = None,
) -> ExcitationDesign:
    """Optimise a Fourier excitation of ``robot`` (see the module docstring).

    Args:
        harmonics: H >= 2 per joint.
        base_frequency: f [Hz] (period 1 / f).
        periods: whole periods in the experiment (its duration is ``periods / f``).
        seed: of the unoptimised start's random coefficients.
        margins: fractions of the limits (:data:`DEFAULT_MARGINS`, those given replace).
        max_iterations: SLSQP iterations at most.
        progress: a tqdm bar over the iterations.
        basis: the base parameters (default :func:`scara.dynamics.base_parameters`).

    Raises:
        InputError: a bad argument, or a robot without finite limits to design within.
    """
    robot = as_robot(robot)
    H = as_int(harmonics, "harmonics", minimum=2)
    f = as_scalar(base_frequency, "base_frequency", positive=True)
    periods = as_int(periods, "periods", minimum=1)
    seed = as_int(seed, "seed", minimum=0)
    max_iterations = as_int(max_iterations, "max_iterations", minimum=1)
    problem = _problem(robot, H, f, margins, basis)
    z0 = _start(problem, seed)
    cond0 = problem.cond
    duration = periods / f
    initial = problem.excitation(z0, duration)
    search = _optimise(problem, z0, cond0, max_iterations, progress)
    optimised = problem.excitation(search.z, duration)
    return ExcitationDesign(
        excitation=optimised,
        initial=initial,
        condition_initial=cond0,
        condition_optimised=search.cond,
        limits_used=limits_used(robot, optimised),
        iterations=search.iterations,
        seconds=search.seconds,
        converged=search.converged,
        message=search.message,
    )
