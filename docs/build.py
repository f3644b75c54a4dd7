"""Build the API reference of the ``scara`` package from its docstrings, with pdoc.

Usage: ``python docs/build.py [OUT]`` (default ``docs/api/``), then open ``OUT/index.html``.
Every public module (no ``_``-prefixed part in its name) gets a page. The docstrings are
Google-style sections (``Args:``, ``Raises:``) with reStructuredText roles and
double-backquoted code, so pdoc reads them as ``docformat="google"`` (which applies its
reStructuredText conversion first). Formulas are plain text or code spans and no docstring holds LaTeX, so
math rendering stays off and a page needs nothing from the network. The command exits
with status 1, after writing the pages, if pdoc or an import warned.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import re
import shutil
import sys
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pdoc
import pdoc.doc
import pdoc.extract
import pdoc.render
from jinja2 import pass_context
from jinja2.runtime import Context
from markupsafe import Markup
from pdoc.docstrings import convert
from pdoc.render_helpers import to_html

DOCS = Path(__file__).resolve().parent
DEFAULT_OUT = DOCS / "api"
TEMPLATES = DOCS / "templates"  # pdoc's templates, extended: the index and the module pages
MARKER = ".scara-api"  # written into OUT, so that a rebuild may replace only its own output
PACKAGE = "scara"

#: Warnings of imports outside pdoc and scara that a build tolerates, as in pyproject.toml's
#: pytest ``filterwarnings``: (start of the message, category).
TOLERATED = (("zmq.eventloop.ioloop is deprecated", DeprecationWarning),)
#: Log records a build tolerates: (logger, start of the message). Matplotlib's first import
#: in a fresh environment logs this when its font cache takes over 5 s to build.
TOLERATED_LOGS = (("matplotlib.font_manager", "Matplotlib is building the font cache"),)

# ":class:`~scara.errors.InputError`": pdoc keeps the tilde (Sphinx's "show the last part"),
# which then shows and defeats the link; dropped, the full name is linked.
_TILDE_ROLE = re.compile(r"(:(?:py:)?[a-z]+:`)~")
# ":func:`scara.kinematics.pose`": the name a user imports (README) is the module in its layer
# (scara.model.kinematics), which is where the reference documents it and links to.
_REFERENCE = re.compile(r"(:(?:py:)?[a-z]+:`)(scara\.[\w.]+)")


def layered(docstring: str) -> str:
    """``docstring`` with the tilde of its references dropped and each ``scara.<name>`` of a
    reference written as the module of its layer (:data:`scara.MOVED`), so that pdoc links it."""
    import scara

    def where(m: re.Match[str]) -> str:
        return m.group(1) + (scara._target(m.group(2)) or m.group(2))

    return _REFERENCE.sub(where, _TILDE_ROLE.sub(r"\1", docstring))


def literal_blocks(docstring: str) -> str:
    """reStructuredText's literal blocks as fenced Markdown blocks, which pdoc highlights.

    A paragraph ending in ``::`` followed by an indented block: the ``::`` becomes ``:``
    (nothing after a space or alone on its line, as in reStructuredText) and the block a
    fenced block, ``pycon`` when it starts with ``>>>``. pdoc would print the ``::`` and set
    the block as plain, unhighlighted text.
    """
    lines = docstring.split("\n")
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        j = i + 1
        while j < len(lines) and not lines[j].strip():
            j += 1
        indent = len(line) - len(line.lstrip())
        if not (line.rstrip().endswith("::") and i + 1 < j < len(lines)):
            out.append(line)
            i += 1
            continue
        block_indent = len(lines[j]) - len(lines[j].lstrip())
        if block_indent <= indent:
            out.append(line)
            i += 1
            continue
        k = j
        while k < len(lines) and (
            not lines[k].strip() or len(lines[k]) - len(lines[k].lstrip()) >= block_indent
        ):
            k += 1
        while not lines[k - 1].strip():
            k -= 1
        head = line.rstrip()[:-2]
        head = head.rstrip() if head.endswith(" ") or not head.strip() else head + ":"
        pad = " " * indent
        lang = "pycon" if lines[j].lstrip().startswith(">>>") else ""
        if head.strip():
            out += [head, ""]
        out.append(f"{pad}```{lang}")
        out += [pad + row[block_indent:] if row.strip() else "" for row in lines[j:k]]
        out.append(f"{pad}```")
        i = k
    return "\n".join(out)


def summary(module: pdoc.doc.Module) -> Markup:
    """The first paragraph of a module's docstring as HTML, for the index page."""
    first = module.docstring.split("\n\n", 1)[0]
    html = str(to_html(convert(layered(first), "google", None))).strip()
    return Markup(html.removeprefix("<p>").removesuffix("</p>"))


def public_modules(package: str = PACKAGE) -> list[str]:
    """The package and its modules whose names have no ``_``-prefixed part, in walk order."""
    root = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(root.__path__, f"{package}."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return names


def module_specs(names: list[str]) -> list[str]:
    """The fewest of ``names`` that make pdoc document all of them, each once.

    pdoc follows a package's ``__all__`` to its submodules and lists a module given twice
    with a warning; a package whose ``__all__`` leaves submodules out (``scara``, for one,
    lists seven) needs them named as well.
    """
    specs: list[str] = []
    covered: set[str] = set()
    for name in names:
        if name not in covered:
            specs.append(name)
            covered.update(pdoc.extract.walk_specs([name]))
    return specs


def resolve_lazy_exports(package: str = PACKAGE) -> None:
    """Bind the names of ``package.__all__`` that its ``__getattr__`` loads on first use.

    pdoc looks names of ``__all__`` up in the module's ``__dict__`` and would otherwise warn
    that ``scara.Robot``, ``scara.load_robot`` and ``scara.data_path`` do not resolve.
    """
    module = importlib.import_module(package)
    for name in module.__all__:
        if name not in vars(module):
            setattr(module, name, getattr(module, name))


def fix_namedtuple_annotations(names: list[str]) -> None:
    """Give each NamedTuple's ``__new__`` its class's module (pdoc issue 765, open in 16.0).

    The generated ``__new__`` claims a module ``namedtuple_<Name>`` that does not exist, so
    pdoc resolves its string annotations (``np.ndarray`` under postponed annotations) in an
    empty namespace, warns, and prints the string.
    """
    for name in names:
        for obj in vars(importlib.import_module(name)).values():
            new = getattr(obj, "__new__", None)
            if (
                isinstance(obj, type)
                and issubclass(obj, tuple)
                and hasattr(obj, "_fields")
                and getattr(new, "__module__", "").startswith("namedtuple_")
            ):
                new.__module__ = obj.__module__


def _configure() -> None:
    pdoc.render.configure(
        docformat="google",
        math=False,  # no LaTeX in the docstrings; KaTeX/MathJax would need a CDN
        search=True,
        show_source=False,  # the source is in the repository; highlighting it took 2/3 of the build
        template_directory=TEMPLATES,
        footer_text=f"{PACKAGE} API reference",
    )
    env = pdoc.render.env
    env.filters["summary"] = summary
    to_markdown = env.filters["to_markdown"]
    if getattr(to_markdown, "scara_docstrings", False):
        return  # configured by an earlier build in this process

    @pass_context
    def scara_docstrings(context: Context, docstring: str) -> str:
        return to_markdown(context, literal_blocks(layered(docstring)))

    scara_docstrings.scara_docstrings = True  # type: ignore[attr-defined]
    env.filters["to_markdown"] = scara_docstrings


@contextmanager
def captured() -> Iterator[list[str]]:
    """Collect every warning and every log record at WARNING or above while building."""
    problems: list[str] = []

    class Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            message = record.getMessage()
            if not any(record.name == n and message.startswith(m) for n, m in TOLERATED_LOGS):
                problems.append(f"log {record.name} {record.levelname}: {message}")

    handler = Collect(logging.WARNING)
    root = logging.getLogger()
    root.addHandler(handler)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield problems
    finally:
        root.removeHandler(handler)
    for w in caught:
        message = str(w.message)
        if any(message.startswith(m) and issubclass(w.category, c) for m, c in TOLERATED):
            continue
        problems.append(f"{w.category.__name__} ({w.filename}:{w.lineno}): {message}")


def prepare_output(out: Path) -> None:
    """Empty ``out`` if a previous build wrote it; refuse any other non-empty folder."""
    if out.exists():
        if not out.is_dir():
            raise SystemExit(f"docs/build.py: {out} is a file, not a folder")
        if any(out.iterdir()):
            if not (out / MARKER).is_file():
                raise SystemExit(
                    f"docs/build.py: {out} is not empty and was not written by docs/build.py "
                    f"(no {MARKER}); give an empty or new folder"
                )
            shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("written by docs/build.py; replaced by the next build\n")


def build(out: Path = DEFAULT_OUT) -> list[str]:
    """Write the API reference into ``out``; return the warnings raised while building.

    Returns:
        One line per warning (of pdoc or of an import) or log record at WARNING or above,
        except those in :data:`TOLERATED` and :data:`TOLERATED_LOGS`; empty for a clean
        build.
    """
    out = Path(out)
    prepare_output(out)
    with captured() as problems:
        names = public_modules()
        resolve_lazy_exports()
        fix_namedtuple_annotations(names)
        _configure()
        pdoc.pdoc(*module_specs(names), output_directory=out)
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "out",
        nargs="?",
        type=Path,
        default=DEFAULT_OUT,
        help="output folder, replaced if a previous build wrote it (default: docs/api/)",
    )
    args = parser.parse_args(argv)
    sys.path.insert(0, str(DOCS.parent))  # the checkout beside this script, installed or not
    start = time.perf_counter()
    problems = build(args.out)
    for line in problems:
        print(f"warning: {line}", file=sys.stderr)
    pages = sum(1 for _ in args.out.rglob("*.html"))
    print(
        f"API reference: {pages} pages in {time.perf_counter() - start:.1f} s, "
        f"open {args.out / 'index.html'}"
    )
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
