"""The protocol the simulator expects from a controller, and shared pieces.

A controller is prepared once with the reference and the control time grid, then asked for
one torque per control step, in order (state in, torque out)::

    ctrl.prepare(reference, t)            # t: (N,) control instants [s]
    q0, dq0 = ctrl.initial_state()        # where the reference starts, at rest
    tau_k = ctrl.torque(k, q_k, dq_k)     # k = 0 .. N-1, held over [t_k, t_k+1)
    x_ref, q_ref = ctrl.reference(k)      # desired pose (4,) and joints (4,) or None
    ctrl.reference_arrays()               # the same on the whole grid: (N, 4), (N, 4) or None
    ctrl.logs()                           # extra arrays to keep in the result

Before a run the simulator asks ``ctrl.check_plant(plant)`` (is the plant the arm the
controller was built for?) and ``ctrl.columns_per_step()`` (for its memory estimate).

Joint-space controllers take a :class:`~scara.clik.ClikResult` as reference, the
operational-space one a :class:`~scara.trajectory.Trajectory`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from scara.core.errors import ControllerError, GainError, InputError, NotScaraError
from scara.core.validate import as_numbers
from scara.model import kinematics as kin
from scara.model.robot import Robot
from scara.motion.gains import gain_values, sampled_loop_radius, stability_edge

#: Gains are refused unless the sampled loop stays stable with every gain 25 % larger.
STABILITY_MARGIN = 1.25


class SampledLoop(NamedTuple):
    """What the sensors add to a sampled loop (:func:`scara.gains.sampled_loop_matrix`)."""

    delay: int = 0  # [control periods] between measurement and torque
    filter_a: float | None = None  # velocity filter coefficient (None: the true velocity)

    def describe(self) -> str:
        """``with 1 period of delay and the filtered velocity (a = 0.533)``, or ""."""
        parts = []
        if self.delay:
            parts.append(f"{self.delay} period{'s' if self.delay > 1 else ''} of delay")
        if self.filter_a is not None:
            parts.append(f"the filtered velocity (a = {self.filter_a:.3g})")
        return f" with {' and '.join(parts)}" if parts else ""


class Controller(ABC):
    """Base class: a controller computes torques from a model of the robot.

    Besides the protocol above, a controller class says what the study needs to know about
    it (class attributes and class methods, all with defaults, so that a new controller
    needs none of them to run in a study):

    * :attr:`name`: its name in the registry :data:`scara.control.CONTROLLERS` and in run
      files; :attr:`title`: in words, for headings and figure titles;
    * :attr:`reference_kind`: ``"pose"`` (it tracks the operational-space path, a
      :class:`~scara.trajectory.Trajectory`) or ``"joint"`` (a CLIK result,
      :class:`JointSpaceController`);
    * :attr:`log_keys` and :meth:`log_columns`: the arrays :meth:`logs` returns;
    * :meth:`metrics`: metrics of a run of this controller beyond the common ones.

    What a person sees of its runs (figures, the report's paragraph) is the presentation
    layer's: :mod:`scara.views.controllers`, with a default for any controller.
    """

    name = "controller"
    title = "Controller"
    reference_kind = "pose"
    #: The keys of :meth:`logs` (kept as ``log_<key>`` in the run file).
    log_keys: tuple[str, ...] = ()

    @classmethod
    def log_columns(cls, nv: int) -> int:
        """Float64 values per step that :meth:`logs` holds for an arm of ``nv`` joints (for
        the study's memory estimate)."""
        return 0

    @classmethod
    def metrics(cls, run) -> dict[str, object]:
        """Metrics of a run (a :class:`~scara.simulation.SimResult`) of this controller, added
        to the common ones of :func:`scara.study.control_metrics` (default: none)."""
        return {}

    def __init__(self, model: Robot) -> None:
        if not isinstance(model, Robot):
            raise InputError(
                f"a controller needs a scara.Robot as its model, got {type(model).__name__}"
            )
        self.model = model
        self.data = model.model.createData()
        self.t = np.zeros(0)
        self.dt = 0.0
        self.sensors: object | None = None  # SensorOptions of the runs (expect_sensors)

    def friction_model(self) -> np.ndarray:
        """The friction the controller compensates, ``[F_v; F_c]`` (2, nv): the model's
        viscous friction (the motors' data sheet, reflected through the gears) and no
        Coulomb friction. Coulomb friction (the URDF's ``<dynamics friction>``) belongs to
        the plant alone: the controllers' model does not know it."""
        nv = self.model.model.nv
        return np.vstack([self.model.viscous_friction, np.zeros(nv)])

    @abstractmethod
    def prepare(self, reference: object, t: np.ndarray) -> None:
        """Precompute the reference on the control grid ``t`` (N,) [s]."""

    @abstractmethod
    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q0, dq0) at the start of the reference."""

    @abstractmethod
    def torque(self, k: int, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Torque (nv,) [N m, N] at step k for the measured state."""

    @abstractmethod
    def reference(self, k: int) -> tuple[np.ndarray, np.ndarray | None]:
        """(x_ref (4,), q_ref (4,) or None) at step k."""

    def reference_arrays(self) -> tuple[np.ndarray, np.ndarray | None]:
        """The whole reference on the grid: x_ref (N, 4) and q_ref (N, nv) or None."""
        refs = [self.reference(k) for k in range(len(self.t))]
        x = np.stack([r[0] for r in refs])
        q = None if refs[0][1] is None else np.stack([r[1] for r in refs])  # type: ignore[misc]
        return x, q

    def logs(self) -> dict[str, np.ndarray]:
        """Extra per-step arrays recorded by the controller (e.g. parameter estimates)."""
        return {}

    def bind_plant_log(self, torques: np.ndarray) -> None:
        """Receive the run's log of the torque the plant applied and the one commanded,
        (2, N, nv): ``torques[0]`` applied, ``torques[1]`` commanded, written as the run goes
        (row k after the command of step k): what a controller may know of what the plant
        did, e.g. for anti-windup. Called by the simulator once, after :meth:`prepare`; by
        default unused."""
        return None

    def gains(self) -> dict[str, object]:
        """The gains, for reports."""
        return {}

    def expect_sensors(self, sensors: object | None) -> None:
        """Say what the controller will measure (a :class:`scara.sensors.SensorOptions`, or
        None for the true state), before :meth:`prepare`: the sampled-data checks of the
        gains then account for the sensors' delay and velocity filter
        (:meth:`sampled_loop`)."""
        self.sensors = sensors

    def sampled_loop(self) -> SampledLoop:
        """The measurement's part of the sampled loop at the control period ``self.dt``: the
        delay [steps] and the velocity filter's coefficient a = exp(-2 pi f_c dt) (None:
        the true velocity), from :meth:`expect_sensors`' options (none: (0, None))."""
        sensors = getattr(self, "sensors", None)
        if sensors is None:
            return SampledLoop()
        cutoff = getattr(sensors, "velocity_cutoff", None)
        a = None if cutoff is None else math.exp(-2.0 * math.pi * float(cutoff) * self.dt)
        return SampledLoop(int(getattr(sensors, "delay", 0)), a)

    def columns_per_step(self) -> int:
        """Float64 values per control step that :meth:`prepare` and the run allocate
        (references on the grid, logs), for the simulator's memory estimate."""
        return 0

    def check_plant(self, plant: Robot) -> None:
        """Refuse a plant that is not the arm this controller was built for.

        The plant must have the model's joints (number and kinds, R or P); when the model
        is a SCARA, the plant must be one too (the run logs and compares poses).

        Raises:
            InputError: a different number or kind of joints.
            NotScaraError: the model is a SCARA and the plant is not.
        """
        model = self.model
        if plant.nq != model.nq or _kinds(plant) != _kinds(model):
            raise InputError(
                f"the plant {_arm(plant)} is not the arm the {self.name} controller was built "
                f"for ({_arm(model)}): the joints differ"
            )
        problem = _not_scara(plant)
        if problem and not _not_scara(model):
            raise NotScaraError(
                f"the plant {_arm(plant)} is not an R R P R SCARA with vertical axes ({problem}), "
                f"but the {self.name} controller was built for the SCARA {_arm(model)}"
            )

    def _set_grid(self, t: np.ndarray) -> None:
        t = as_numbers(t, (None,), "t (the control grid)")
        if t.size < 2 or not np.all(np.diff(t) > 0):
            raise InputError("the control grid must be an increasing array of at least 2 times")
        self.t = t
        self.dt = float(t[1] - t[0])


class CompiledLaw:
    """A controller whose law is one Numba function, run with the plant in compiled code.

    A subclass sets ``law = staticmethod(f)`` with ``f(k, q, dq, tau, ctx) -> int`` compiled
    by ``numba.njit(cache=True)``: the torque at step k for the measured (q, dq), written
    into ``tau``; ``ctx`` the tuple :meth:`law_context` returns after :meth:`prepare` (the
    law's arrays and numbers: reference, gains, workspaces, logs, and its model's handle
    from :class:`scara.model.native.NativeModel` for Pinocchio's algorithms through
    :mod:`scara.model.native.calls`); it returns 0, or a code that :meth:`law_error`
    explains. The simulator then runs the whole loop compiled
    (:func:`scara.motion.loop.run_law`); :meth:`torque` calls the same law from Python.
    """

    law = None
    _ctx: tuple = ()

    def law_context(self) -> tuple:
        """The law's ``ctx`` (after :meth:`prepare` and :meth:`bind_plant_log`)."""
        return self._ctx

    def law_error(self, code: int, k: int, q: np.ndarray) -> Exception:
        """The error for the law's return ``code`` (not 0) at step k, measured position q."""
        return ControllerError(
            f"the {self.name} controller's law returned the error code {code} at step {k} "
            f"(q = {np.round(q, 6).tolist()})"
        )

    def torque(self, k: int, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """The law's torque at step k, stepped from Python (a new array)."""
        q = np.ascontiguousarray(q, dtype=np.float64)
        dq = np.ascontiguousarray(dq, dtype=np.float64)
        tau = np.zeros(q.size)
        code = type(self).law(k, q, dq, tau, self._ctx)
        if code:
            raise self.law_error(code, k, q)
        return tau


def compiled_law(controller: Controller) -> tuple[object, tuple] | None:
    """(law, ctx) when ``controller`` runs compiled, else None (its Python ``torque``).

    A controller runs compiled when its class has a law (:class:`CompiledLaw`) and the
    class that gives it the law is the one that gives it its ``torque`` or a subclass of
    it: a subclass that writes its own Python ``torque`` over a compiled controller runs
    that ``torque``.
    """
    cls = type(controller)
    if getattr(cls, "law", None) is None:
        return None
    owner = next(c for c in cls.__mro__ if "law" in vars(c))
    torque_owner = next(c for c in cls.__mro__ if "torque" in vars(c))
    if not issubclass(owner, torque_owner):
        return None
    return cls.law, controller.law_context()


class JointSpaceController(Controller):
    """A controller tracking joint references q_d, dq_d, ddq_d from a CLIK result."""

    reference_kind = "joint"

    def prepare(self, reference: object, t: np.ndarray) -> None:
        from scara.motion.clik import ClikResult

        if not isinstance(reference, ClikResult):
            raise InputError(
                f"{self.name} is a joint-space controller: its reference must be a ClikResult "
                f"(from scara.clik.solve), got {type(reference).__name__}"
            )
        self._check_reference(reference)
        self._set_grid(t)
        tr = reference.t

        def on_grid(a: np.ndarray) -> np.ndarray:
            return np.stack([np.interp(self.t, tr, a[:, j]) for j in range(a.shape[1])], axis=1)

        self.q_d, self.dq_d, self.ddq_d = (
            on_grid(reference.q),
            on_grid(reference.dq),
            on_grid(reference.ddq),
        )
        self.x_d = on_grid(reference.x_ref)
        self.tune_gains()
        self.check_gains()
        self._after_prepare()

    def tune_gains(self) -> None:
        """Hook for subclasses: gains that depend on the reference (a bandwidth on the arm's
        inertia along the path, :mod:`scara.control.tuning`), set once it is known."""

    def check_gains(self) -> None:
        """Hook for subclasses: refuse gains the sampled loop at ``self.dt`` (with the
        sensors of :meth:`expect_sensors`) cannot keep stable; the reference is known."""

    def _after_prepare(self) -> None:
        """Hook for subclasses (allocate logs, workspaces)."""

    def _check_reference(self, ref: object) -> None:
        """The ClikResult's arrays: finite, one row per time, times increasing."""
        nv = self.model.nq
        what = f"the {self.name} controller's reference"
        t = as_numbers(getattr(ref, "t", None), (None,), f"{what} t")
        n = len(t)
        for key, width in (("q", nv), ("dq", nv), ("ddq", nv), ("x_ref", 4)):
            as_numbers(getattr(ref, key, None), (n, width), f"{what} {key}")
        if n < 1 or not np.all(np.diff(t) > 0):
            raise InputError(f"{what} t must be increasing times, got {n} samples")

    def columns_per_step(self) -> int:
        nv = self.model.nq
        return 6 * nv + 4  # q_d, dq_d, ddq_d, x_d, and their stack R

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q_d[0].copy(), self.dq_d[0].copy()

    def reference(self, k: int) -> tuple[np.ndarray, np.ndarray | None]:
        return self.x_d[k], self.q_d[k]

    def reference_arrays(self) -> tuple[np.ndarray, np.ndarray | None]:
        return self.x_d, self.q_d


class JointPDController(JointSpaceController):
    """A joint-space controller with diagonal gains KP and KD on the joint error (the
    constructor's ``kp``, ``kd``: a scalar or one value per joint, > 0)."""

    #: The closed loop the gains were derived from (:mod:`scara.control.tuning`), or None.
    request = None

    def __init__(self, model: Robot, kp: float | np.ndarray, kd: float | np.ndarray) -> None:
        super().__init__(model)
        n = model.model.nv
        self.kp = diagonal_gain(kp, n, "KP", arg="kp")
        self.kd = diagonal_gain(kd, n, "KD", arg="kd")

    def gains(self) -> dict[str, object]:
        out: dict[str, object] = {"KP": self.kp.tolist(), "KD": self.kd.tolist()}
        if self.request is not None:
            out.update(bandwidth_hz=self.request.bandwidth_hz, damping=self.request.damping)
        return out


class ConstantTorque(Controller):
    """Applies a fixed torque (zero by default): free motion, tests, demos."""

    name = "constant_torque"

    def __init__(self, model: Robot, tau: np.ndarray | None = None, q0=None, dq0=None) -> None:
        super().__init__(model)
        nv = model.model.nv
        self.tau = np.zeros(nv) if tau is None else as_numbers(tau, (nv,), "tau").copy()
        self.q0 = np.zeros(nv) if q0 is None else as_numbers(q0, (nv,), "q0").copy()
        self.dq0 = np.zeros(nv) if dq0 is None else as_numbers(dq0, (nv,), "dq0").copy()

    def prepare(self, reference: object, t: np.ndarray) -> None:
        self._set_grid(t)

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q0.copy(), self.dq0.copy()

    def torque(self, k: int, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        return self.tau

    def reference(self, k: int) -> tuple[np.ndarray, np.ndarray | None]:
        return np.full(4, np.nan), None

    def reference_arrays(self) -> tuple[np.ndarray, np.ndarray | None]:
        return np.full((len(self.t), 4), np.nan), None

    def columns_per_step(self) -> int:
        return 4  # the (NaN) pose reference


def _kinds(robot: Robot) -> str:
    return "".join(robot.joint_kind(i) for i in range(robot.nq))


def _not_scara(robot: Robot) -> str:
    """Why ``robot`` is not a SCARA (:func:`scara.kinematics.geometry`'s reason), or ""."""
    try:
        kin.geometry(robot)
    except NotScaraError as exc:
        return str(exc)
    return ""


def _arm(robot: Robot) -> str:
    """``scara.urdf (4 joints R R P R)``: which arm, for messages."""
    return f"{robot.urdf_path.name} ({robot.nq} joints {' '.join(_kinds(robot))})"


def check_acceleration_gains(
    kp: np.ndarray, kd: np.ndarray, dt: float, what: str, loop: SampledLoop | None = None
) -> None:
    """Refuse acceleration-level gains whose sampled loop (ZOH, dt) lacks the margin.

    Per joint or axis, the loop e'' = -kd e' - kp e with the acceleration held over dt, the
    measurement ``loop.delay`` periods old and the velocity through the sensors' filter
    (:func:`scara.gains.sampled_loop_matrix`; no delay and the true velocity by default),
    is stable iff its spectral radius is < 1 (near kd dt = 2 without delay, kd dt = 1 with
    one period); it must stay so with the gains multiplied by :data:`STABILITY_MARGIN`.
    """
    loop = loop or SampledLoop()
    for i, (p, d) in enumerate(zip(np.atleast_1d(kp), np.atleast_1d(kd))):
        radius = _radius(STABILITY_MARGIN * p, STABILITY_MARGIN * d, dt, loop)
        if not radius < 1.0 and p * dt**2 < 1e-3 and d * dt < 1e-3:
            # far below both edges (KD dt near 2, KP dt^2 near 4): too small, not too large
            raise GainError(
                f"{what}: on axis {i + 1} the gains KP = {p:g}, KD = {d:g} are too small for the "
                f"sampled loop at dt = {dt:g} s to converge (KD dt = {d * dt:.3g}, KP dt^2 = "
                f"{p * dt**2:.3g}: spectral radius {radius:.6g}, not below 1 in double "
                "precision); raise KP and KD"
            )
        if not radius < 1.0:
            kd_max = _largest_stable_kd(float(p), dt, loop)
            edge = stability_edge(lambda s, p=p, d=d: _radius(s * p, s * d, dt, loop))
            largest = (
                f"the largest stable KD is {kd_max:.4g}"
                if kd_max > 0
                else f"no KD is stable with this KP; scale KP and KD by at most "
                f"{edge / STABILITY_MARGIN:.3g}"
            )
            err = GainError(
                f"{what}: on axis {i + 1} the gains KP = {p:g}, KD = {d:g} are beyond the sampled-"
                f"data stability estimate at dt = {dt:g} s{loop.describe()} (KD dt = "
                f"{d * dt:.3g}{', unstable near 2' if loop == SampledLoop() else ''}; the loop "
                f"is unstable from {edge:.3g} times these gains); with a "
                f"{STABILITY_MARGIN:g}x margin {largest}"
            )
            # what a controller whose own gains are scaled into these says in its own units
            err.axis, err.kd_max, err.dt, err.margin = i, kd_max, dt, STABILITY_MARGIN
            raise err


def acceleration_gains_edge(kp, kd, dt: float, loop: SampledLoop | None = None) -> np.ndarray:
    """Per axis, the factor s at which the sampled loop of (s kp, s kd) turns unstable
    (:func:`check_acceleration_gains` refuses s < :data:`STABILITY_MARGIN`)."""
    loop = loop or SampledLoop()
    return np.array(
        [
            stability_edge(lambda s, p=p, d=d: _radius(s * p, s * d, dt, loop))
            for p, d in zip(np.atleast_1d(kp), np.atleast_1d(kd))
        ]
    )


def _radius(kp: float, kd: float, dt: float, loop: SampledLoop) -> float:
    return sampled_loop_radius(float(kp), float(kd), dt, loop.delay, loop.filter_a)


def _largest_stable_kd(kp: float, dt: float, loop: SampledLoop) -> float:
    lo, hi = 0.0, 4.0 / dt
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        ok = _radius(STABILITY_MARGIN * kp, STABILITY_MARGIN * mid, dt, loop) < 1.0
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


def diagonal_gain(
    value: float | np.ndarray,
    n: int,
    name: str,
    allow_zero: bool = False,
    arg: str | None = None,
) -> np.ndarray:
    """(n,) positive gains from a scalar or a vector (diagonal gain matrices).

    ``arg``: the keyword the caller took the gain as, named in the message too.
    """
    try:
        a = gain_values(value, name)
        a = np.full(n, float(a)) if a.ndim == 0 else a
        if a.shape != (n,):
            raise GainError(f"gain {name} must be a finite scalar or ({n},), got {value!r}")
        if np.any(a < 0) or (not allow_zero and np.any(a == 0)):
            rule = ">= 0" if allow_zero else "> 0"
            got = f"{a[0]:g} on all {n}" if np.all(a == a[0]) else a.tolist()
            raise GainError(f"gain {name} must be {rule} on every joint, got {got}")
    except GainError as exc:
        if arg is None or arg == name:
            raise
        raise GainError(f"{exc} (keyword argument {arg!r})") from None
    return a
