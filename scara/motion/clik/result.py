"""The result of a CLIK run (:func:`scara.clik.solve`): joint references and their metrics."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scara.model import kinematics as kin
from scara.motion.runfile import load_npz, save_npz

RUN_KEYS = ("t", "q", "dq", "ddq", "x", "x_ref", "manipulability")


@dataclass
class ClikResult:
    """Joint references from a CLIK run, with their metrics.

    Attributes:
        scheme: a key of :data:`scara.clik.SCHEMES`.
        t: (N,) [s].  q, dq, ddq: (N, 4) joint positions, velocities, accelerations.
        x: (N, 4) pose reached ``[x, y, z, phi]``.  x_ref: (N, 4) desired pose.
        manipulability: (N,) w of the planar arm, |a1 a2 sin th2| [m^2].
        manipulability_reduced: (N,) w of the (y, z, phi) rows that the pseudoinverse scheme
            maximises.
        tracked: operational components the scheme tracks (0..3 = x, y, z, phi).
        gains: the gains used (scalars or lists).
        q_lower, q_upper: (4,) the URDF's joint limits the run is held against (None when
            unknown, e.g. a result built by hand): :meth:`joint_limit_report`.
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
    q_lower: np.ndarray | None = None
    q_upper: np.ndarray | None = None

    def joint_limit_report(self) -> dict[str, list] | None:
        """Per joint: samples of q outside [q_lower, q_upper], and the worst excursion beyond
        a limit [rad or m] (0 inside); None without limits."""
        if self.q_lower is None or self.q_upper is None:
            return None
        below, above = self.q_lower - self.q, self.q - self.q_upper
        outside = (below > 0) | (above > 0)
        worst = np.maximum(np.maximum(below, above).max(axis=0), 0.0)
        return {
            "joint_limit_samples": outside.sum(axis=0).astype(int).tolist(),
            "joint_limit_excursion": worst.tolist(),
        }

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
        limits = self.joint_limit_report()
        if limits is not None:
            out.update(limits, n_samples=int(len(self.t)))
        return out

    def save(self, path) -> None:
        """Write the run to ``path`` (.npz) with the DESIGN.md keys."""
        import json

        arrays = {k: getattr(self, k) for k in RUN_KEYS}
        arrays["manipulability_reduced"] = self.manipulability_reduced
        arrays["scheme"] = np.array(self.scheme)
        arrays["tracked"] = np.array(self.tracked)
        arrays["gains"] = np.array(json.dumps(self.gains))
        if self.q_lower is not None and self.q_upper is not None:
            arrays["q_lower"], arrays["q_upper"] = self.q_lower, self.q_upper
        save_npz(path, arrays)

    @classmethod
    def load(cls, path) -> ClikResult:
        """Read a run written by :meth:`save`, checked (scara.runfile.RUN_SCHEMA).

        Raises:
            RunFileError: the file is missing, corrupt or not a sound run (names the array).
        """
        import json

        from scara.core.errors import RunFileError
        from scara.motion.clik.registry import SCHEMES

        a = load_npz(path, RUN_KEYS + ("scheme",), nv=4)
        if str(a["scheme"]) not in SCHEMES:
            raise RunFileError(
                f"{path}: array 'scheme' is {str(a['scheme'])[:40]!r}, not one of {tuple(SCHEMES)}"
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
            q_lower=a.get("q_lower"),
            q_upper=a.get("q_upper"),
        )
