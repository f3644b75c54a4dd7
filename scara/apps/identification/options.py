"""The settings of ``scara identify`` (:class:`IdentifyOptions`, the CLI's options) and their
checks: each option by type and range before any work, what the filters need and what the
experiments cost; also the checks of the other arguments of
:func:`~scara.identification.pipeline.identify` and
:func:`~scara.identification.pipeline.run_identify` (a flag, a folder path).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scara.apps.study_config import MIN_DT
from scara.core.errors import InputError
from scara.core.validate import as_scalar, check_memory, describe
from scara.motion.identification import estimation

#: The other trajectories: the seed study's path and the demanding cycle's (their joint
#: references by the studies' CLIK scheme and gains; the computed-torque gains of the seed
#: study for the tracking comparison).
VALIDATION_STUDIES = {"seed_path": "scenarios/seed_study.toml",
                      "fast_cycle": "scenarios/fast_cycle.toml"}  # fmt: skip
MAX_HARMONICS = 20
MAX_EXPERIMENT_S = 600.0  # [s] per experiment (two are kept in memory with their runs)
MAX_PAYLOAD = 1e3  # [kg]
MAX_NOISE_SCALE = 1e3  # times the default sensor noise
MAX_COUNTS = 2**40  # encoder counts per motor revolution (as the sensor model allows)
MAX_SEED = 2**63 - 1  # of NumPy's generator (kept in int64 in the run files)
MAX_ITERATIONS = 10_000  # of the optimiser (150 converge; the design's cost grows with them)
MAX_DT = 0.01  # [s] control period
#: float64 values held per control step and experiment (for 4 joints): the joint reference
#: (23), the run (the simulator's 77), its sensor arrays (12) and the log (9) with copies
EXPERIMENT_COLUMNS = 128


@dataclass(frozen=True)
class IdentifyOptions:
    """Settings of :func:`identify` (the CLI's options).

    Attributes:
        urdf: the arm (None: the reference SCARA).
        payload: [kg] of the second experiment's unknown payload (0: no second experiment).
        noise_scale: times the default sensor noise (0: none; quantisation is ``counts``).
        counts: encoder counts per motor revolution (None: no quantisation).
        seed: of the noise and of the unoptimised excitation.
        harmonics, base_frequency, periods: the excitation (``periods / base_frequency`` s).
        dt: control period [s].
        coulomb: identify Coulomb friction (None: when the URDF gives the arm some).
        validation: which of :data:`VALIDATION_STUDIES` to validate on.
        tracking: run the computed-torque comparison.
        max_iterations: of the excitation's optimiser.
    """

    urdf: str | None = None
    payload: float = 3.0
    noise_scale: float = 1.0
    counts: int | None = 4096
    seed: int = 0
    harmonics: int = 5
    base_frequency: float = 0.1
    periods: int = 2
    dt: float = 1e-3
    coulomb: bool | None = None
    validation: tuple[str, ...] = ("seed_path", "fast_cycle")
    tracking: bool = True
    max_iterations: int = 150
    lenient: bool = False
    ee_frame: str = "flange"

    def checked(self) -> IdentifyOptions:
        """The options, each checked by type and range before any work (an
        :class:`~scara.errors.InputError`, or a :class:`~scara.errors.ResourceError` for
        experiments that would not fit in memory, naming the option and its value): also
        what the filters need (the estimation's cut-off below the Nyquist frequency) and
        what the experiments cost (at most :data:`MAX_HARMONICS` harmonics, experiments of
        at most :data:`MAX_EXPERIMENT_S` and within the memory at ``dt``).

        Returns the options with each value in its canonical type (Python floats, ints and
        bools, ``validation`` a tuple), so that NumPy scalars and whole floats such as 5.0
        are accepted where a number is expected.
        """
        urdf = _path_or_none(self.urdf, "urdf")
        p = _number(self.payload, "payload", 0.0, MAX_PAYLOAD, "kg")
        s = _number(self.noise_scale, "noise_scale", 0.0, MAX_NOISE_SCALE)
        counts = None
        if self.counts is not None:
            counts = _whole(self.counts, "counts", 1, MAX_COUNTS, "2^40 per motor revolution")
        seed = _whole(self.seed, "seed", 0, MAX_SEED, "2^63 - 1")
        h = _whole(self.harmonics, "harmonics", 2)
        if h > MAX_HARMONICS:
            raise InputError(
                f"harmonics = {_int_text(h)}: at most {MAX_HARMONICS} (the design's cost grows with the cube "
                f"of the harmonics: {MAX_HARMONICS} take about a minute)"
            )
        f = as_scalar(self.base_frequency, "base_frequency", positive=True)
        periods = _whole(self.periods, "periods", 1)
        dt = as_scalar(self.dt, "dt", positive=True)
        if dt > MAX_DT:
            raise InputError(f"dt must be at most {MAX_DT:g} s, got {dt:g}")
        if dt < MIN_DT:
            raise InputError(
                f"dt = {dt:g} s is below the {MIN_DT:g} s allowed (a control period finer than "
                "1 us is a typing error, not an experiment)"
            )
        coulomb = None if self.coulomb is None else _flag(self.coulomb, "coulomb", none=True)
        names = _validation_names(self.validation)
        tracking = _flag(self.tracking, "tracking")
        iterations = _whole(self.max_iterations, "max_iterations", 1, MAX_ITERATIONS)
        lenient = _flag(self.lenient, "lenient")
        if not isinstance(self.ee_frame, str) or not self.ee_frame.strip():
            raise InputError(
                f"ee_frame must be a frame name (a non-empty str), got {describe(self.ee_frame)}"
            )
        duration = periods / f
        if duration > MAX_EXPERIMENT_S:
            raise InputError(
                f"periods = {periods} of {1 / f:.4g} s (base_frequency = {f:g} Hz) make an "
                f"experiment of {duration:.4g} s; at most {MAX_EXPERIMENT_S:g} s (fewer periods "
                "or a higher base frequency)"
            )
        fc = estimation.CUTOFF_FACTOR * h * f
        if fc >= 0.5 / dt:
            raise InputError(
                f"harmonics = {h} of base_frequency = {f:g} Hz reach {h * f:g} Hz: the "
                f"estimation's filter at {estimation.CUTOFF_FACTOR:g} times that ({fc:g} Hz) "
                f"must stay below the Nyquist frequency {0.5 / dt:g} Hz of dt = {dt:g} s; use a "
                f"base frequency below {0.5 / dt / (estimation.CUTOFF_FACTOR * h):.3g} Hz"
            )
        steps = duration / dt + 1.0
        experiments = 2 if p > 0 else 1
        check_memory(
            8.0 * EXPERIMENT_COLUMNS * steps * experiments,
            f"the {'two experiments' if experiments == 2 else 'experiment'} "
            f"({duration:g} s at dt = {dt:g} s, {steps:.3g} steps each)",
        )
        return dataclasses.replace(
            self, urdf=urdf, payload=p, noise_scale=s, counts=counts, seed=seed, harmonics=h,
            base_frequency=f, periods=periods, dt=dt, coulomb=coulomb, validation=names,
            tracking=tracking, max_iterations=iterations, lenient=lenient,
        )  # fmt: skip


def _number(x: object, name: str, low: float, high: float, unit: str = "") -> float:
    """``x`` as a finite float in [low, high]; an InputError naming ``name`` otherwise."""
    v = as_scalar(x, name)
    if not low <= v <= high:
        u = f" {unit}" if unit else ""
        raise InputError(f"{name} must be in [{low:g}, {high:g}]{u}, got {v:g}")
    return v


def _whole(x: object, name: str, low: int, high: int | None = None, high_text: str = "") -> int:
    """``x`` as a Python int in [low, high]: an int or NumPy integer, or a float without a
    fraction (5.0); never a bool, a str or a float with a fraction."""
    if isinstance(x, bool | np.bool_) or not isinstance(x, numbers.Real):
        raise InputError(f"{name} must be a whole number, got {describe(x)}")
    if isinstance(x, numbers.Integral):
        v = int(x)
    else:
        fx = float(x)
        if not (math.isfinite(fx) and fx.is_integer()):
            raise InputError(f"{name} must be a whole number, got {describe(x)}")
        v = int(fx)
    if v < low:
        raise InputError(f"{name} must be a whole number >= {low}, got {_int_text(v)}")
    if high is not None and v > high:
        raise InputError(f"{name} must be at most {high_text or high}, got {_int_text(v)}")
    return v


def _int_text(v: int) -> str:
    """``v`` in a message: its digits, or about 7 of them for a huge number (10^300)."""
    text = str(v)
    return text if len(text) <= 24 else f"{float(v):.6g}"


def _flag(x: object, name: str, none: bool = False) -> bool:
    """``x`` as a bool: True or False (or a NumPy bool), nothing else (not 1, not "yes")."""
    if not isinstance(x, bool | np.bool_):
        allowed = "True, False or None" if none else "True or False"
        raise InputError(f"{name} must be {allowed}, got {describe(x)}")
    return bool(x)


def _path_or_none(x: object, name: str) -> str | None:
    """``x`` as a non-empty path text (a str or an os.PathLike giving one), or None."""
    if x is None:
        return None
    text = os.fspath(x) if isinstance(x, os.PathLike) else x
    if not isinstance(text, str):
        raise InputError(f"{name} must be a path (str or pathlib.Path) or None, got {describe(x)}")
    if not text.strip() or "\x00" in text:
        raise InputError(f"{name} must be a non-empty path without NUL characters, got {text!r}")
    return text


def _validation_names(x: object) -> tuple[str, ...]:
    """``validation`` as a tuple of distinct names of :data:`VALIDATION_STUDIES`."""
    known = ", ".join(VALIDATION_STUDIES)
    if isinstance(x, str) or not isinstance(x, tuple | list):
        raise InputError(
            f"validation must be a tuple of names (of {known}; () for none), got {describe(x)}"
        )
    names: list[str] = []
    for key in x:
        if not isinstance(key, str):
            raise InputError(
                f"validation must hold trajectory names (of {known}), got {describe(key)}"
            )
        if key not in VALIDATION_STUDIES:
            raise InputError(f"validation: unknown trajectory {key!r}; known: {known}")
        if key in names:
            raise InputError(f"validation names {key!r} twice")
        names.append(key)
    return tuple(names)


def _options(options: object) -> IdentifyOptions:
    """``options`` (None: the defaults), checked; an InputError for anything else."""
    if options is None:
        options = IdentifyOptions()
    if not isinstance(options, IdentifyOptions):
        hint = " (IdentifyOptions(**mapping) builds them from a dict)" if isinstance(
            options, Mapping) else ""  # fmt: skip
        raise InputError(
            "options must be a scara.identification.pipeline.IdentifyOptions or None, got "
            f"{describe(options)}{hint}"
        )
    return options.checked()


def _out_path(out: object, name: str = "out") -> Path:
    if isinstance(out, os.PathLike):
        out = os.fspath(out)
    if not isinstance(out, str):
        raise InputError(f"{name} must be a folder path (str or pathlib.Path), got {describe(out)}")
    return Path(out)
