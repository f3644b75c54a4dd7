"""The study scenario (TOML): which arm, which path, which gains, which runs.

A study file has an optional ``urdf`` (the arm, relative to the file; default the reference
SCARA), the tables ``[study]``, ``[kinematics]``, ``[clik.<scheme>]`` and ``[control]`` of
``scenarios/seed_study.toml``, and its runs as a list of tables::

    [[runs]]
    name = "robust_eps_0.005"                 # the run file control/<name>.npz
    controller = "robust"                     # scara.control.CONTROLLERS, or "module:Class"
    gains = { kp = 50, kd = 150, rho = 10, eps = 0.005 }   # the class's keyword arguments
    reference = "second_order"                # optional: the CLIK scheme of q_d (joint space)
    payload = 3.0                             # optional [kg]: the plant's; default study.payload
    disturbance = [0, 0, -5, 0]               # optional: constant joint torque on the plant
    plant = { hard_stops = true }             # optional: scara.plant.PlantOptions' fields
    sensors = { counts = 4096, delay = 1 }    # optional: scara.sensors.SensorOptions' fields
    control_rate = 250.0                      # optional [Hz]: 1 / study.dt by default
    sweep = { p = [1, 5, 20] }                # optional: the same run for each value of a gain

Top-level ``[plant]`` and ``[sensors]`` tables give every run's defaults (a run's own
``plant``/``sensors`` keys override them). Any table or key left out takes the seed study's
value; ``runs``, when given, replaces the seed's runs. A trajectory scenario (a file with
``waypoints``) is accepted too: it is run with the seed study's settings.

Everything is checked before any work, each failure a one-line :class:`ScenarioError` that
names the key (``runs[2].gains.kp``):

* the schema is the seed study itself: a key the seed does not have is refused with the
  allowed keys; a value must have the type of the seed's value (a table, a number, a
  non-empty list of numbers, a string; a boolean is never a number);
* numbers must be finite and in their range (:data:`POSITIVE`, :data:`NONNEGATIVE`);
* a run's name must be unique and usable as a file name, its controller known
  (:func:`scara.control.controller_class`), its gains keyword arguments of that class;
* ``study.dt`` must give at least three samples and be no finer than :data:`MIN_DT`;
  payloads are at most :data:`MAX_PAYLOAD`;
* the path scenario (``study.path``) is read, built and checked on the controllers' model
  (workspace, joint limits, joint velocity limits: :func:`check_path_feasible`);
* the CLIK gains against their discrete stability bounds at ``study.dt`` (also
  ``clik.transpose.K``, whose bound needs the arm's link lengths) and every run's controller
  built with its gains and prepared (:func:`check_gains`);
* the arrays the study will hold (see :func:`memory_estimate`) must fit in the memory
  limit of :func:`scara.validate.memory_limit`, else a :class:`~scara.errors.ResourceError`
  gives the estimate and the limit.
"""

from __future__ import annotations

import copy
import inspect
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from scara import data as shipped_data
from scara.core.errors import ScaraError, ScenarioError
from scara.core.validate import check_memory
from scara.motion.clik import SCHEMES as CLIK_SCHEMES
from scara.motion.trajectory.scenario import number, one_line, read_toml, show
from scara.views.labels import GAIN_SYMBOLS, run_labels  # noqa: F401 (as before)

SEED_STUDY = shipped_data.path(shipped_data.SEED_STUDY)  # in the package: scara/data/scenarios
SCHEMES = tuple(CLIK_SCHEMES)  # the registry's names, in the study's order
MIN_DT = 1e-6  # [s] a control or CLIK step finer than 1 us is a typing error, not a study
MAX_PAYLOAD = 1000.0  # [kg] beyond any SCARA: a larger payload is a typing error
MAX_RUNS = 100  # [[runs]] entries (each with its sweep) in one study
RUN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+=-]{0,79}")  # a run's file name, control/<name>.npz
POSITIVE = {
    "study.dt",
    "clik.inverse.K",
    "clik.transpose.K",
    "clik.pseudoinverse.K",
    "clik.second_order.KP",
    "clik.second_order.KD",
}
NONNEGATIVE = {
    "study.payload",
    "clik.pseudoinverse.k0",
    "clik.pseudoinverse.k_range",
    "clik.pseudoinverse_joint_range.k0",
    "clik.pseudoinverse_joint_range.k_range",
}
POSITIVE |= {"clik.pseudoinverse_joint_range.K"}
CLIK_RUNS = SCHEMES + ("pseudoinverse_joint_range",)  # every [clik.<name>] of the seed
CHOICES = {"control.reference": CLIK_RUNS}
#: CLIK runs of the study besides one per scheme: name -> its scheme (``[clik.<name>]``)
CLIK_VARIANTS = {"pseudoinverse_joint_range": "pseudoinverse"}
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

# Floats (8 bytes) per time sample that the study holds at its peak, counted from the code:
TRAJECTORY_SAMPLES = 13  # study._run: t and x, xdot, xddot of the whole path, kept throughout
CLIK_RESULT = 23  # t; q, dq, ddq, x, x_ref (N, 4); manipulability, manipulability_reduced
CLIK_WORKING = 44  # in clik.solve: J_A (N, 4, 4), [x, xdot, xddot] (N, 12), the manipulability
# determinants' temporaries (N, 3, 3) and the time grid
SIM_RESULT = 29  # t; q, dq, ddq, tau, x, x_ref, q_ref (N, 4)
SIM_WORKING = 70  # in simulate: placements H (N, 4, 4), the controller's references on the
# grid (q_d, dq_d, ddq_d, x_d, and its packed copy R), reference_arrays' list of per-step
# tuples (about 10 floats' worth of Python objects per step), the poses' temporaries
# (a controller's per-step logs: Controller.log_columns, e.g. the adaptive law's 48 estimates)


@dataclass(frozen=True)
class RunSpec:
    """One run of the study (a ``[[runs]]`` entry), as a small picklable description.

    Attributes:
        name: the run's name (its file ``control/<name>.npz``).
        controller: a key of :data:`scara.control.CONTROLLERS` or ``"module:Class"``.
        gains: keyword arguments of the controller class.
        reference: the CLIK scheme whose result is the joint reference (joint-space
            controllers), None for a controller that tracks the path itself.
        payload: [kg] the plant's payload.
        disturbance: constant external joint torque on the plant [N m, N], or None.
        plant: keyword arguments of :class:`scara.plant.PlantOptions` (saturation, hard
            stops, ...); empty for the defaults (saturation on, no hard stops).
        sensors: keyword arguments of :class:`scara.sensors.SensorOptions`; empty: the
            controller reads the true state.
        substeps: plant steps (of ``study.dt``) per control period (``control_rate``).
        sweep: (gain, values): the same run once per value of that gain (the study's
            figure and table of its effect), or None.
        search_path: the study file's folder, where a plug-in's module is looked up too.
    """

    name: str
    controller: str
    gains: dict[str, Any] = field(default_factory=dict)
    reference: str | None = None
    payload: float = 0.0
    disturbance: tuple[float, ...] | None = None
    plant: dict[str, Any] = field(default_factory=dict)
    sensors: dict[str, Any] = field(default_factory=dict)
    substeps: int = 1
    sweep: tuple[str, tuple[float, ...]] | None = None
    search_path: str | None = None

    def sensor_options(self):
        """What the controller measures (:class:`scara.sensors.SensorOptions`) in this run."""
        from scara.motion.sensors import SensorOptions

        return SensorOptions(**self.sensors)

    def plant_options(self):
        """The plant's limits (:class:`scara.plant.PlantOptions`) of this run."""
        from scara.motion.plant import PlantOptions

        return PlantOptions(**self.plant)

    def controller_class(self) -> type:
        """The controller class (:func:`scara.control.controller_class`)."""
        from scara.motion.control import controller_class

        return controller_class(self.controller, self.search_path)

    def sweep_runs(self) -> dict[str, RunSpec]:
        """The sweep's runs, ``"<gain> = <value>"`` -> RunSpec (empty without a sweep); a
        value equal to the run's own gain is the run itself and not repeated here. Each is
        named after the run it sweeps (``"robust_eps_0.005: p = 1"``), so two runs' sweeps of
        one gain never share a run."""
        if self.sweep is None:
            return {}
        key, values = self.sweep
        own = self.gains.get(key)
        return {
            f"{key} = {v:g}": replace(
                self, name=f"{self.name}: {key} = {v:g}", gains={**self.gains, key: v}, sweep=None
            )
            for v in values
            if not (isinstance(own, float | int) and float(own) == float(v))
        }

    @property
    def sweep_id(self) -> str | None:
        """``"<run>_<gain>_sweep"``: the sweep's entry in summary.json and its figure's file
        name (``<sweep_id>.png``); None without a sweep."""
        return None if self.sweep is None else f"{self.name}_{self.sweep[0]}_sweep"


@dataclass(frozen=True)
class StudyConfig:
    name: str
    path_file: Path
    dt: float
    payload: float
    ellipsoid_th2_deg: list[float]
    clik: dict[str, dict[str, Any]]
    reference_scheme: str
    runs: tuple[RunSpec, ...]
    source: Path
    urdf: Path | None = None  # None: the reference SCARA shipped with the package
    duration: float = 0.0  # [s] of the path
    n_samples: int = 0  # time samples of every run: round(duration / dt) + 1
    nv: int = 4  # joints of the arm

    def control_runs(self, sweep: bool = True) -> dict[str, str]:
        """Controller runs of the study, name -> controller (with ``sweep`` the sweeps')."""
        out = {r.name: r.controller for r in self.runs}
        if sweep:
            for r in self.runs:
                out.update({v.name: v.controller for v in r.sweep_runs().values()})
        return out

    def groups(self) -> dict[str, list[str]]:
        """The study's runs by controller, in the order of the file: controller -> names."""
        out: dict[str, list[str]] = {}
        for spec in self.runs:
            out.setdefault(spec.controller, []).append(spec.name)
        return out

    def all_runs(self, sweep: bool = True) -> list[RunSpec]:
        """Every RunSpec of the study, the sweeps' after the runs (with ``sweep``)."""
        out = list(self.runs)
        if sweep:
            out += [v for r in self.runs for v in r.sweep_runs().values()]
        return out


def memory_estimate(cfg: StudyConfig, jobs: int = 1, sweep: bool = True) -> float:
    """Bytes the study's arrays need at their peak, for ``cfg.n_samples`` time samples.

    The study keeps the sampled path, the four CLIK results and every controller result
    until the end; each of the ``jobs`` processes working at the same time holds one run's
    working arrays and (in the control stage) its own copy of the joint reference. The
    count is of float64 arrays only (see the constants above, and each controller's
    :meth:`~scara.control.Controller.log_columns`); fixed-size overheads (the interpreter,
    Numba, figures) are not included.
    """
    runs = cfg.all_runs(sweep)
    logs = [r.controller_class().log_columns(cfg.nv) for r in runs]
    held = TRAJECTORY_SAMPLES + len(cfg.clik) * CLIK_RESULT
    held += sum(SIM_RESULT + n for n in logs)
    busy = max(1, min(int(jobs), len(runs)))
    working = busy * max(CLIK_WORKING, SIM_WORKING + CLIK_RESULT + max(logs, default=0))
    return 8.0 * float(cfg.n_samples) * (held + working)


def load_study(
    path: str | Path | None = None,
    jobs: int | None = None,
    model: Any = None,
    urdf: str | Path | None = None,
) -> StudyConfig:
    """Read a study (or trajectory) scenario; missing settings take the seed study's.

    Every value is checked here, before any work (see the module docstring); ``jobs`` (the
    worker processes) enters the memory estimate. ``urdf`` (relative to the current folder)
    overrides the file's ``urdf``; the controllers are built on ``model`` (default: the
    study's arm, as the study uses it) and their gains checked at ``study.dt``
    (:func:`check_gains`).

    Raises:
        ScenarioError: a bad file, key, type or value; the message names the key.
        UrdfError, MotorDataError: the URDF cannot be loaded.
        ResourceError: the study's arrays would not fit in memory.
    """
    seed = read_toml(SEED_STUDY, "scenario")
    seed.pop("urdf", None)  # the seed's own arm is the default one
    seed_runs = seed.pop("runs")
    if path is None:
        src = SEED_STUDY
    else:
        from scara.core.io import check_path_argument

        try:
            src = check_path_argument(path, "the study scenario path")
        except ScaraError as exc:
            raise ScenarioError(str(exc)) from None
    data = read_toml(src, "scenario")
    bare = "waypoints" in data
    if bare:  # a bare trajectory scenario
        merged, raw_runs, file_urdf = copy.deepcopy(seed), seed_runs, None
        defaults = {"plant": {}, "sensors": {}}
        path_file = src
        runs_src = SEED_STUDY
    else:
        data = dict(data)
        file_urdf = data.pop("urdf", None)
        raw_runs = data.pop("runs", None)
        defaults = {key: data.pop(key, {}) for key in ("plant", "sensors")}
        merged = _checked(data, seed, "", src)
        own_path = isinstance(data.get("study"), dict) and "path" in data["study"]
        base = src.parent if own_path else SEED_STUDY.parent  # the seed's path by default
        _no_nul(merged["study"]["path"], "study.path", src)
        path_file = (base / merged["study"]["path"]).resolve()
        runs_src = src if raw_runs is not None else SEED_STUDY
        raw_runs = seed_runs if raw_runs is None else raw_runs
    st = merged["study"]
    if float(st["payload"]) > MAX_PAYLOAD:
        raise ScenarioError(
            f"{src}: study.payload = {st['payload']:g} kg is above the {MAX_PAYLOAD:g} kg allowed"
        )
    if float(st["dt"]) < MIN_DT:
        raise ScenarioError(f"{src}: study.dt = {st['dt']:g} s is below the {MIN_DT:g} s allowed")
    urdf_path = _urdf_path(urdf, file_urdf, src)
    for key, table in defaults.items():
        if not isinstance(table, dict):
            raise ScenarioError(f"{src}: {key} must be a table, got {_kind(table)}")
        kind = "PlantOptions" if key == "plant" else "SensorOptions"
        defaults[key] = _options(table, f"{src}: {key}", kind)  # the file's own, named so
    runs = _runs(raw_runs, runs_src, float(st["payload"]), merged["control"]["reference"],
                 defaults, float(st["dt"]))  # fmt: skip
    duration = _path_duration(path_file, src, bare)
    dt = float(st["dt"])
    steps = duration / dt
    if not steps >= 1.5:  # round(steps) + 1 samples; NaN-safe, no round() of inf
        raise ScenarioError(
            f"{src}: study.dt = {dt:g} s is too long for the path ({duration:g} s: "
            f"{int(round(steps)) + 1} samples); the runs need at least three samples "
            "(their metrics split each run in thirds)"
        )
    for i, th2 in enumerate(merged["kinematics"]["ellipsoid_th2_deg"]):
        if abs(math.sin(math.radians(float(th2)))) < 1e-6:  # the force ellipse is unbounded
            raise ScenarioError(
                f"{src}: kinematics.ellipsoid_th2_deg[{i}] = {th2:g} deg is a singular posture "
                "(th2 = 0 or 180 deg: the force ellipse is unbounded); choose one strictly between"
            )
    if model is None:
        from scara.model.robot import load_robot

        model = load_robot(urdf_path)
    _check_ellipsoid_postures(merged["kinematics"]["ellipsoid_th2_deg"], model, src)
    for spec in runs:
        if 2 * spec.substeps * dt > duration:  # fewer than 3 control samples
            raise ScenarioError(
                f"{src}: runs ({spec.name}).control_rate = {1.0 / (spec.substeps * dt):g} Hz: "
                f"the control period ({spec.substeps * dt:g} s) must be at most half the path's "
                f"duration ({duration:g} s)"
            )
    cfg = StudyConfig(
        name=str(st["name"]),
        path_file=path_file,
        dt=dt,
        payload=float(st["payload"]),
        ellipsoid_th2_deg=[float(v) for v in merged["kinematics"]["ellipsoid_th2_deg"]],
        clik={s: {k: float(v) for k, v in merged["clik"][s].items()} for s in CLIK_RUNS},
        reference_scheme=merged["control"]["reference"],
        runs=runs,
        source=src,
        urdf=urdf_path,
        duration=duration,
        n_samples=int(round(min(steps, 2.0**62))) + 1,
        nv=int(model.model.nv),
    )
    what = (
        f"{src}: the study ({duration:g} s at study.dt = {dt:g} s: {steps + 1:.3g} samples "
        f"per run, {len(cfg.clik)} CLIK and {len(cfg.control_runs())} control runs)"
    )
    check_memory(memory_estimate(cfg, jobs or 1), what)
    _check_discrete_bounds(cfg, src)
    _check_transpose_bound(cfg, model, src)
    _check_null_space_weights(cfg, model, src)
    check_path_feasible(cfg, model, bare)
    check_gains(cfg, model)
    return cfg


def _urdf_path(override: str | Path | None, in_file: Any, src: Path) -> Path | None:
    """The study's URDF: ``--urdf`` (relative to the current folder), else the file's
    ``urdf`` (relative to the study file), else None (the reference SCARA)."""
    if override is not None:
        return Path(override)
    if in_file is None:
        return None
    if not isinstance(in_file, str) or not in_file.strip():
        raise ScenarioError(f"{src}: urdf must be a file path (a string), got {_kind(in_file)}")
    _no_nul(in_file, "urdf", src)
    return (src.parent / in_file).resolve()


def _no_nul(text: Any, key: str, src: Path) -> None:
    """A path from the file holds no NUL character (no file system takes one)."""
    if isinstance(text, str) and "\0" in text:
        raise ScenarioError(f"{src}: {key} {show(text)} holds a NUL character; not a file path")


def _runs(
    raw: Any, src: Path, payload: float, reference: str, defaults: dict, dt: float
) -> tuple[RunSpec, ...]:
    """The ``[[runs]]`` entries checked (keys, types, names, controller, gains' keywords)."""
    if not isinstance(raw, list) or not all(isinstance(r, dict) for r in raw):
        raise ScenarioError(
            f"{src}: runs must be a list of tables ([[runs]] entries), got {_kind(raw)}"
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


def _check_ellipsoid_postures(values: list, model, src: Path) -> None:
    """Each ``kinematics.ellipsoid_th2_deg`` is a posture of the arm: th2 within the second
    joint's range."""
    if model.model.nq < 2:
        return
    lo, hi = (math.degrees(float(v)) for v in (model.q_lower[1], model.q_upper[1]))
    for i, th2 in enumerate(values):
        if not lo <= float(th2) <= hi:
            raise ScenarioError(
                f"{src}: kinematics.ellipsoid_th2_deg[{i}] = {float(th2):g} deg is outside the "
                f"range of {model.joint_names[1]!r}, [{lo:g}, {hi:g}] deg"
            )


def _run(
    entry: dict, where: str, src: Path, payload: float, reference: str, defaults: dict, dt: float
) -> RunSpec:
    unknown = sorted(set(entry) - set(RUN_KEYS))
    if unknown:
        raise ScenarioError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(RUN_KEYS)}")
    for key in ("name", "controller"):
        if key not in entry:
            raise ScenarioError(f"{where}: the key {key!r} is missing")
        if not isinstance(entry[key], str) or not entry[key].strip():
            raise ScenarioError(
                f"{where}.{key} must be a non-empty string, got {_kind(entry[key])}"
            )
    name = entry["name"]
    where = f"{where} ({name})" if RUN_NAME.fullmatch(name) else where
    if not RUN_NAME.fullmatch(name):
        raise ScenarioError(
            f"{where}.name {show(name)} is not usable as a file name: use letters, digits and "
            "_ . + = - (up to 80, starting with a letter or digit)"
        )
    from scara.core.errors import InputError
    from scara.motion.control import controller_class

    try:
        cls = controller_class(entry["controller"], src.parent)
    except InputError as exc:
        raise ScenarioError(f"{where}.controller: {one_line(str(exc), 400)}") from None
    gains = entry.get("gains", {})
    if not isinstance(gains, dict):
        raise ScenarioError(f"{where}.gains must be a table, got {_kind(gains)}")
    accepted = _keywords(cls)
    gains = dict(gains)
    for key, value in gains.items():
        if accepted is not None and key not in accepted:
            raise ScenarioError(
                f"{where}.gains: {key!r} is not a gain of {entry['controller']!r}; its gains: "
                f"{', '.join(accepted) or 'none'}"
            )
        gains[key] = _gain(value, f"{where}.gains.{key}")
    ref = entry.get("reference")
    if cls.reference_kind == "joint":
        ref = reference if ref is None else ref
        if not isinstance(ref, str) or ref not in CLIK_RUNS:
            raise ScenarioError(
                f"{where}.reference must be one of {', '.join(CLIK_RUNS)}, got {_kind(ref)}"
            )
    elif ref is not None:
        raise ScenarioError(
            f"{where}.reference: the {entry['controller']!r} controller tracks the path itself, "
            "not a CLIK result; remove the key"
        )
    load = payload
    if "payload" in entry:
        load = number(entry["payload"], f"{where}.payload", nonnegative=True)
        if load > MAX_PAYLOAD:
            raise ScenarioError(f"{where}.payload = {load:g} kg is above {MAX_PAYLOAD:g} kg")
    dist = None
    if "disturbance" in entry:
        d = entry["disturbance"]
        if not isinstance(d, list) or not d:
            raise ScenarioError(
                f"{where}.disturbance must be a list of numbers (one per joint), got {_kind(d)}"
            )
        dist = tuple(number(v, f"{where}.disturbance[{j}]") for j, v in enumerate(d))
        from scara.core.validate import TORQUE_MAX

        for j, v in enumerate(dist):
            if abs(v) > TORQUE_MAX:
                raise ScenarioError(
                    f"{where}.disturbance[{j}] = {v:g} is beyond +-{TORQUE_MAX:g} (N m or N): no "
                    "arm's actuator comes near it"
                )
    for key in ("plant", "sensors"):
        if not isinstance(entry.get(key, {}), dict):
            raise ScenarioError(f"{where}.{key} must be a table, got {_kind(entry[key])}")
    plant = _options(
        {**defaults["plant"], **entry.get("plant", {})}, f"{where}.plant", "PlantOptions"
    )
    sensors = _options(
        {**defaults["sensors"], **entry.get("sensors", {})}, f"{where}.sensors", "SensorOptions"
    )
    substeps = 1
    if "control_rate" in entry:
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
    sweep = None
    if "sweep" in entry:
        sweep = _sweep(entry["sweep"], f"{where}.sweep", accepted, entry["controller"])
    return RunSpec(
        name=name,
        controller=entry["controller"],
        gains=gains,
        reference=ref if cls.reference_kind == "joint" else None,
        payload=float(load),
        disturbance=dist,
        plant=plant,
        sensors=sensors,
        substeps=substeps,
        sweep=sweep,
        search_path=str(src.parent.resolve()),
    )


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
                raise ScenarioError(f"{where}.{key} must be true or false, got {_kind(v)}")
            out[key] = v
        elif key in ("counts", "seed", "delay"):
            if isinstance(v, bool) or not isinstance(v, int):
                raise ScenarioError(f"{where}.{key} must be a whole number, got {_kind(v)}")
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
            f"got {_kind(value)}"
        )
    ((key, values),) = value.items()
    if accepted is not None and key not in accepted:
        raise ScenarioError(f"{where}: {key!r} is not a gain of {ctrl!r}")
    if not isinstance(values, list) or not values:
        raise ScenarioError(
            f"{where}.{key} must be a non-empty list of numbers, got {_kind(values)}"
        )
    if len(values) > 100:
        raise ScenarioError(f"{where}.{key} has {len(values)} values, at most 100 allowed")
    nums = [number(v, f"{where}.{key}[{j}]") for j, v in enumerate(values)]
    labels = [f"{v:g}" for v in nums]
    dup = sorted({v for v in labels if labels.count(v) > 1})
    if dup:
        raise ScenarioError(f"{where}.{key} repeats the value(s) {dup}")
    return (key, tuple(nums))


def check_path_feasible(cfg: StudyConfig, model: Any, bare: bool = False) -> None:
    """The study's path checked on ``model`` as the study's trajectory stage does
    (:meth:`~scara.trajectory.Trajectory.check_feasible`: workspace, joint limits, joint
    velocity limits), before any work.

    Raises:
        ScenarioError: names ``study.path``, the time and the segment.
    """
    from scara.motion.trajectory import load as load_trajectory

    try:
        load_trajectory(cfg.path_file).check_feasible(model)
    except ScaraError as exc:
        msg = one_line(str(exc), 400)
        if bare:
            raise ScenarioError(f"{cfg.source}: {msg}") from None
        raise ScenarioError(f"{cfg.source}: study.path: {msg}") from None


def _check_transpose_bound(cfg: StudyConfig, model: Any, src: Path) -> None:
    """clik.transpose.K against the bound clik.solve checks (it needs the arm's lengths)."""
    import numpy as np

    from scara.model import kinematics as kin
    from scara.motion.gains import check_first_order_bound

    try:
        geo = kin.geometry(model)
    except ScaraError:
        return  # not a SCARA: clik.solve names the reason
    jmax2 = (geo.a1 + geo.a2) ** 2 + geo.a2**2 + 1.0 + 3.0  # as clik.solve: ||J_A||^2 bound
    try:
        check_first_order_bound(
            cfg.clik["transpose"]["K"] * np.eye(4),
            cfg.dt * jmax2,
            "K",
            note=f"with ||J_A||^2 <= {jmax2:.3g}",
        )
    except ScaraError as exc:
        raise ScenarioError(f"{src}: clik.transpose.K: {one_line(str(exc), 400)}") from None


def _check_null_space_weights(cfg: StudyConfig, model: Any, src: Path) -> None:
    """The pseudoinverse runs' k0 and k_range against the bounds clik.solve checks."""
    from scara.motion.clik import check_null_space_weights as check

    for name, gains in cfg.clik.items():
        if "k0" in gains or "k_range" in gains:
            try:
                check(model, gains, cfg.dt)
            except ScaraError as exc:
                raise ScenarioError(f"{src}: clik.{name}: {one_line(str(exc), 400)}") from None


def check_gains(cfg: StudyConfig, model: Any) -> None:
    """Build every run's controller on ``model`` and run its gain checks at ``cfg.dt``.

    Each controller is constructed with the run's gains (and those of its sweep) and
    prepared on a two-sample grid (a resting joint reference, or the path), which runs the
    same checks as the study's runs do at their start (ranges, Routh-Hurwitz, sampled-data
    stability at ``dt``), without simulating anything.

    Raises:
        ScenarioError: names the run (``runs[2] (adaptive)``).
    """
    import numpy as np

    from scara.motion.clik import ClikResult
    from scara.motion.trajectory import load as load_trajectory

    nv = int(model.model.nv)
    t = np.array([0.0, cfg.dt])
    rest, pose = np.zeros((2, nv)), np.zeros((2, 4))
    ref = ClikResult(scheme=cfg.reference_scheme, t=t, q=rest, dq=rest, ddq=rest, x=pose,
                     x_ref=pose, manipulability=np.zeros(2),
                     manipulability_reduced=np.zeros(2))  # fmt: skip
    traj = load_trajectory(cfg.path_file)
    index = {r.name: i for i, r in enumerate(cfg.runs)}
    for run in cfg.runs:
        for label, spec in (("", run), *run.sweep_runs().items()):
            where = f"{cfg.source}: runs[{index[run.name]}] ({run.name})"
            if spec is not run:
                where += f" with {label}"  # the sweep's value, "p = 0"
            if spec.disturbance is not None and len(spec.disturbance) != nv:
                raise ScenarioError(
                    f"{where}.disturbance has {len(spec.disturbance)} values; the arm has "
                    f"{nv} joints"
                )
            cls = spec.controller_class()
            try:
                mid = 0.5 * (model.q_lower + model.q_upper)
                q_mid = np.where(np.isfinite(mid), mid, 0.0)
                spec.plant_options().arrays(model, q_mid, cfg.dt, 1)
            except ScaraError as exc:
                raise ScenarioError(f"{where}.plant: {one_line(str(exc), 400)}") from None
            try:
                period = cfg.dt * spec.substeps  # [s] the control period: the sensors' step
                samples = int(round(cfg.duration / period)) + 1  # as simulate() counts them
                spec.sensor_options().arrays(model, samples, period)
            except ScaraError as exc:
                raise ScenarioError(f"{where}.sensors: {one_line(str(exc), 400)}") from None
            try:
                ctrl = cls(model, **spec.gains)
                ctrl.prepare(ref if cls.reference_kind == "joint" else traj, t)
            except ScaraError as exc:
                raise ScenarioError(f"{where}: {one_line(str(exc), 400)}") from None
            except Exception as exc:  # a plug-in's own bug, named as such
                raise ScenarioError(
                    f"{where}: the controller {spec.controller!r} failed to start: "
                    f"{type(exc).__name__}: {one_line(str(exc), 300)}"
                ) from None


def _path_duration(path_file: Path, src: Path, bare: bool) -> float:
    """Read and build the path scenario; its duration [s]."""
    from scara.motion.trajectory import load as load_trajectory

    try:
        return float(load_trajectory(path_file).duration)
    except ScaraError as exc:
        msg = one_line(str(exc))
        if bare:
            raise ScenarioError(msg) from None
        raise ScenarioError(f"{src}: study.path: {msg}") from None


def _check_discrete_bounds(cfg: StudyConfig, src: Path) -> None:
    """The CLIK schemes' stability bounds that need only the gains and dt (as clik.solve's)."""
    import numpy as np

    from scara.motion.gains import check_first_order_bound, check_second_order_bound

    eye = np.eye(4)
    so = cfg.clik["second_order"]
    checks: list[tuple[str, Callable[..., None], tuple]] = [
        (f"clik.{s}.K", check_first_order_bound, (cfg.clik[s]["K"] * eye, cfg.dt, "K"))
        for s in ("inverse", "pseudoinverse", "pseudoinverse_joint_range")
    ]
    checks.append(
        (
            "clik.second_order.KP/KD",
            check_second_order_bound,
            (so["KP"] * eye, so["KD"] * eye, cfg.dt),
        )
    )
    for key, check, args in checks:
        try:
            check(*args)
        except ScaraError as exc:
            raise ScenarioError(f"{src}: {key}: {one_line(str(exc), 400)}") from None


def _checked(value: Any, default: Any, key: str, src: Path) -> Any:
    """``value`` checked against the seed's ``default`` (types, ranges), defaults filled in."""
    where = key or "the study file"
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise ScenarioError(f"{src}: {where} must be a table, got {_kind(value)}")
        unknown = sorted(set(value) - set(default))
        if unknown:
            name = f"{key}.{unknown[0]}" if key else unknown[0]
            allowed = ", ".join(sorted([*default, *([] if key else ["runs", "urdf"])]))
            hint = ""
            if key == "control" and isinstance(value[unknown[0]], dict):
                hint = (
                    " (a controller's gains are in the [[runs]] entries: see "
                    "scenarios/seed_study.toml)"
                )
            raise ScenarioError(f"{src}: unknown key {name!r}; allowed here: {allowed}{hint}")
        out = copy.deepcopy(default)
        for k, v in value.items():
            out[k] = _checked(v, default[k], f"{key}.{k}" if key else k, src)
        return out
    if isinstance(default, list):
        if not isinstance(value, list):
            raise ScenarioError(f"{src}: {key} must be a list of numbers, got {_kind(value)}")
        if not value:
            raise ScenarioError(f"{src}: {key} must be a non-empty list of numbers")
        if len(value) > 100:
            raise ScenarioError(f"{src}: {key} has {len(value)} entries, at most 100 allowed")
        return [_number(v, f"{key}[{i}]", key, src) for i, v in enumerate(value)]
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ScenarioError(f"{src}: {key} must be a string, got {_kind(value)}")
        if not value.strip():
            raise ScenarioError(f"{src}: {key} must not be empty")
        if key in CHOICES and value not in CHOICES[key]:
            raise ScenarioError(
                f"{src}: {key} must be one of {', '.join(CHOICES[key])}, got {value!r}"
            )
        return value
    return _number(value, key, key, src)


def _number(value: Any, where: str, key: str, src: Path) -> float:
    return number(
        value, f"{src}: {where}", positive=key in POSITIVE, nonnegative=key in NONNEGATIVE
    )


def _kind(value: Any) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"a list {show(value)}"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, str):
        return f"a string {show(value)}"
    if isinstance(value, int | float):
        return f"a number ({show(value)})"
    return f"{type(value).__name__} {show(value)}"
