"""Progress for people: a tqdm bar on a terminal, plain lines (or nothing) elsewhere.

A bar redraws itself with carriage returns and cursor codes, which only a terminal reads;
written to a pipe or a log file they are garbage (a frame per redraw). :func:`bar` therefore
gives a tqdm bar only when stderr is a terminal (:func:`on_terminal`), and otherwise a
:class:`Lines`, which prints a plain line per stage or per tenth of the work, or nothing.
"""

from __future__ import annotations

import sys
import time
from typing import Any


def on_terminal() -> bool:
    """Whether stderr is a terminal (a closed or replaced stream is not)."""
    try:
        return bool(sys.stderr.isatty())
    except (AttributeError, ValueError):
        return False


class Lines:
    """What a bar shows, as plain lines on stderr: ``campaign: 160/1600 runs (10 %)``.

    ``every``: print when the count has moved by at least this fraction of ``total`` since
    the last line (0: at each update, a line per stage), and once at the end; the postfix
    (:meth:`set_postfix_str`, :meth:`set_postfix`) is added to the line. No control
    characters: each line ends with a newline.
    """

    def __init__(self, total: int, desc: str, unit: str, every: float = 0.1) -> None:
        self.total, self.desc, self.unit, self.every = int(total), desc, unit, float(every)
        self.n, self.shown, self.postfix = 0, 0, ""
        self.t0 = time.perf_counter()

    def update(self, n: int = 1) -> None:
        self.n += n
        step = max(1, int(self.every * self.total)) if self.every > 0 else 1
        if self.n - self.shown >= step or (self.n >= self.total and self.shown < self.n):
            self._line()

    def set_postfix_str(self, text: str = "", refresh: bool = True) -> None:
        self.postfix = str(text)

    def set_postfix(self, refresh: bool = True, **values: Any) -> None:
        self.postfix = ", ".join(f"{k} {v}" for k, v in values.items())

    def close(self) -> None:
        """Nothing more to say: the last count was printed by :meth:`update`."""

    def _line(self) -> None:
        self.shown = self.n
        share = f" ({100 * self.n / self.total:.0f} %)" if self.total else ""
        word = self.unit if self.n == 1 and self.total == 1 else f"{self.unit}s"
        tail = f", {self.postfix}" if self.postfix else ""
        elapsed = time.perf_counter() - self.t0
        print(f"      {self.desc}: {self.n}/{self.total} {word}{share}{tail}  "
              f"(t = {elapsed:.1f} s)", file=sys.stderr, flush=True)  # fmt: skip


def bar(
    total: int, desc: str, unit: str, enabled: bool = True, lines: float | None = None, **options
) -> Any:
    """A progress display of ``total`` units, or None.

    None when not ``enabled``; on a terminal a tqdm bar (``options`` passed to it); elsewhere
    a :class:`Lines` printing at each ``lines`` fraction of the total (0: each update), or
    None when ``lines`` is None (the caller says what it does in lines of its own).
    """
    if not enabled:
        return None
    if on_terminal():
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, unit=unit, **options)
    return None if lines is None else Lines(total, desc, unit, every=lines)
