"""The package's one look: the style sheet, its palette, literal text and saving a figure.

Every figure the package makes is drawn inside the style sheet ``scara/data/scara.mplstyle``
(:func:`styled`) and written in it (:func:`save`), with its one colour-blind-safe palette
(:func:`palette`). Text a user wrote (names, paths, a plug-in's title) is drawn through
:func:`literal`: never read as mathtext.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from scara.core.io import atomic_path

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: The style sheet, a data file of :mod:`scara.data`.
STYLE_SHEET = "scara.mplstyle"
F = TypeVar("F", bound=Callable[..., Any])


@functools.cache
def style_params() -> dict[str, Any]:
    """The style sheet's rcParams (read once)."""
    from matplotlib import rc_params_from_file

    from scara.data import path

    params = rc_params_from_file(path(STYLE_SHEET), use_default_template=False)
    return {str(k): v for k, v in params.items()}


def styled(func: F) -> F:
    """Decorate a figure function: it draws inside ``matplotlib.style.context`` of the style
    sheet, so its figure has the package's look whatever the user's rcParams."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        import matplotlib.style  # at the first figure: a run without one never imports it

        with matplotlib.style.context(style_params()):
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def literal(text: object) -> str:
    """``text`` as Matplotlib draws it literally: every ``$`` escaped (``\\$``), so that text a
    user wrote (a run's, a study's or a path's name, a URDF's joint names, a plug-in
    controller's title) is never read as mathtext (``pick $\\frac{1}$ place`` would fail to
    parse). Every figure module draws such text through this one helper."""
    return str(text).replace("$", r"\$")


def palette() -> list[str]:
    """The package's one palette (the style sheet's colour cycle): Okabe and Ito's
    colour-blind-safe colours without their yellow, then three of Paul Tol's; ten colours."""
    return list(style_params()["axes.prop_cycle"].by_key()["color"])


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as PNG atomically (a crash leaves no half-written file), in the style
    sheet's resolution."""
    path.parent.mkdir(parents=True, exist_ok=True)
    import matplotlib.style

    with atomic_path(path) as tmp, matplotlib.style.context(style_params()):
        fig.savefig(tmp, format="png")
    return path
