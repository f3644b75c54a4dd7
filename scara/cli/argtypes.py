"""The command line's numbers, as argparse types: ASCII digits only, each refused in one line
that says what it must be (``must be a whole number >= 1, got 0``)."""

from __future__ import annotations

import argparse
import re


def _whole_number(minimum: int, of: str = ""):
    """An argparse type: a whole number >= ``minimum`` (``of``: what it counts, for the
    message on text that is not a number)."""

    def parse(text: str) -> int:
        try:
            if not _WHOLE.fullmatch(text.strip()):  # int() reads "1_0" and other scripts' digits
                raise ValueError(text)
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be a whole number {of}>= {minimum}, got {text!r}"
            ) from None
        if n < minimum:
            raise argparse.ArgumentTypeError(f"must be a whole number >= {minimum}, got {n}")
        return n

    return parse


#: --jobs, --samples, --workers (more jobs than usable cores are capped by the study);
#: --harmonics, --periods; --counts and --seed
_jobs = _whole_number(1, "of worker processes ")
_whole = _whole_number(1)
_counts = _whole_number(0)


#: what the command line takes as numbers: ASCII digits, no "_" separators (which int() and
#: float() accept, as they do the digits of other scripts)
_WHOLE = re.compile(r"[+-]?[0-9]+", re.ASCII)
_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:inf|nan)",
                      re.ASCII | re.IGNORECASE)  # fmt: skip


def _decimal(text: str) -> float:
    """A number in ASCII digits (inf and nan too: the command checks its range itself)."""
    if not _DECIMAL.fullmatch(text.strip()):
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}")
    return float(text)


def _number(text: str) -> float:
    v = _decimal(text)
    if v != v or v in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return v


def _non_negative(text: str) -> float:
    v = _number(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return v


def _positive(text: str) -> float:
    v = _number(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return v
