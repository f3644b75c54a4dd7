"""The uncertain plant of a Monte-Carlo campaign: distributions, samples, perturbed robots.

A scenario's ``[uncertainty]`` table, e.g.::

    mass_scale = { dist = "truncnormal", mean = 1.0, std = 0.1, low = 0.7, high = 1.3 }
    payload = { dist = "uniform", low = 0.0, high = 2.0 }     # [kg]
    viscous_scale = 1.2                                         # a plain number: fixed
    q0_offset = { dist = "normal", mean = 0.0, std = 0.01 }    # [rad or m], per joint
    noise_seed = true

becomes an :class:`Uncertainty`; ``draw(seed, i)`` gives sample ``i`` as flat named floats,
the same whatever the order samples are drawn in, and :func:`perturbed_plant` applies one.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.stats import truncnorm

from scara.errors import InputError, ScenarioError
from scara.robot import Robot, payload_inertia
from scara.validate import as_int, as_robot

_KEYS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "truncnormal": ("mean", "std", "low", "high"),
}
_SIGN = {"any": "", "nonneg": " >= 0", "pos": " > 0"}


def _number(x: object, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(float(x)):
        raise ScenarioError(f"{where}: must be a finite number, got {x!r}")
    return float(x)


@dataclass(frozen=True)
class Dist:
    """A scalar distribution: ``"fixed"`` (``value``), ``"uniform"`` (``low``, ``high``),
    ``"normal"`` (``mean``, ``std``) or ``"truncnormal"`` (a normal cut to [low, high])."""

    kind: str
    params: tuple[tuple[str, float], ...]

    @classmethod
    def parse(cls, spec: object, where: str, sign: str = "any") -> Dist:
        """``spec`` (a number or ``{dist = ..., ...}``) checked; ``sign`` is ``"any"``,
        ``"nonneg"`` or ``"pos"``: the values it must be able to take."""
        need = _SIGN[sign]
        if not isinstance(spec, Mapping):
            v = _number(spec, where)
            if (sign == "pos" and v <= 0.0) or (sign == "nonneg" and v < 0.0):
                raise ScenarioError(f"{where}: must be{need}, got {v!r}")
            return cls("fixed", (("value", v),))
        kind = spec.get("dist")
        if kind not in _KEYS:
            raise ScenarioError(f"{where}: dist must be one of {', '.join(_KEYS)}, got {kind!r}")
        allowed = ("dist", *_KEYS[kind])
        extra = sorted(str(k) for k in spec if k not in allowed)
        missing = [k for k in _KEYS[kind] if k not in spec]
        if extra or missing:
            what = f"unknown key {extra[0]!r}" if extra else f"missing key {missing[0]!r}"
            raise ScenarioError(f"{where}: {what}; a {kind} takes {', '.join(allowed)}")
        p = {k: _number(spec[k], f"{where}.{k}") for k in _KEYS[kind]}
        if "low" in p and p["low"] > p["high"]:
            raise ScenarioError(f"{where}: low = {p['low']!r} > high = {p['high']!r}")
        if "std" in p and p["std"] < 0.0:
            raise ScenarioError(f"{where}: std must be >= 0, got {p['std']!r}")
        if kind == "truncnormal" and (p["std"] == 0.0 or p["low"] == p["high"]):
            raise ScenarioError(f"{where}: a truncnormal needs std > 0 and low < high")
        if sign != "any":
            lowest = p.get("low", p["mean"] if kind == "normal" and p["std"] == 0.0 else -math.inf)
            if lowest < 0.0 or (sign == "pos" and lowest == 0.0):
                raise ScenarioError(
                    f"{where}: must stay{need}, but this {kind} can give {lowest!r}; use a "
                    f"truncnormal with low{need}"
                )
        return cls(kind, tuple(p.items()))

    def sample(self, rng: np.random.Generator) -> float:
        """One value (a fixed one draws nothing from ``rng``)."""
        p = dict(self.params)
        if self.kind == "fixed":
            return p["value"]
        if self.kind == "uniform":
            return float(rng.uniform(p["low"], p["high"]))
        if self.kind == "normal":
            return float(rng.normal(p["mean"], p["std"]))
        a, b = ((p[k] - p["mean"]) / p["std"] for k in ("low", "high"))
        v = truncnorm.rvs(a, b, loc=p["mean"], scale=p["std"], random_state=rng)
        return float(np.clip(v, p["low"], p["high"]))  # rounding at the bounds


_FIELDS = {  # scenario key -> (sign, sample name)
    "payload": ("nonneg", "payload_kg"),
    "viscous_scale": ("pos", "viscous_scale"),
    "coulomb_scale": ("pos", "coulomb_scale"),
}


@dataclass(frozen=True)
class Uncertainty:
    """The uncertain parameters of a campaign; each ``None`` one keeps the nominal value.

    Attributes:
        mass_scale: one scale [-] of every link's mass and rotational inertia, or a tuple of
            ``(link name, Dist)`` pairs (links not named keep scale 1).
        payload: point mass at the end-effector frame [kg], >= 0.
        viscous_scale, coulomb_scale: scales [-] of the viscous and Coulomb friction, > 0.
        q0_offset: offset of each joint's initial position [rad or m], drawn per joint.
        noise_seed: a fresh sensor-noise seed per sample.
        n_joints: number of joints of ``q0_offset`` (4 for the SCARA).
    """

    mass_scale: Dist | tuple[tuple[str, Dist], ...] | None = None
    payload: Dist | None = None
    viscous_scale: Dist | None = None
    coulomb_scale: Dist | None = None
    q0_offset: Dist | None = None
    noise_seed: bool = False
    n_joints: int = 4

    @classmethod
    def from_dict(cls, table: object, n_joints: int = 4, where: str = "uncertainty") -> Uncertainty:
        """Parse a scenario table; :class:`ScenarioError` naming the key if it is wrong."""
        if not isinstance(table, Mapping):
            raise ScenarioError(f"{where}: must be a table, got {table!r}")
        allowed = ("mass_scale", *_FIELDS, "q0_offset", "noise_seed")
        for k in table:
            if k not in allowed:
                raise ScenarioError(f"{where}: unknown key {k!r}; allowed: {', '.join(allowed)}")
        kw: dict[str, object] = {
            k: Dist.parse(table[k], f"{where}.{k}", sign)
            for k, (sign, _) in _FIELDS.items()
            if k in table
        }
        ms = table.get("mass_scale")
        if isinstance(ms, Mapping) and "dist" not in ms:
            if not ms:
                raise ScenarioError(f"{where}.mass_scale: a per-link table needs a link")
            kw["mass_scale"] = tuple(
                (str(n), Dist.parse(d, f"{where}.mass_scale.{n}", "pos")) for n, d in ms.items()
            )
        elif ms is not None:
            kw["mass_scale"] = Dist.parse(ms, f"{where}.mass_scale", "pos")
        if "q0_offset" in table:
            kw["q0_offset"] = Dist.parse(table["q0_offset"], f"{where}.q0_offset")
        seed = table.get("noise_seed", False)
        if not isinstance(seed, bool):
            raise ScenarioError(f"{where}.noise_seed: must be true or false, got {seed!r}")
        return cls(**kw, noise_seed=seed, n_joints=n_joints)  # type: ignore[arg-type]

    def draw(self, seed: int, i: int) -> dict[str, float]:
        """Sample ``i`` of the campaign ``seed``, from ``SeedSequence([seed, i])`` alone.

        Returns flat floats: ``mass_scale`` (or ``mass_scale_<link>``), ``payload_kg``,
        ``viscous_scale``, ``coulomb_scale``, ``q0_offset_1..n`` [rad or m] and
        ``noise_seed`` (an integer in [0, 2^31)), for the parameters that are set.
        ``seed`` and ``i`` are integers >= 0 (else :class:`~scara.errors.InputError`).
        """
        seed, i = as_int(seed, "seed", minimum=0), as_int(i, "i", minimum=0)
        rng = np.random.default_rng(np.random.SeedSequence([seed, i]))
        out: dict[str, float] = {}
        if isinstance(self.mass_scale, Dist):
            out["mass_scale"] = self.mass_scale.sample(rng)
        elif self.mass_scale is not None:
            out.update((f"mass_scale_{n}", d.sample(rng)) for n, d in self.mass_scale)
        for key, (_, name) in _FIELDS.items():
            d = getattr(self, key)
            if d is not None:
                out[name] = d.sample(rng)
        if self.q0_offset is not None:
            out.update(
                (f"q0_offset_{k + 1}", self.q0_offset.sample(rng)) for k in range(self.n_joints)
            )
        if self.noise_seed:
            out["noise_seed"] = float(rng.integers(0, 2**31))
        return out


def _unit_payload(robot: Robot) -> list[np.ndarray]:
    """Dynamic parameters per joint of a 1 kg payload at the robot's end-effector frame, as
    :func:`scara.load_robot` adds one (:func:`scara.robot.payload_inertia`)."""
    joint, inertia = payload_inertia(robot.model, robot.ee_frame_id, 1.0)
    unit = [np.zeros(10) for _ in range(robot.model.njoints)]
    unit[joint] = inertia.toDynamicParameters()
    return unit


def _link_parts(robot: Robot) -> dict[str, tuple[int, np.ndarray]]:
    """Each link with an inertial: (joint index, dynamic parameters in the joint frame)."""
    model, parts = robot.model, {}
    for b in model.frames:
        if (
            b.type == pin.FrameType.BODY
            and model.frames[b.parentFrame].type == pin.FrameType.FIXED_JOINT
        ):
            f = model.frames[b.parentFrame]  # a link merged into its joint: its own inertia
            parts[b.name] = (int(b.parentJoint), f.placement.act(f.inertia).toDynamicParameters())
    return parts


def perturbed_plant(robot: Robot, sample: Mapping[str, float]) -> Robot:
    """A copy of ``robot`` with one :meth:`Uncertainty.draw` sample applied.

    Every link's mass and rotational inertia (about its centre of mass, which stays put) is
    scaled by ``mass_scale`` (or ``mass_scale_<link>``); the armature k_r^2 I_m (rotor) and a
    payload the robot already carries are not scaled. ``payload_kg`` [kg] is added at the
    end-effector frame as :func:`scara.load_robot` adds one. ``viscous_scale`` scales F_v
    (``viscous_friction``, ``motor_friction``, ``model.damping``), ``coulomb_scale`` the
    Coulomb friction (``coulomb_friction``, ``model.friction``). Other keys (``q0_offset_k``,
    ``noise_seed``) are for the run's set-up and ignored here; absent keys leave a value as is.

    Raises:
        InputError: a value is not finite or not positive, or a link name is unknown.
    """
    as_robot(robot)
    s = {k: _sample_value(k, v) for k, v in sample.items()}
    other = robot.copy()
    model = other.model
    payload = s.get("payload_kg", 0.0)
    unit = _unit_payload(robot) if robot.payload > 0.0 or payload > 0.0 else None
    parts = _link_parts(robot)
    owns = [_own_body(robot, j) for j in range(model.njoints)]
    scales = {n[len("mass_scale_") :]: v for n, v in s.items() if n.startswith("mass_scale_")}
    for n in scales:
        if n not in parts and n not in owns:
            links = ", ".join(robot.link_masses)
            raise InputError(f"sample 'mass_scale_{n}': no link {n!r}; links: {links}")
    default = s.get("mass_scale", 1.0)
    for j in range(model.njoints):
        carried = robot.payload * unit[j] if unit is not None else np.zeros(10)
        merged = [(scales.get(n, default), p) for n, (jj, p) in parts.items() if jj == j]
        own = robot.model.inertias[j].toDynamicParameters() - carried
        own = own - sum((p for _, p in merged), np.zeros(10))
        pi = scales.get(owns[j], default) * own + carried + sum(f * p for f, p in merged)
        if unit is not None:
            pi = pi + payload * unit[j]
        model.inertias[j] = pin.Inertia.FromDynamicParameters(pi)
    for n in other.link_masses:
        other.link_masses[n] *= scales.get(n, default)
    other.payload = robot.payload + payload
    fv, fc = s.get("viscous_scale", 1.0), s.get("coulomb_scale", 1.0)
    other.viscous_friction = robot.viscous_friction * fv
    other.motor_friction = robot.motor_friction * fv
    other.coulomb_friction = robot.coulomb_friction * fc
    model.damping = np.asarray(robot.model.damping, dtype=float) * fv
    model.friction = np.asarray(robot.model.friction, dtype=float) * fc
    return other


def _sample_value(key: str, v: object) -> float:
    """``v`` as a float; scales finite and > 0, ``payload_kg`` finite and >= 0."""
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise InputError(f"sample {key!r}: must be a number, got {v!r}")
    v, scale = float(v), key.startswith("mass_scale") or key.endswith("_scale")
    if (scale or key == "payload_kg") and not (
        math.isfinite(v) and (v > 0 or not scale and v == 0)
    ):
        raise InputError(
            f"sample {key!r}: must be finite and {'> 0' if scale else '>= 0'}, got {v!r}"
        )
    return v


def _own_body(robot: Robot, j: int) -> str:
    """The link a joint moves directly (``base_link`` for the universe), or ``""``."""
    for b in robot.model.frames:
        if b.type == pin.FrameType.BODY and b.parentJoint == j:
            if robot.model.frames[b.parentFrame].type != pin.FrameType.FIXED_JOINT:
                return b.name
    return ""
