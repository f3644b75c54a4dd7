"""Strict, bounded JSON text in run files (the ``meta`` and ``gains`` arrays): refused with a
one-line :class:`~scara.errors.RunFileError` before any deep recursion or a value that is not
JSON."""

from __future__ import annotations

import json
import re
from typing import Any

import numpy as np

from scara.core.errors import RunFileError

MAX_JSON_DEPTH = 32  # nesting of the JSON arrays (meta, gains); the package writes depth 3
MAX_TEXT = 2**20  # characters of a text array


def parse_json_text(text: str, what: str) -> Any:
    """``text`` parsed as strict JSON (RFC 8259), bounded; ``what`` starts the messages.

    Refused with a :class:`RunFileError`: more than :data:`MAX_TEXT` characters, arrays or
    objects nested deeper than :data:`MAX_JSON_DEPTH` (checked before parsing, so a
    ``[[[[...`` bomb costs no recursion), ``NaN``, ``Infinity`` and ``-Infinity`` (not JSON;
    the package writes none) and anything that is not JSON.
    """
    if len(text) > MAX_TEXT:
        raise RunFileError(f"{what} holds {len(text)} characters; too long (at most {MAX_TEXT})")
    depth = _json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise RunFileError(
            f"{what}: its JSON is nested {depth} levels deep; at most {MAX_JSON_DEPTH} allowed"
        )

    def refuse(name: str) -> Any:
        raise RunFileError(f"{what} holds {name}, which is not JSON (values must be finite)")

    try:
        return json.loads(text, parse_constant=refuse)
    except RunFileError:
        raise
    except (ValueError, RecursionError):
        raise RunFileError(f"{what} is not valid JSON") from None


def _json_depth(text: str) -> int:
    """Largest nesting of [ and { in JSON ``text``, outside its strings."""
    bare = re.sub(r'"(?:[^"\\]|\\.)*"', '""', text)
    b = np.frombuffer(bare.encode("utf-8", "surrogatepass"), dtype=np.uint8)
    step = np.isin(b, (ord("["), ord("{"))).astype(np.int64)
    step -= np.isin(b, (ord("]"), ord("}")))
    return int(np.cumsum(step).max()) if step.size else 0
