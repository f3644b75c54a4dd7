"""A run in a figure: its colour, kept across figures, and its name in words in the legend.

:func:`run_colours` colours a run by its place in the study (:func:`run_order`), and
:func:`legend_labels` names it in words and symbols (``Robust control, ε = 0.005``), never
by its identifier.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterable, Iterator, Sequence
from contextvars import ContextVar
from typing import Any

import numpy as np

from scara.core.errors import ScaraError

_ORDER: ContextVar[tuple[tuple[str, ...], ...]] = ContextVar("scara_run_order", default=())


@contextlib.contextmanager
def run_order(*groups: Sequence[str]) -> Iterator[None]:
    """Within the block, a run of one of ``groups`` (the study's CLIK schemes, its controller
    runs: each a sequence of names in the study's order) has the colour of its place in its
    group in every figure (:func:`run_colours`)."""
    token = _ORDER.set(tuple(tuple(g) for g in groups))
    try:
        yield
    finally:
        _ORDER.reset(token)


def run_colours(names: Iterable[str], default_order: Sequence[str] = ()) -> dict[str, str]:
    """Run name -> colour of :func:`palette`, by the run's place in the first group of
    :func:`run_order` (else in ``default_order``) that holds every one of ``names``; when
    none does, by the place in ``names``. The palette repeats after ten runs."""
    from scara.views.plots.style import palette  # Matplotlib's, imported when drawing

    names, colours = list(names), palette()
    for group in (*_ORDER.get(), tuple(dict.fromkeys([*default_order, *names]))):
        if set(names) <= set(group):
            place = {n: i for i, n in enumerate(group)}
            return {n: colours[place[n] % len(colours)] for n in names}
    return {n: colours[i % len(colours)] for i, n in enumerate(names)}


def clik_label(name: str) -> str:
    """A CLIK scheme's name in words: ``second_order`` -> ``second order``,
    ``pseudoinverse_joint_range`` -> ``pseudoinverse, joint range`` (a scheme's variant)."""
    from scara.motion.clik import SCHEMES

    base = next((s for s in sorted(SCHEMES, key=len, reverse=True) if name.startswith(s)), "")
    rest = name[len(base) :].strip("_")
    words = [w.replace("_", " ") for w in (base, rest) if w]
    return ", ".join(words) or name


def _label_gains(gains: dict) -> dict[str, float]:
    """A run's recorded gains as the study file spells them: lower-case keys, a list of equal
    values as one number, other values (flags, mixed lists) left out."""
    out: dict[str, float] = {}
    for key, v in gains.items():
        values = np.ravel(np.asarray(v, dtype=object))
        numbers = all(isinstance(x, int | float) and not isinstance(x, bool) for x in values)
        if values.size and numbers and len(set(values.tolist())) == 1:
            out[key.lower()] = float(values[0])
    return out


def _get(run: Any, key: str) -> Any:
    """A run's ``controller`` or ``gains``, from a run or from its metrics in summary.json."""
    return run.get(key) if isinstance(run, dict) else getattr(run, key)


def _loaded(controller: object) -> bool:
    """Whether ``controller`` names a class without importing anything: a registry key, or a
    plug-in whose module is already loaded (the study's own). A name read from a run file
    never imports its module."""
    if not isinstance(controller, str):
        return False
    module, colon, _ = controller.partition(":")
    return module in sys.modules if colon else True


def legend_labels(runs: dict) -> dict[str, str]:
    """Key -> label in words and symbols for a figure's runs (runs, or their metrics in
    ``summary["control"]``, with its controller and gains): the controller's title and,
    where several runs share it, the gains in which they differ (``Robust control, ε =
    0.005``; :func:`scara.views.labels.run_labels`), a CLIK scheme's name in words
    (:func:`clik_label`); a key the helper cannot label, with its underscores as spaces."""
    if all(hasattr(r, "scheme") for r in runs.values()):
        return {n: clik_label(n) for n in runs}
    labels: dict[str, str] = {}
    try:
        from scara.views.labels import Labelled, run_labels

        specs = tuple(
            Labelled(n, _get(r, "controller"), _label_gains(_get(r, "gains")))
            for n, r in runs.items()
            if _loaded(_get(r, "controller"))
        )
        labels = dict(run_labels(specs))
    except (ScaraError, ImportError, TypeError, ValueError, AttributeError):
        pass
    out = {}
    for n in runs:
        label = labels.get(n) or n.replace("_", " ")  # run_labels' last resort: " (name)"
        out[n] = label.replace(f"({n})", f"({n.replace('_', ' ')})")
    return out
