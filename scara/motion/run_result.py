"""The result of a closed-loop run (:func:`scara.simulation.simulate`): its arrays, its
metrics and its run file (:meth:`SimResult.save`, :meth:`SimResult.load`, read against
:data:`scara.runfile.RUN_SCHEMA`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scara.core.columns import column_abs_max
from scara.model import kinematics as kin
from scara.motion.runfile import load_npz, save_npz

#: the arrays every run file of a closed-loop run holds
RUN_KEYS = ("t", "q", "dq", "ddq", "tau", "x", "x_ref")


@dataclass
class SimResult:
    """A closed-loop run.

    Attributes:
        t: (N,) [s].  q, dq, ddq: (N, nv) plant state and acceleration.
        tau: (N, nv) torque applied over [t_k, t_k+1) [N m, N] (saturated: scara.plant).
        tau_cmd: (N, nv) torque the controller commanded (None in an older run file: then
            taken as ``tau``).
        x: (N, 4) pose reached.  x_ref: (N, 4) desired pose.
        q_ref: (N, nv) joint reference (NaN for operational-space control).
        effort_limit: (nv,) from the plant's URDF.
        joint_limit_steps, torque_limit_steps: (nv,) how many steps were outside the joint
            limits / commanded above the effort limits.
        logs: the controller's extra arrays (e.g. ``pi_hat``).
        name, controller, gains: labels for reports.
        plant_options: the plant's limits (:meth:`scara.plant.PlantOptions.describe`).
        plant: which plant ran: ``{"urdf": path, "payload": kg}`` (rebuild it with
            ``scara.load_robot(urdf, payload=payload)``); empty in an older run file.
        q_meas, dq_meas: (N, nv) what the controller measured, with sensors
            (:class:`scara.sensors.SensorOptions`, described in ``sensors``); else None.
        energy: the plant's energy ledger over the run, per joint [J]: ``work_in`` (of the
            applied torque and the disturbance) and ``losses`` (friction's work, the stops'
            work and the kinetic energy of stiction's catches); kinetic + potential energy
            + losses = initial energy + work in (:func:`scara.core.kernels.ledger`). Not
            kept in run files.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    x: np.ndarray
    x_ref: np.ndarray
    q_ref: np.ndarray
    effort_limit: np.ndarray
    joint_limit_steps: np.ndarray
    torque_limit_steps: np.ndarray
    logs: dict[str, np.ndarray] = field(default_factory=dict)
    name: str = ""
    controller: str = ""
    gains: dict = field(default_factory=dict)
    tau_cmd: np.ndarray | None = None
    plant_options: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)
    q_meas: np.ndarray | None = None
    dq_meas: np.ndarray | None = None
    sensors: dict = field(default_factory=dict)
    energy: dict = field(default_factory=dict)
    title: str = ""  # the controller in words, recorded as text (a replay imports nothing)

    def error(self) -> np.ndarray:
        """(N, 4) pose error x_ref - x (orientation wrapped)."""
        return kin._pose_error(self.x_ref, self.x)

    def metrics(self) -> dict[str, object]:
        """Tracking errors, joint error, peak torque against the limit, chattering."""
        e = self.error()
        ep = np.linalg.norm(e[:, :3], axis=1)
        span = float(self.t[-1] - self.t[0]) or 1.0
        peak = column_abs_max(self.tau)
        out: dict[str, object] = {
            "max_position_error_m": float(ep.max()),
            "rms_position_error_m": float(np.sqrt(np.mean(ep**2))),
            "max_orientation_error_rad": float(np.abs(e[:, 3]).max()),
            "final_position_error_m": float(ep[-1]),
            "peak_torque": peak.tolist(),
            "effort_limit": self.effort_limit.tolist(),
            "peak_torque_fraction_of_limit": (peak / self.effort_limit).tolist(),
            "torque_variation_per_s": (
                np.abs(np.diff(self.tau, axis=0)).sum(axis=0) / span
            ).tolist(),
            "joint_limit_steps": self.joint_limit_steps.tolist(),
            "torque_limit_steps": self.torque_limit_steps.tolist(),
        }
        cmd = self.tau if self.tau_cmd is None else self.tau_cmd
        saturated = np.sum(cmd != self.tau, axis=0)
        out["saturated_steps"] = saturated.tolist()
        out["saturated_fraction"] = (saturated / len(self.t)).tolist()
        out["peak_commanded_torque"] = column_abs_max(cmd).tolist()
        out.update(self.effort())
        if np.all(np.isfinite(self.q_ref)):
            out["max_joint_error"] = column_abs_max(self.q_ref - self.q).tolist()
        return out

    def effort(self) -> dict[str, object]:
        """The torque effort, joint by joint and normalised (the torque is held over each step).

        * ``torque_squared_integral_per_joint``: int tau_i^2 dt per joint [N^2 m^2 s for a
          revolute joint, N^2 s for a prismatic one: the two are never added];
        * ``normalized_effort_s``: sum_i int (tau_i / tau_max,i)^2 dt [s], each joint's torque
          as a fraction of its effort limit (None when a limit is not a finite positive number).
        """
        dt = np.diff(self.t)[:, None]
        per_joint = np.sum(self.tau[:-1] ** 2 * dt, axis=0)
        limit = np.asarray(self.effort_limit, dtype=float)
        ok = bool(np.all(np.isfinite(limit) & (limit > 0)))
        out: dict[str, object] = {
            "torque_squared_integral_per_joint": per_joint.tolist(),
            "normalized_effort_s": float(np.sum(per_joint / limit**2)) if ok else None,
        }
        if not ok:
            out["normalized_effort_s_null_reason"] = "an effort limit is not a finite number > 0"
        return out

    def save(self, path) -> None:
        import json

        arrays = {k: getattr(self, k) for k in RUN_KEYS + ("q_ref", "effort_limit")}
        arrays["joint_limit_steps"] = self.joint_limit_steps
        arrays["torque_limit_steps"] = self.torque_limit_steps
        for key in ("tau_cmd", "q_meas", "dq_meas"):
            if getattr(self, key) is not None:
                arrays[key] = getattr(self, key)
        meta = {"name": self.name, "controller": self.controller, "gains": self.gains}
        if self.title:
            meta["title"] = self.title
        if self.plant_options:
            meta["plant_options"] = self.plant_options
        if self.plant:
            meta["plant"] = _with_digest(self.plant)
        if self.sensors:
            meta["sensors"] = self.sensors
        arrays["meta"] = np.array(json.dumps(meta))
        for k, v in self.logs.items():
            arrays[f"log_{k}"] = v
        save_npz(path, arrays)

    @classmethod
    def load(cls, path) -> SimResult:
        """Read a run written by :meth:`save`, checked (scara.runfile.RUN_SCHEMA).

        Raises:
            RunFileError: the file is missing, corrupt or not a sound run (names the array).
        """
        import json

        from scara.core.errors import RunFileError

        a = load_npz(path, RUN_KEYS + ("tau", "meta"))
        meta = json.loads(str(a["meta"]))  # a JSON object: checked by load_npz
        for key, kind in (("name", str), ("controller", str), ("title", str), ("gains", dict),
                          ("plant_options", dict), ("plant", dict),
                          ("sensors", dict)):  # fmt: skip
            if key in meta and not isinstance(meta[key], kind):
                raise RunFileError(f"{path}: array 'meta': {key!r} must be a {kind.__name__}")
        nv = a["q"].shape[1]
        return cls(
            t=a["t"],
            q=a["q"],
            dq=a["dq"],
            ddq=a["ddq"],
            tau=a["tau"],
            x=a["x"],
            x_ref=a["x_ref"],
            q_ref=a.get("q_ref", np.full_like(a["q"], np.nan)),
            effort_limit=a.get("effort_limit", np.full(nv, np.inf)),
            joint_limit_steps=a.get("joint_limit_steps", np.zeros(nv, int)),
            torque_limit_steps=a.get("torque_limit_steps", np.zeros(nv, int)),
            logs={k[4:]: v for k, v in a.items() if k.startswith("log_")},
            name=meta.get("name", ""),
            controller=meta.get("controller", ""),
            gains=meta.get("gains", {}),
            tau_cmd=a.get("tau_cmd"),
            plant_options=meta.get("plant_options", {}),
            plant=meta.get("plant", {}),
            q_meas=a.get("q_meas"),
            dq_meas=a.get("dq_meas"),
            sensors=meta.get("sensors", {}),
            title=meta.get("title", ""),
        )


def _with_digest(plant: dict) -> dict:
    """``plant`` with the SHA-256 of its URDF's bytes (``sha256``) when the file can be read,
    so that a replay can tell whether the file it draws is the one the run had."""
    import hashlib

    urdf = plant.get("urdf")
    if not isinstance(urdf, str) or "sha256" in plant:
        return plant
    try:
        with open(urdf, "rb") as f:
            digest = hashlib.sha256(f.read()).hexdigest()
    except OSError:
        return plant
    return {**plant, "sha256": digest}
