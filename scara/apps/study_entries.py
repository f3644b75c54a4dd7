"""The study file's ``[[runs]]`` entries read into :class:`~scara.apps.study_spec.RunSpec`.

Each entry is checked in the order of its keys below, each failure a one-line
:class:`~scara.core.errors.ScenarioError` that names the entry and the key
(``runs[2] (adaptive).gains.kp``): its keys (:data:`RUN_KEYS`), its name (unique, usable as a
file name: :data:`RUN_NAME`), its controller (:func:`scara.control.controller_class`), its
gains (keyword arguments of that class), its joint reference (a CLIK run), payload,
disturbance, plant and sensor options, control rate (a whole number of plant steps) and
sweep.
"""

from __future__ import annotations

import inspect
import re
from pathlib import Path
from typing import Any

from scara.apps.study_file import CLIK_RUNS, MAX_PAYLOAD, kind_of
from scara.apps.study_spec import RunSpec
from scara.core.errors import ScenarioError
from scara.motion.trajectory.scenario import number, one_line, show

MAX_RUNS = 100  # [[runs]] entries (each with its sweep) in one study
RUN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+=-]{0,79}")  # a run's file name, control/<name>.npz
RUN_KEYS = (
    "name",
    "controller",
    "gains",
    "reference",
    "payload",
    "disturbance",
    "plant",
    "sensors",
    "control_rate",
    "sweep",
)


def run_defaults(tables: dict[str, Any], src: Path) -> dict[str, dict[str, Any]]:
    """The study file's top-level ``plant`` and ``sensors`` tables (every run's defaults),
    checked as :func:`_options` does a run's own."""
    out = dict(tables)
    for key, table in tables.items():
        if not isinstance(table, dict):
            raise ScenarioError(f"{src}: {key} must be a table, got {kind_of(table)}")
        kind = "PlantOptions" if key == "plant" else "SensorOptions"
        out[key] = _options(table, f"{src}: {key}", kind)  # the file's own, named so
    return out


def read_runs(
    raw: Any, src: Path, payload: float, reference: str, defaults: dict, dt: float
) -> tuple[RunSpec, ...]:
    """The ``[[runs]]`` entries checked (keys, types, names, controller, gains' keywords)."""
    if not isinstance(raw, list) or not all(isinstance(r, dict) for r in raw):
        raise ScenarioError(
            f"{src}: runs must be a list of tables ([[runs]] entries), got {kind_of(raw)}"
        )
    if not raw:
        raise ScenarioError(f"{src}: runs is empty; a study needs at least one [[runs]] entry")
    if len(raw) > MAX_RUNS:
        raise ScenarioError(f"{src}: {len(raw)} [[runs]] entries, at most {MAX_RUNS} allowed")
    out: list[RunSpec] = []
    for i, entry in enumerate(raw):
        spec = _run(entry, f"{src}: runs[{i}]", src, payload, reference, defaults, dt)
        if any(r.name == spec.name for r in out):
            raise ScenarioError(f"{src}: runs[{i}]: the name {spec.name!r} is used twice")
        out.append(spec)
    return tuple(out)


def add_runs(base: tuple[RunSpec, ...], own: tuple[RunSpec, ...], src: Path):
    """The seed study's runs ``base``, then the file's own (``[study] base = "seed"``); a
    name of the file's that the seed has already is refused."""
    names = {r.name for r in base}
    for i, spec in enumerate(own):
        if spec.name in names:
            raise ScenarioError(
                f"{src}: runs[{i}]: the name {spec.name!r} is a run of the seed study already "
                "(study.base = \"seed\" adds the file's runs to the seed's); choose another name"
            )
    if len(base) + len(own) > MAX_RUNS:
        raise ScenarioError(
            f"{src}: {len(base)} runs of the seed study and {len(own)} of the file, at most "
            f"{MAX_RUNS} allowed"
        )
    return base + own


def _run(
    entry: dict, where: str, src: Path, payload: float, reference: str, defaults: dict, dt: float
) -> RunSpec:
    """One ``[[runs]]`` entry (``where``: ``<file>: runs[2]``), its keys checked in order."""
    name, where = _name(entry, where)
    ctrl = entry["controller"]
    cls = _controller(ctrl, where, src)
    accepted = _keywords(cls)
    gains = _gains(entry.get("gains", {}), where, accepted, ctrl, _switches(cls))
    ref = _reference(entry.get("reference"), where, cls, reference, ctrl)
    load = _payload(entry, where, payload)
    dist = _disturbance(entry, where)
    plant, sensors = _plant_and_sensors(entry, where, defaults)
    substeps = _substeps(entry, where, dt)
    sweep = None
    if "sweep" in entry:
        sweep = _sweep(entry["sweep"], f"{where}.sweep", accepted, ctrl)
    return RunSpec(
        name=name,
        controller=ctrl,
        gains=gains,
        reference=ref,
        payload=float(load),
        disturbance=dist,
        plant=plant,
        sensors=sensors,
        substeps=substeps,
        sweep=sweep,
        search_path=str(src.parent.resolve()),
    )


def _name(entry: dict, where: str) -> tuple[str, str]:
    """The entry's keys known, its name and controller non-empty strings, its name usable as
    a file name: (name, ``where`` with the name, ``runs[2] (adaptive)``)."""
    unknown = sorted(set(entry) - set(RUN_KEYS))
    if unknown:
        raise ScenarioError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(RUN_KEYS)}")
    for key in ("name", "controller"):
        if key not in entry:
            raise ScenarioError(f"{where}: the key {key!r} is missing")
        if not isinstance(entry[key], str) or not entry[key].strip():
            raise ScenarioError(
                f"{where}.{key} must be a non-empty string, got {kind_of(entry[key])}"
            )
    name = entry["name"]
    if not RUN_NAME.fullmatch(name):
        raise ScenarioError(
            f"{where}.name {show(name)} is not usable as a file name: use letters, digits and "
            "_ . + = - (up to 80, starting with a letter or digit)"
        )
    return name, f"{where} ({name})"


def _controller(ctrl: str, where: str, src: Path) -> Any:
    """The controller class a run names (a plug-in's module looked up next to the file too)."""
    from scara.core.errors import InputError
    from scara.motion.control import controller_class

    try:
        return controller_class(ctrl, src.parent)
    except InputError as exc:
        raise ScenarioError(f"{where}.controller: {one_line(str(exc), 400)}") from None


def _gains(
    value: Any, where: str, accepted: list[str] | None, ctrl: str, switches: frozenset = frozenset()
) -> dict[str, Any]:
    """A run's ``gains``: keyword arguments of its controller class, each a gain, or true or
    false for a keyword whose default is (``switches``: the adaptive ``project``)."""
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}.gains must be a table, got {kind_of(value)}")
    gains = dict(value)
    for key, v in gains.items():
        if accepted is not None and key not in accepted:
            raise ScenarioError(
                f"{where}.gains: {key!r} is not a gain of {ctrl!r}; its gains: "
                f"{', '.join(accepted) or 'none'}"
            )
        if key in switches:
            if not isinstance(v, bool):
                raise ScenarioError(f"{where}.gains.{key} must be true or false, got {kind_of(v)}")
            continue
        gains[key] = _gain(v, f"{where}.gains.{key}")
    return gains


def _switches(cls: type) -> frozenset:
    """The keyword arguments of ``cls`` whose defaults are booleans (on/off options)."""
    try:
        params = inspect.signature(cls.__init__).parameters.values()
    except (TypeError, ValueError):  # pragma: no cover - a C-implemented __init__
        return frozenset()
    return frozenset(p.name for p in params if isinstance(p.default, bool))


def _reference(ref: Any, where: str, cls: Any, default: str, ctrl: str) -> str | None:
    """A joint-space controller's reference, a CLIK run (default ``control.reference``);
    None for a controller that tracks the path itself (which takes no ``reference``)."""
    if cls.reference_kind == "joint":
        ref = default if ref is None else ref
        if not isinstance(ref, str) or ref not in CLIK_RUNS:
            raise ScenarioError(
                f"{where}.reference must be one of {', '.join(CLIK_RUNS)}, got {kind_of(ref)}"
            )
        return ref
    if ref is not None:
        raise ScenarioError(
            f"{where}.reference: the {ctrl!r} controller tracks the path itself, "
            "not a CLIK result; remove the key"
        )
    return None


def _payload(entry: dict, where: str, payload: float) -> float:
    """A run's plant payload [kg] (default ``study.payload``), at most :data:`MAX_PAYLOAD`."""
    if "payload" not in entry:
        return payload
    load = number(entry["payload"], f"{where}.payload", nonnegative=True)
    if load > MAX_PAYLOAD:
        raise ScenarioError(f"{where}.payload = {load:g} kg is above {MAX_PAYLOAD:g} kg")
    return load


def _disturbance(entry: dict, where: str) -> tuple[float, ...] | None:
    """A run's constant joint torque on the plant, one number per joint (None: none)."""
    if "disturbance" not in entry:
        return None
    d = entry["disturbance"]
    if not isinstance(d, list) or not d:
        raise ScenarioError(
            f"{where}.disturbance must be a list of numbers (one per joint), got {kind_of(d)}"
        )
    dist = tuple(number(v, f"{where}.disturbance[{j}]") for j, v in enumerate(d))
    from scara.core.validate import TORQUE_MAX

    for j, v in enumerate(dist):
        if abs(v) > TORQUE_MAX:
            raise ScenarioError(
                f"{where}.disturbance[{j}] = {v:g} is beyond +-{TORQUE_MAX:g} (N m or N): no "
                "arm's actuator comes near it"
            )
    return dist


def _plant_and_sensors(entry: dict, where: str, defaults: dict) -> tuple[dict, dict]:
    """A run's plant and sensor options: its own ``plant``/``sensors`` over the file's."""
    for key in ("plant", "sensors"):
        if not isinstance(entry.get(key, {}), dict):
            raise ScenarioError(f"{where}.{key} must be a table, got {kind_of(entry[key])}")
    plant = _options(
        {**defaults["plant"], **entry.get("plant", {})}, f"{where}.plant", "PlantOptions"
    )
    sensors = _options(
        {**defaults["sensors"], **entry.get("sensors", {})}, f"{where}.sensors", "SensorOptions"
    )
    return plant, sensors


def _substeps(entry: dict, where: str, dt: float) -> int:
    """Plant steps (of ``study.dt``) per control period: 1, or the run's ``control_rate``'s."""
    if "control_rate" not in entry:
        return 1
    rate = number(entry["control_rate"], f"{where}.control_rate", positive=True)
    from scara.motion.simulation import MAX_SUBSTEPS

    ratio = 1.0 / (rate * dt)
    if not ratio <= MAX_SUBSTEPS:  # NaN-safe; no round() of inf
        raise ScenarioError(
            f"{where}.control_rate = {rate:g} Hz: the control period would be {ratio:.3g} "
            f"plant steps (study.dt = {dt:g} s), at most {MAX_SUBSTEPS} allowed: "
            f"control_rate >= {1.0 / (MAX_SUBSTEPS * dt):g} Hz"
        )
    substeps = int(round(ratio))
    if substeps < 1 or abs(ratio - substeps) > 1e-9 * ratio:
        raise ScenarioError(
            f"{where}.control_rate = {rate:g} Hz: the control period must be a whole number "
            f"of plant steps (study.dt = {dt:g} s), e.g. {1 / dt:g}, {0.5 / dt:g} or "
            f"{0.25 / dt:g} Hz"
        )
    return substeps


def _options(value: Any, where: str, kind: str) -> dict[str, Any]:
    """A ``plant`` or ``sensors`` table: fields of scara.plant.PlantOptions or
    scara.sensors.SensorOptions, each a boolean, a whole number, a number or a list of
    numbers as its default is."""
    import dataclasses

    from scara.motion.plant import PlantOptions
    from scara.motion.sensors import SensorOptions

    cls = {"PlantOptions": PlantOptions, "SensorOptions": SensorOptions}[kind]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    out: dict[str, Any] = {}
    for key, v in value.items():
        if key not in fields:
            raise ScenarioError(f"{where}: unknown key {key!r}; allowed: {', '.join(fields)}")
        default = fields[key].default
        if isinstance(default, bool):
            if not isinstance(v, bool):
                raise ScenarioError(f"{where}.{key} must be true or false, got {kind_of(v)}")
            out[key] = v
        elif key in ("counts", "seed", "delay"):
            if isinstance(v, bool) or not isinstance(v, int):
                raise ScenarioError(f"{where}.{key} must be a whole number, got {kind_of(v)}")
            out[key] = v
        elif isinstance(v, list):
            out[key] = tuple(_gain(v, f"{where}.{key}"))
        else:
            out[key] = _gain(v, f"{where}.{key}")
    from scara.core.errors import InputError

    try:
        cls(**out)  # the options' own checks (ranges), named here
    except InputError as exc:
        raise ScenarioError(f"{where}: {one_line(str(exc), 400)}") from None
    return out


def _keywords(cls: type) -> list[str] | None:
    """The keyword arguments of ``cls(model, ...)``: its gains (None: it takes ``**kwargs``)."""
    try:
        params = list(inspect.signature(cls.__init__).parameters.values())[2:]  # self, model
    except (TypeError, ValueError):  # pragma: no cover - a C-implemented __init__
        return None
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return None
    return [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]


def _gain(value: Any, where: str) -> float | list[float]:
    """A gain: a finite number, or a non-empty list of them (one per joint or axis)."""
    if isinstance(value, list):
        if not value:
            raise ScenarioError(f"{where} must be a number or a non-empty list of numbers")
        if len(value) > 1000:
            raise ScenarioError(f"{where} has {len(value)} entries, at most 1000 allowed")
        return [number(v, f"{where}[{j}]") for j, v in enumerate(value)]
    return number(value, where)


def _sweep(value: Any, where: str, accepted: list[str] | None, ctrl: str) -> tuple:
    if not isinstance(value, dict) or len(value) != 1:
        raise ScenarioError(
            f"{where} must be a table with one gain and its values, e.g. {{ p = [1, 5, 20] }}, "
            f"got {kind_of(value)}"
        )
    ((key, values),) = value.items()
    if accepted is not None and key not in accepted:
        raise ScenarioError(f"{where}: {key!r} is not a gain of {ctrl!r}")
    if not isinstance(values, list) or not values:
        raise ScenarioError(
            f"{where}.{key} must be a non-empty list of numbers, got {kind_of(values)}"
        )
    if len(values) > 100:
        raise ScenarioError(f"{where}.{key} has {len(values)} values, at most 100 allowed")
    nums = [number(v, f"{where}.{key}[{j}]") for j, v in enumerate(values)]
    labels = [f"{v:g}" for v in nums]
    dup = sorted({v for v in labels if labels.count(v) > 1})
    if dup:
        raise ScenarioError(f"{where}.{key} repeats the value(s) {dup}")
    return (key, tuple(nums))
