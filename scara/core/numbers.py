"""Numbers for people, the one place every report and figure takes them from: three
significant figures, powers of ten as superscripts (``2.09 × 10⁵``), round-off said as such."""

from __future__ import annotations

import math

SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
ROUND_OFF = 1e-12  # below this a value is round-off, said so rather than printed


def plural(k: int, word: str, many: str | None = None) -> str:
    """``k`` and ``word`` in the number ``k`` asks for: ``1 run``, ``2 runs``, ``0 runs``
    (``many``: an irregular plural, ``plural(2, "process", "processes")``)."""
    return f"{k} {word if k == 1 else (many or word + 's')}"


def number(v: float) -> str:
    """``v`` to 3 significant figures for people: ``0.00123``, ``45.0``, ``1230``, and
    ``2.09 × 10⁵`` or ``4.56 × 10⁻⁵`` outside [0.001, 10000); ``n/a`` if not finite."""
    if not math.isfinite(v):
        return "n/a"
    if v == 0.0:
        return "0"
    rounded = float(f"{v:.2e}")
    e = math.floor(math.log10(abs(rounded)))
    if -3 <= e < 4:
        return f"{rounded:.{max(0, 2 - e)}f}"
    return f"{rounded / 10.0**e:.2f} × 10" + str(e).translate(SUPERSCRIPT)


def quantity(v: float | None, unit: str = "", floor: float = ROUND_OFF) -> str:
    """``v`` for people, with its unit: :func:`number` (``0.00823 m``, ``1.82 × 10⁻⁶ m``,
    ``2.09 × 10⁵``), or ``below 10⁻¹² m`` when 0 < abs(v) < ``floor`` (round-off; ``floor=0``
    for none); ``n/a`` for None or a value that is not finite."""
    text = "n/a" if v is None else number(v)
    if v is not None and v != 0 and abs(v) < floor:
        text = "below 10" + str(round(math.log10(floor))).translate(SUPERSCRIPT)
    return f"{text} {unit}" if unit else text
