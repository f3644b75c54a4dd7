"""Runs named in words for figures and reports: the controller's title and, where several
runs share a controller, the gains in which they differ (``Robust control, ε = 0.005``)."""

from __future__ import annotations

from typing import Any, NamedTuple


class Labelled(NamedTuple):
    """What a label needs of a run: its name, its controller's name and its gains."""

    name: str
    controller: str
    gains: dict[str, Any]


def _class_of(run: Any) -> type:
    """The controller class of ``run`` (its own ``controller_class()`` if it has one: a study
    file's run knows where its plug-in lives)."""
    own = getattr(run, "controller_class", None)
    if callable(own):
        return own()
    from scara.motion.control import controller_class

    return controller_class(run.controller)


GAIN_SYMBOLS = {"eps": "ε", "rho": "ρ", "lam": "λ", "gamma": "γ", "kp": "k_p", "kd": "k_d",
            "ki": "k_i"}  # fmt: skip


def _gain_text(value: object) -> str:
    """A gain in a label: a number as ``0.005``, one value per joint as ``[50, 50, 10, 5]``."""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int | float):
        return f"{value:g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_gain_text(v) for v in value) + "]"
    return str(value)


def run_labels(runs: tuple[Any, ...]) -> list[tuple[str, str]]:
    """(name, label) per run: the controller's title, and where several runs share a
    controller, the gains in which they differ (``Robust control, ε = 0.005``)."""
    out = []
    for run in runs:
        label = _class_of(run).title
        peers = [r for r in runs if r.controller == run.controller]
        if len(peers) > 1:
            keys = sorted({k for r in peers for k in r.gains})
            differ = [k for k in keys if len({repr(r.gains.get(k)) for r in peers}) > 1]
            parts = [
                f"{GAIN_SYMBOLS.get(k, k)} = {_gain_text(run.gains[k])}"
                for k in differ
                if k in run.gains
            ]
            label += ", " + ", ".join(parts) if parts else f" ({run.name})"
        out.append((run.name, label))
    return out
