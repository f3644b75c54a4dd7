"""Text a user wrote, made safe on a page: Markdown and HTML escaping, the page around a
report's body and its Content-Security-Policy. One place for every report."""

from __future__ import annotations

import html
import re
import unicodedata

_CSS = (
    "body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.45}"
    "table{border-collapse:collapse;font-size:0.9em}td,th{border:1px solid #ccc;padding:3px 7px}"
    "img{max-width:100%}"
)
#: The Content-Security-Policy of every report page: no script at all (a report has none, so
#: markup that slipped into it runs nothing), its images (``file:`` too: a browser may give a
#: local page an origin of its own, which ``'self'`` would not match), its own styles.
REPORT_CSP = (
    "default-src 'none'; img-src 'self' file:; style-src 'unsafe-inline'; base-uri 'none'; "
    "form-action 'none'"
)
#: What Python-Markdown reads as markup wherever it stands, backslash-escaped (``_`` only
#: where it could open or close emphasis: not between two letters or digits, as in ``k_p``).
_MD_ESCAPED = frozenset("\\`*_[]|#")
_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;"}


def _one_line(value: object) -> str:
    """``str(value)`` with line breaks and other control characters as spaces: a name cannot
    end a table row, a heading or a paragraph."""
    return "".join(" " if unicodedata.category(c) in ("Cc", "Zl", "Zp") else c for c in str(value))


def _inert(text: str, i: int) -> bool:
    """Whether ``text[i]``, an underscore, is between two letters or digits (``k_p``): it can
    neither open nor close emphasis."""
    return 0 < i < len(text) - 1 and text[i - 1].isalnum() and text[i + 1].isalnum()


def md_text(value: object) -> str:
    """Text a user wrote (a name, a path, a label, a message) as Markdown that renders as
    exactly that text: ``<``, ``>`` and ``&`` as character references (no raw HTML passes),
    the characters Markdown reads as markup (``*``, ``_``, backticks, ``[``, ``]``, ``|``,
    ``#``, backslashes) backslash-escaped, a leading list marker (``- ``, ``+ ``, ``1. ``) or
    rule (``---``) escaped, line breaks as spaces. Links and images cannot form without ``[``, so ``(``,
    ``!`` and the like stay as they are, and so do quotes: the text is never an attribute.
    The one place user text enters a report's Markdown; :func:`md_code` for a code span."""
    text = _one_line(value)
    out = "".join(
        _ENTITIES.get(c)
        or ("\\" + c if c in _MD_ESCAPED and not (c == "_" and _inert(text, i)) else c)
        for i, c in enumerate(text)
    )
    marker = re.match(r"\s*(?:[-+](?=[\s-]|$)|\d+(?=\.(?:\s|$)))", out)  # "- x", "1. x"
    if marker:
        at = marker.end() if out[marker.end() - 1].isdigit() else marker.end() - 1
        out = out[:at] + "\\" + out[at:]
    return out


def md_code(value: object) -> str:
    """Text a user wrote as a Markdown code span showing exactly it: fenced by more backticks
    than it holds in a row (Markdown escapes ``<`` and ``&`` in code itself), line breaks as
    spaces; a blank text as :func:`md_text` writes it."""
    text = _one_line(value)
    if not text.strip():
        return md_text(text)
    fence = "`" * (max((len(m) for m in re.findall("`+", text)), default=0) + 1)
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{fence}{pad}{text}{pad}{fence}"


def html_page(title: str, body: str, css: str) -> str:
    """A report's HTML page: ``body`` (the Markdown's rendering) under the ``title`` (escaped
    here) with its ``css`` and :data:`REPORT_CSP`."""
    return (
        "<!doctype html><html><head><meta charset='utf-8'>"
        f'<meta http-equiv="Content-Security-Policy" content="{REPORT_CSP}">'
        f"<title>{html.escape(title)}</title><style>{css}</style></head><body>{body}</body></html>"
    )
