"""What the simulated plant adds to the rigid-body model: actuator limits and hard stops.

Example::

    >>> import scara
    >>> from scara import simulation
    >>> from scara.control import ConstantTorque
    >>> from scara.plant import PlantOptions
    >>> robot = scara.load_robot()
    >>> tau = [300.0, 0.0, -58.86, 0.0]  # 300 > 200 N m on joint 1; the quill held up
    >>> push = ConstantTorque(robot, tau=tau, q0=[0.0, 1.0, 0.7, 0.0])
    >>> run = simulation.simulate(robot, push, None, duration=0.2)  # saturation is on
    >>> print(run.tau_cmd[0, 0], run.tau[0, 0])  # commanded, applied on joint 1 [N m]
    300.0 200.0
    >>> run.metrics()["saturated_steps"]
    [201, 0, 0, 0]
    >>> options = PlantOptions(saturation=False)  # the torque as commanded
    >>> free = simulation.simulate(robot, push, None, duration=0.2, plant_options=options)
    >>> print(free.tau[0, 0])
    300.0

The simulator (:func:`scara.simulation.simulate`) applies, inside its compiled plant step:

* **Actuator saturation** (on by default): the torque the plant receives is the commanded one
  clipped to the URDF's effort limits, ``tau = clip(u, -tau_max, tau_max)``; with
  ``torque_rate_limit`` [N m/s or N/s] its change per control step is also bounded,
  ``|tau_k - tau_k-1| <= rate dt``. The run logs both the commanded (``tau_cmd``) and the
  applied (``tau``) torque and counts, per joint, the steps where they differ.
* **Hard stops** (off by default): beyond a URDF joint limit the joint meets a stiff
  spring-damper, ``tau_stop = -(K p + D v)`` for a penetration p > 0 moving at v into the
  stop, clipped at zero so that the stop pushes and never pulls. K and D are set per joint
  from a natural frequency and a damping ratio at the joint's inertia B_ii (the diagonal of
  B at the start): ``K = B_ii omega^2``, ``D = 2 zeta omega B_ii``. The default
  omega = 200 rad/s and zeta = 0.7 give a penetration of ``F / K`` under a push F (the
  quill, B_33 ~ 8 kg, pushed with its full 300 N: 0.9 mm) and, at the 1 ms plant step,
  ``omega h = 0.2``: well inside classical RK4's stability limit (about 2.8); the contact's
  period is 31 steps. The damping force jumps where a joint enters a stop, so the plant step
  redoes a step in which a joint enters or leaves one as 16 RK4 steps, and the one holding
  the event as 16 again (:func:`scara.motion.loop.plant_step`): peak penetration and rebound
  energy within 1 % of an event-resolved reference whatever the phase of the entry (one
  RK4 step across the entry errs by up to 9 % and 18 %). A frequency with
  ``omega h > 0.5`` is refused: use substeps.
* **Stiction** (whenever a joint has Coulomb friction): :mod:`scara.motion.stiction`.
* **Rotor coupling** (off by default): ``rotor_coupling = True`` gives the plant the rotors'
  full inertia, ``(B(q) + B_c) ddq = tau - n(q, dq)`` with the constant coupling B_c of
  :func:`scara.model.rotors.coupling_matrix` (on the reference arm B14 = B24 = -0.025 kg m^2,
  B12 + 0.0405 kg m^2), which the controllers' model (Pinocchio's diagonal armature) does not
  have: :mod:`scara.motion.rotor_coupling`. An arm whose rotors ride on carriers turning about
  other axes is refused. Off, the plant step is as before, bit for bit. (The hard stops' K
  and D stay set from B_ii without B_c, and the divergence check's energy bound is B's.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from scara.core.errors import InputError
from scara.core.validate import as_numbers, as_scalar
from scara.model.robot import Robot

MAX_STOP_OMEGA_H = 0.5  # omega h above which the contact is resolved by too few steps


@dataclass(frozen=True)
class PlantOptions:
    """Actuator and joint limits of the simulated plant (see the module docstring).

    Attributes:
        saturation: clip the applied torque at the URDF effort limits.
        torque_rate_limit: bound on the applied torque's rate [N m/s or N/s], a number for
            every joint or one per joint; None for no bound.
        hard_stops: a spring-damper contact beyond each joint limit.
        stop_frequency: omega [rad/s] of the contact at the joint's inertia.
        stop_damping_ratio: zeta of the contact (0 < zeta <= 2).
        stribeck_velocity: v_s [rad/s or m/s] of a Stribeck curve, the Coulomb level of a
            sliding joint F_c + (F_s - F_c) exp(-(v / v_s)^2) (from the static level F_s at
            rest down to F_c); None: F_c at every speed (:mod:`scara.motion.stiction`).
        rotor_coupling: the rotors' inertial coupling in the plant's B(q)
            (:mod:`scara.motion.rotor_coupling`); off: Pinocchio's armature alone.
    """

    saturation: bool = True
    torque_rate_limit: float | tuple[float, ...] | None = None
    hard_stops: bool = False
    stop_frequency: float = 200.0
    stop_damping_ratio: float = 0.7
    stribeck_velocity: float | None = None
    rotor_coupling: bool = False

    def __post_init__(self) -> None:
        """Each option checked on its own (one rate per joint is checked in :meth:`arrays`).

        Raises:
            InputError: names the option and the value.
        """
        for key in ("saturation", "hard_stops", "rotor_coupling"):
            if not isinstance(getattr(self, key), bool | np.bool_):
                raise InputError(
                    f"plant option {key} must be true or false, got {getattr(self, key)!r}"
                )
        if self.torque_rate_limit is not None:
            r = as_numbers(self.torque_rate_limit, None, "plant option torque_rate_limit")
            if r.ndim > 1 or r.size == 0 or np.any(r <= 0):
                raise InputError(
                    "plant option torque_rate_limit must be one number or one per joint, each "
                    f"> 0 [N m/s or N/s], got {self.torque_rate_limit!r}"
                )
        as_scalar(self.stop_frequency, "plant option stop_frequency", positive=True, unit="rad/s")
        if self.stribeck_velocity is not None:
            as_scalar(self.stribeck_velocity, "plant option stribeck_velocity", positive=True,
                      unit="rad/s or m/s")  # fmt: skip
        z = as_scalar(self.stop_damping_ratio, "plant option stop_damping_ratio")
        if not 0 < z <= 2:
            raise InputError(f"plant option stop_damping_ratio must be in (0, 2], got {z:g}")

    def arrays(self, plant: Robot, q0: np.ndarray, dt: float, substeps: int) -> dict:
        """The per-joint rows the compiled plant step reads: effort limit (inf without
        saturation), rate bound per control step (inf without), joint limits, stop K and D
        (0 without hard stops).

        Raises:
            InputError: a value out of range, or a contact too stiff for the plant step.
        """
        nv = plant.model.nv
        lim = plant.effort_limit.copy() if self.saturation else np.full(nv, np.inf)
        rate = np.full(nv, np.inf)
        if self.torque_rate_limit is not None:
            r = np.atleast_1d(np.asarray(self.torque_rate_limit, dtype=float))
            if r.size == 1:
                r = np.full(nv, float(r[0]))
            if r.shape != (nv,):
                raise InputError(
                    f"plant option torque_rate_limit must be one number or {nv} (one per "
                    f"joint), got {self.torque_rate_limit!r}"
                )
            rate = r * dt
        ks, ds = np.zeros(nv), np.zeros(nv)
        if self.hard_stops:
            w, z = float(self.stop_frequency), float(self.stop_damping_ratio)
            h = dt / substeps
            if w * h > MAX_STOP_OMEGA_H:
                raise InputError(
                    f"plant option stop_frequency = {w:g} rad/s is too stiff for the plant step "
                    f"{h:g} s (omega h = {w * h:.3g} > {MAX_STOP_OMEGA_H:g}); use at least "
                    f"{math.ceil(w * dt / MAX_STOP_OMEGA_H)} substeps or a lower frequency"
                )
            B = np.diag(pin.crba(plant.model, plant.model.createData(), q0))
            ks, ds = B * w**2, 2.0 * z * w * B
            finite = np.isfinite(plant.q_lower) & np.isfinite(plant.q_upper)
            ks, ds = np.where(finite, ks, 0.0), np.where(finite, ds, 0.0)
        vs = np.full(nv, float(self.stribeck_velocity or 0.0))
        return {"lim": lim, "rate": rate, "lo": plant.q_lower, "hi": plant.q_upper,
                "ks": ks, "ds": ds, "vs": vs}  # fmt: skip

    def describe(self) -> dict[str, object]:
        """The options as plain data (for run files and reports)."""
        out: dict[str, object] = {
            "saturation": bool(self.saturation),
            "torque_rate_limit": self.torque_rate_limit,
            "hard_stops": bool(self.hard_stops),
            "stop_frequency": float(self.stop_frequency),
            "stop_damping_ratio": float(self.stop_damping_ratio),
        }
        if self.stribeck_velocity is not None:  # only when set: older run files stay as they were
            out["stribeck_velocity"] = float(self.stribeck_velocity)
        if self.rotor_coupling:  # likewise
            out["rotor_coupling"] = True
        return out
