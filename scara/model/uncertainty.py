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
from pathlib import Path

import numpy as np
import pinocchio as pin

from scara.core.errors import InputError, ScenarioError
from scara.core.validate import as_int, as_scalar
from scara.model.robot import Robot, as_robot, payload_inertia
from scara.model.urdf_check import MAX_JOINTS, MAX_MAGNITUDE

_KEYS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "truncnormal": ("mean", "std", "low", "high"),
}
_SIGN = {"any": "", "nonneg": " >= 0", "pos": " > 0"}

PAYLOAD_MAX = MAX_MAGNITUDE
"""[kg] largest payload: the bound of :func:`scara.load_robot`'s payload
(:data:`scara.urdf_check.MAX_MAGNITUDE`), for a sample's payload and for it together with
the payload the robot already carries."""
SCALE_MAX = 1e3
"""[-] largest mass or friction scale: a parameter a thousand times its nominal value is not an
uncertainty of the arm but another arm (and far beyond, every run only diverges)."""
Q0_OFFSET_MAX = 1e3
"""[rad or m] largest initial-position offset: no joint starts 160 turns or a kilometre away
from its reference."""
NORMAL_REACH = 6.0
"""[std] a normal's draws are taken to reach mean +- this many std, which must stay within the
parameter's bound."""
TRUNC_FAR = 1e9
"""[std] how far a truncnormal's [low, high] may lie from its mean (beyond, every draw sits at
one bound, and far beyond SciPy's sampler returns infinities)."""


def _brief(x: object) -> str:
    text = " ".join(repr(x).split())
    return f"{text[:60]}{'...' if len(text) > 60 else ''}"


def _number(x: object, where: str) -> float:
    """``x`` as a finite float (a Python or NumPy number, not a bool)."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise ScenarioError(f"{where}: must be a finite number, got {_brief(x)}")
    try:
        v = float(x)
    except (OverflowError, TypeError, ValueError):  # an integer beyond the float range
        v = math.inf
    if not math.isfinite(v):
        raise ScenarioError(f"{where}: must be a finite number, got {_brief(x)}")
    return v


def _check_name(where: object) -> str:
    if not isinstance(where, str):
        raise InputError(f"where must be a key name (a str), got {_brief(where)}")
    return where


def _range(sign: str, bound: float) -> str:
    return f"within +-{bound:g}" if sign == "any" else f"at most {bound:g}"


@dataclass(frozen=True)
class Dist:
    """A scalar distribution: ``"fixed"`` (``value``), ``"uniform"`` (``low``, ``high``),
    ``"normal"`` (``mean``, ``std``) or ``"truncnormal"`` (a normal cut to [low, high])."""

    kind: str
    params: tuple[tuple[str, float], ...]

    @classmethod
    def parse(
        cls,
        spec: object,
        where: str,
        sign: str = "any",
        bound: float = MAX_MAGNITUDE,
        unit: str = "",
    ) -> Dist:
        """``spec`` (a number or ``{dist = ..., ...}``) checked; ``sign`` is ``"any"``,
        ``"nonneg"`` or ``"pos"``: the values it must be able to take; ``bound`` the largest
        magnitude of its values (a fixed value, low, high, mean, std, and mean +- 6 std of a
        normal), in ``unit`` (for the messages).

        Raises:
            ScenarioError: ``spec`` is wrong; the message names ``where`` (and the key).
            InputError: ``where``, ``sign`` or ``bound`` is not one this function takes.
        """
        _check_name(where)
        if not isinstance(sign, str) or sign not in _SIGN:
            allowed = ", ".join(map(repr, _SIGN))
            raise InputError(f"sign must be one of {allowed}, got {_brief(sign)}")
        if (
            isinstance(bound, bool)
            or not isinstance(bound, numbers.Real)
            or not 0 < bound < math.inf
        ):
            raise InputError(f"bound must be a finite number > 0, got {_brief(bound)}")
        bound = float(bound)
        need, u = _SIGN[sign], f" {unit}" if unit else ""
        if not isinstance(spec, Mapping):
            v = _number(spec, where)
            if (sign == "pos" and v <= 0.0) or (sign == "nonneg" and v < 0.0):
                raise ScenarioError(f"{where}: must be{need}, got {v!r}")
            if abs(v) > bound:
                raise ScenarioError(f"{where}: must be {_range(sign, bound)}{u}, got {v!r}")
            return cls("fixed", (("value", v),))
        kind = spec.get("dist")
        if not isinstance(kind, str) or kind not in _KEYS:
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
        for k, v in p.items():
            if abs(v) > bound:
                what = _range("pos" if k == "std" else "any" if k == "mean" else sign, bound)
                raise ScenarioError(f"{where}.{k}: must be {what}{u}, got {v!r}")
        if kind == "truncnormal" and (p["std"] == 0.0 or p["low"] == p["high"]):
            raise ScenarioError(f"{where}: a truncnormal needs std > 0 and low < high")
        if kind == "normal" and abs(p["mean"]) + NORMAL_REACH * p["std"] > bound:
            reach = abs(p["mean"]) + NORMAL_REACH * p["std"]
            raise ScenarioError(
                f"{where}: a normal of mean {p['mean']!r} and std {p['std']!r} reaches "
                f"{reach:g}{u} (|mean| + {NORMAL_REACH:g} std), beyond {bound:g}{u}; use a "
                "smaller std or a truncnormal"
            )
        if kind == "truncnormal":
            a, b = ((p[k] - p["mean"]) / p["std"] for k in ("low", "high"))
            far = a if a > 0.0 else -b if b < 0.0 else 0.0
            if not (math.isfinite(a) and math.isfinite(b) and a < b) or far > TRUNC_FAR:
                raise ScenarioError(
                    f"{where}: [low, high] = [{p['low']!r}, {p['high']!r}] is too narrow for "
                    f"the std {p['std']!r}, or lies more than {TRUNC_FAR:g} std from the mean "
                    f"{p['mean']!r}; widen it or use a fixed value"
                )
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
        from scipy.stats import truncnorm  # here: scipy.stats takes 0.7 s to import

        a, b = ((p[k] - p["mean"]) / p["std"] for k in ("low", "high"))
        v = truncnorm.rvs(a, b, loc=p["mean"], scale=p["std"], random_state=rng)
        return float(np.clip(v, p["low"], p["high"]))  # rounding at the bounds

    @property
    def highest(self) -> float:
        """The largest value it gives: a fixed one, ``high``, or a normal's mean + 6 std."""
        p = dict(self.params)
        if self.kind == "fixed":
            return p["value"]
        if self.kind == "normal":
            return p["mean"] + NORMAL_REACH * p["std"]
        return p["high"]


_FIELDS = {  # scenario key -> (sign, sample name, bound, unit)
    "payload": ("nonneg", "payload_kg", PAYLOAD_MAX, "kg"),
    "viscous_scale": ("pos", "viscous_scale", SCALE_MAX, ""),
    "coulomb_scale": ("pos", "coulomb_scale", SCALE_MAX, ""),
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
        """Parse a scenario table; :class:`ScenarioError` naming the key if it is wrong.

        Scales are at most :data:`SCALE_MAX`, the payload at most :data:`PAYLOAD_MAX` kg and
        the initial offsets within +-:data:`Q0_OFFSET_MAX` (rad or m); the link names of a
        per-link ``mass_scale`` are checked against an arm by :meth:`check_robot`.
        ``n_joints`` must be an integer in [1, 256] and ``where`` a str (else
        :class:`InputError`).
        """
        _check_name(where)
        n_joints = as_int(n_joints, "n_joints", minimum=1)
        if n_joints > MAX_JOINTS:
            raise InputError(f"n_joints must be at most {MAX_JOINTS}, got {n_joints}")
        if not isinstance(table, Mapping):
            raise ScenarioError(f"{where}: must be a table, got {_brief(table)}")
        allowed = ("mass_scale", *_FIELDS, "q0_offset", "noise_seed")
        for k in table:
            if k not in allowed:
                raise ScenarioError(f"{where}: unknown key {k!r}; allowed: {', '.join(allowed)}")
        kw: dict[str, object] = {
            k: Dist.parse(table[k], f"{where}.{k}", sign, bound, unit)
            for k, (sign, _, bound, unit) in _FIELDS.items()
            if k in table
        }
        ms = table.get("mass_scale")
        if isinstance(ms, Mapping) and "dist" not in ms:
            if not ms:
                raise ScenarioError(f"{where}.mass_scale: a per-link table needs a link")
            kw["mass_scale"] = tuple(
                (str(n), Dist.parse(d, f"{where}.mass_scale.{n}", "pos", SCALE_MAX))
                for n, d in ms.items()
            )
        elif ms is not None:
            kw["mass_scale"] = Dist.parse(ms, f"{where}.mass_scale", "pos", SCALE_MAX)
        if "q0_offset" in table:
            kw["q0_offset"] = Dist.parse(
                table["q0_offset"], f"{where}.q0_offset", "any", Q0_OFFSET_MAX, "rad or m"
            )
        seed = table.get("noise_seed", False)
        if not isinstance(seed, bool):
            raise ScenarioError(f"{where}.noise_seed: must be true or false, got {seed!r}")
        return cls(**kw, noise_seed=seed, n_joints=n_joints)  # type: ignore[arg-type]

    def check_robot(
        self, robot: Robot, carried: float | None = None, where: str = "uncertainty"
    ) -> None:
        """Refuse what every sample would fail on with ``robot``: a per-link ``mass_scale``
        naming a link it does not have, a payload that with the one it carries (``carried``
        [kg], default ``robot.payload``) exceeds :data:`PAYLOAD_MAX`.

        Raises:
            ScenarioError: naming the key (``where.mass_scale.<link>``, ``where.payload``).
        """
        as_robot(robot)
        _check_name(where)
        if isinstance(self.mass_scale, tuple):
            known = link_names(robot)
            for name, _ in self.mass_scale:
                if name not in known:
                    raise ScenarioError(
                        f"{where}.mass_scale.{name}: no link {name!r} in the arm "
                        f"({Path(robot.urdf_path).name}); links: {', '.join(known)}"
                    )
        carried = robot.payload if carried is None else as_scalar(carried, "carried", unit="kg")
        if self.payload is not None and self.payload.highest + carried > PAYLOAD_MAX:
            raise ScenarioError(
                f"{where}.payload: up to {self.payload.highest:g} kg on top of a payload of "
                f"{carried:g} kg the arm carries already is beyond {PAYLOAD_MAX:g} kg"
            )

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
        for key, (_, name, _, _) in _FIELDS.items():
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


def link_names(robot: Robot) -> list[str]:
    """The links a per-link mass scale may name (``mass_scale_<link>``): each link with an
    inertial, whether merged into its joint's body or the body a joint moves."""
    parts = _link_parts(robot)
    owns = {_own_body(robot, j) for j in range(robot.model.njoints)} - {""}
    ordered = [n for n in robot.link_masses if n in parts or n in owns]
    return ordered + sorted((set(parts) | owns) - set(ordered))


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
    Coulomb friction (``coulomb_friction``, ``model.friction``). The other keys
    :meth:`Uncertainty.draw` gives (``q0_offset_k``, ``noise_seed``) are for the run's set-up
    and ignored here, any other name is refused; absent keys leave a value as is.

    Scales must be in (0, :data:`SCALE_MAX`], ``payload_kg`` in [0, :data:`PAYLOAD_MAX`]
    (the robot's payload and it together too), ``q0_offset_k`` within
    +-:data:`Q0_OFFSET_MAX`.

    Raises:
        InputError: ``sample`` is not a mapping of these names to numbers, a value is not
            finite or out of its range, or a link name is unknown.
    """
    as_robot(robot)
    if not isinstance(sample, Mapping):
        raise InputError(
            "sample must be a mapping of parameter names to numbers (as Uncertainty.draw "
            f"gives), got {type(sample).__name__} {_brief(sample)}"
        )
    s = {_sample_key(k): _sample_value(k, v) for k, v in sample.items()}
    other = robot.copy()
    model = other.model
    payload = s.get("payload_kg", 0.0)
    if robot.payload + payload > PAYLOAD_MAX:
        raise InputError(
            f"sample 'payload_kg' = {payload:g} kg with the robot's payload of "
            f"{robot.payload:g} kg is beyond {PAYLOAD_MAX:g} kg"
        )
    unit = _unit_payload(robot) if robot.payload > 0.0 or payload > 0.0 else None
    parts = _link_parts(robot)
    owns = [_own_body(robot, j) for j in range(model.njoints)]
    scales = {n[len("mass_scale_") :]: v for n, v in s.items() if n.startswith("mass_scale_")}
    known = link_names(robot)
    for n in scales:
        if n not in known:
            raise InputError(f"sample 'mass_scale_{n}': no link {n!r}; links: {', '.join(known)}")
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
    if robot.static_friction is not None:
        other.static_friction = robot.static_friction * fc
    model.damping = np.asarray(robot.model.damping, dtype=float) * fv
    model.friction = np.asarray(robot.model.friction, dtype=float) * fc
    return other


_SAMPLE_KEYS = ("mass_scale", "payload_kg", "viscous_scale", "coulomb_scale", "noise_seed")


def _sample_key(key: object) -> str:
    """``key`` if it is a name :meth:`Uncertainty.draw` gives."""
    if isinstance(key, str) and (
        key in _SAMPLE_KEYS
        or key.startswith("mass_scale_")
        or (key.startswith("q0_offset_") and key[len("q0_offset_") :].isdigit())
    ):
        return key
    raise InputError(
        f"sample key {_brief(key)} is not a sampled parameter; keys: {', '.join(_SAMPLE_KEYS)}, "
        "mass_scale_<link>, q0_offset_<joint>"
    )


def _sample_value(key: str, v: object) -> float:
    """``v`` as a finite float; scales in (0, SCALE_MAX], ``payload_kg`` in [0, PAYLOAD_MAX],
    ``q0_offset_k`` within +-Q0_OFFSET_MAX."""
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise InputError(f"sample {key!r}: must be a number, got {_brief(v)}")
    given = v
    try:
        v = float(v)
    except (OverflowError, TypeError, ValueError):  # an integer beyond the float range
        v = math.inf
    shown = repr(v) if math.isfinite(v) or isinstance(given, float) else _brief(given)
    scale = key.startswith("mass_scale") or key.endswith("_scale")
    if (scale or key == "payload_kg") and not (
        math.isfinite(v) and (v > 0 or not scale and v == 0)
    ):
        raise InputError(
            f"sample {key!r}: must be finite and {'> 0' if scale else '>= 0'}, got {shown}"
        )
    if not math.isfinite(v):
        raise InputError(f"sample {key!r}: must be a finite number, got {shown}")
    if scale and v > SCALE_MAX:
        raise InputError(f"sample {key!r}: must be at most {SCALE_MAX:g}, got {v!r}")
    if key == "payload_kg" and v > PAYLOAD_MAX:
        raise InputError(f"sample {key!r}: must be at most {PAYLOAD_MAX:g} kg, got {v!r}")
    if key.startswith("q0_offset_") and abs(v) > Q0_OFFSET_MAX:
        raise InputError(
            f"sample {key!r}: must be within +-{Q0_OFFSET_MAX:g} (rad or m), got {v!r}"
        )
    return v


def _own_body(robot: Robot, j: int) -> str:
    """The link a joint moves directly (``base_link`` for the universe), or ``""``."""
    for b in robot.model.frames:
        if b.type == pin.FrameType.BODY and b.parentJoint == j:
            if robot.model.frames[b.parentFrame].type != pin.FrameType.FIXED_JOINT:
                return b.name
    return ""
