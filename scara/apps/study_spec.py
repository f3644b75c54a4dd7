"""A study as checked data: its runs (:class:`RunSpec`) and its settings (:class:`StudyConfig`).

:func:`scara.apps.study_config.load_study` reads and checks a study file into these; the study
(:mod:`scara.apps.study`), its worker processes (:mod:`scara.apps.study_runs`) and the campaign
take them as they are.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any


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
    """A study file read and checked once (:func:`scara.apps.study_config.load_study`): what
    the runs, the figures and the report receive, so that none reads a file again.

    ``path_scenario`` is the path scenario (``path_file``) as read once
    (:class:`~scara.motion.trajectory.scenario.ScenarioFile`: its table, digest and
    trajectory, which the study's tasks carry to the worker processes), and ``sha256`` the
    digests of the bytes read (``"study_file"``, ``"trajectory_file"``) for the provenance;
    :meth:`path_trajectory` reads ``path_file`` only for a configuration made without them.
    """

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
    rotor_coupling_row: bool = False  # each run again with the rotors' coupling in the plant
    seed_gains_row: bool = False  # each run that the seed study has again with the seed's gains
    seed_gains: dict[str, dict[str, Any]] = field(default_factory=dict)  # run -> seed's gains
    seed_gains_refused: dict[str, str] = field(default_factory=dict)  # run -> why not run
    path_scenario: Any = field(default=None, compare=False, repr=False)  # as read once
    sha256: dict[str, str] = field(default_factory=dict, compare=False, repr=False)

    def path_trajectory(self) -> Any:
        """The study's path (:class:`scara.trajectory.Trajectory`): the one built when the
        file was read, else (a configuration made by hand) built from ``path_file``."""
        if self.path_scenario is not None:
            return self.path_scenario.trajectory
        from scara.motion.trajectory import load as load_trajectory

        return load_trajectory(self.path_file)

    def path_task(self) -> Any:
        """What a task carries of the path: the scenario as read (its table, not the file),
        else (a configuration made by hand) the file's name."""
        return self.path_scenario if self.path_scenario is not None else str(self.path_file)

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
        """Every RunSpec of the study, the sweeps' after the runs (with ``sweep``), then
        the runs with the rotors' coupling (:meth:`coupling_runs`) and with the seed's gains
        (:meth:`seed_gain_runs`)."""
        out = list(self.runs)
        if sweep:
            out += [v for r in self.runs for v in r.sweep_runs().values()]
        return out + list(self.coupling_runs().values()) + list(self.seed_gain_runs().values())

    def seed_gain_runs(self, include_refused: bool = False) -> dict[str, RunSpec]:
        """With ``seed_gains_row``, run name -> the same run (plant, sensors, path, reference)
        with the seed study's gains for the run of that name and controller
        (``seed_gains``, named ``"<run>: seed gains"``); not those whose gains the controller
        refused here (``seed_gains_refused``) unless ``include_refused``. Else empty."""
        if not self.seed_gains_row:
            return {}
        return {
            r.name: replace(
                r, name=f"{r.name}: seed gains", sweep=None, gains=dict(self.seed_gains[r.name])
            )  # fmt: skip
            for r in self.runs
            if r.name in self.seed_gains
            and (include_refused or r.name not in self.seed_gains_refused)
        }

    def coupling_runs(self) -> dict[str, RunSpec]:
        """With ``rotor_coupling_row``, run name -> the same run on a plant with the rotors'
        coupling (``plant.rotor_coupling``, named ``"<run>: rotor coupling"``); else empty."""
        if not self.rotor_coupling_row:
            return {}
        return {
            r.name: replace(
                r,
                name=f"{r.name}: rotor coupling",
                sweep=None,
                plant={**r.plant, "rotor_coupling": True},
            )  # fmt: skip
            for r in self.runs
        }
