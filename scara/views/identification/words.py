"""The identification in words: the paths, runs and figures by name, each quantity's unit,
and numbers to the digit that matters (an estimate to its standard deviation's).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from scara.core.numbers import SUPERSCRIPT, number

EXCITATION_FIGURE = "figures/excitation.png"
BASE_FIGURE = "figures/base_parameters.png"
TRACKING_FIGURE = "figures/tracking.png"
#: the validation paths in words (a path not listed is named by its key)
PATH_LABELS = {"seed_path": "the seed study's path", "fast_cycle": "the demanding cycle's path"}
#: the computed-torque runs of the tracking comparison: (key, label)
TRACKING_RUNS = (
    ("nominal", "nominal model (does not know the payload)"),
    ("identified", "identified model (with the identified payload)"),
    ("true", "true model (the plant, payload included)"),
)
KIND_WORDS = {"R": "revolute", "P": "prismatic"}


def validation_figure(key: str) -> str:
    """The file (relative to the output folder) of the validation figure of path ``key``."""
    return f"figures/validation_{key}.png"


def path_label(key: str) -> str:
    return PATH_LABELS.get(key, "the path " + key.replace("_", " "))


#: A figure in the report: ``fig(file, caption)`` gives the lines that embed the figure
#: ``file`` (relative to the output folder) with its number and caption, none if it was not
#: written (the report's numbering, :class:`scara.views.identification.report._Figures`).
FigureRef = Callable[[str, str], list[str]]


def _kind(model, j: int) -> str:
    return model.joint_kind(j) if model is not None else "R"


def torque_unit(model, j: int) -> str:
    """N m for a revolute joint, N for a prismatic one."""
    return "N" if _kind(model, j) == "P" else "N m"


def position_units(model, j: int) -> tuple[str, str]:
    """(position, velocity) units of joint j."""
    return ("m", "m/s") if _kind(model, j) == "P" else ("rad", "rad/s")


def parameter_unit(name: str, model=None) -> str:
    """The unit of a (base) parameter from its name, the leading term's for a combination:
    ``joint3.m + joint4.m`` kg, ``joint2.mcx`` kg m, ``joint1.Izz`` kg m², an armature kg m²
    (kg on a prismatic joint), ``Fv`` N m s/rad (N s/m), ``Fc`` N m (N); "" if unknown."""
    joint, _, field = name.split()[0].partition(".")
    prismatic = False
    if model is not None and joint in model.joint_names:
        prismatic = model.joint_kind(model.joint_names.index(joint)) == "P"
    if field == "m":
        return "kg"
    if field.startswith("mc"):
        return "kg m"
    if field.startswith("I"):
        return "kg m²"
    if field == "armature":
        return "kg" if prismatic else "kg m²"
    if field == "Fv":
        return "N s/m" if prismatic else "N m s/rad"
    if field == "Fc":
        return "N" if prismatic else "N m"
    return ""


def significant(v: float, digits: int) -> str:
    """``v`` to ``digits`` significant figures, written as :func:`number` writes 3."""
    if digits <= 3 or not math.isfinite(v) or v == 0.0:
        return number(v)
    rounded = float(f"{v:.{digits - 1}e}")
    e = math.floor(math.log10(abs(rounded)))
    if -3 <= e < 4:
        return f"{rounded:.{max(0, digits - 1 - e)}f}"
    return f"{rounded / 10.0**e:.{digits - 1}f} × 10" + str(e).translate(SUPERSCRIPT)


def to_std(v: float, std: float, reference: float | None = None) -> str:
    """``v`` to the digit of its standard deviation's first significant one (at least 3
    significant figures, at most 8): an estimate and its true value then show where they
    differ. ``reference``: the value whose magnitude sets the digits (default ``v``)."""
    ref = v if reference is None else reference
    digits = 3
    if all(math.isfinite(x) for x in (ref, std)) and std > 0 and ref != 0:
        digits = math.floor(math.log10(abs(ref))) - math.floor(math.log10(std)) + 1
    return significant(v, int(min(8, max(3, digits))))


def _percent(fraction: float) -> str:
    return f"{number(100.0 * fraction)} %"


def _share(fraction: float) -> str:
    """A set fraction (a margin, a threshold) as a percentage: ``85 %``."""
    return f"{100.0 * fraction:g} %"


def _mm(metres: float) -> str:
    return f"{number(1e3 * metres)} mm"


def _normalised_error(row: dict[str, Any]) -> float:
    std = float(row.get("std", 0.0))
    return (row["estimate"] - row["true"]) / std if std > 0 else math.nan


def in_std(v: float) -> str:
    """A ratio to a standard deviation: ``+1.47``, ``-0.80``, ``+9600``; ``n/a``."""
    if not math.isfinite(v):
        return "n/a"
    return f"{v:+.2f}" if abs(v) < 100 else ("+" if v > 0 else "") + number(v)


def _yes(flag: bool) -> str:
    return "yes" if flag else "**no**"


def _joint_header(model, nv: int) -> list[str]:
    return [f"joint {j + 1} ({KIND_WORDS[_kind(model, j)]})" for j in range(nv)]


def payload_text(p: dict[str, Any]) -> str:
    """``2.9995 ± 6.01 × 10⁻⁴ kg``: the payload estimate to the digit of its std."""
    return f"{to_std(p['estimate'], p['std'])} ± {number(p['std'])} kg"
