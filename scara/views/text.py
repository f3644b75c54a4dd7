"""Text a user wrote, made safe on a page: Markdown and HTML escaping, the page around a
report's body and its Content-Security-Policy. One place for every report."""

from __future__ import annotations

import html
import re
import unicodedata

_CSS = (
    "body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.45}"
    "table{border-collapse:collapse;font-size:0.9em}td,th{border:1px solid #ccc;padding:3px 7px}"
    "img{max-width:100%;height:auto}"
)
#: A figure is shown at its print size, the size Matplotlib drew it for (``savefig.dpi`` 120
#: pixels per inch of the PNG, 96 CSS pixels per inch): the text of every figure then reads
#: at the same size, and a figure that holds more is shown larger (never wider than the page).
CSS_PX_PER_PNG_PX = 96.0 / 120.0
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


def png_size(path) -> tuple[int, int] | None:
    """(width, height) in pixels of the PNG at ``path`` (from its IHDR header), or None when
    the file is missing or not a PNG."""
    import struct

    try:
        with open(path, "rb") as f:
            head = f.read(24)
    except OSError:
        return None
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    return struct.unpack(">II", head[16:24])


def figure_image(src: str, alt: str, path=None) -> str:
    """An ``<img>`` of the figure ``src`` (a URL relative to the page, already quoted) inside
    a link to the full-size file, sized by what it holds: its print size
    (:data:`CSS_PX_PER_PNG_PX` times the PNG's width at ``path``), else the page's width."""
    size = None if path is None else png_size(path)
    width = "" if size is None else f' width="{round(size[0] * CSS_PX_PER_PNG_PX)}"'
    src, alt = html.escape(src), html.escape(alt)
    return (
        f'<a href="{src}" title="open the full-size figure"><img src="{src}" alt="{alt}"'
        f"{width}></a>"
    )
