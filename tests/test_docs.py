"""The API reference (``python docs/build.py``): it builds without a warning, its pages hold
what the docstrings say and load nothing from the network, and the module examples pass as
doctests."""

from __future__ import annotations

import doctest
import html
import importlib
import importlib.util
import json
import logging
import re
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("docs_build", ROOT / "docs" / "build.py")
assert _spec is not None and _spec.loader is not None
build = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(build)

#: The modules that open with an ``Example::`` of doctests.
EXAMPLE_MODULES = (
    "scara.robot",
    "scara.kinematics",
    "scara.manipulability",
    "scara.dynamics",
    "scara.trajectory",
    "scara.clik",
    "scara.control",
    "scara.simulation",
    "scara.plant",
    "scara.sensors",
    "scara.campaign",
    "scara.identification",
)
#: Module pages whose contents are checked beyond the index.
PAGES = ("scara", "scara.kinematics", "scara.clik", "scara.control.robust", "scara.identification")


def _layered(name: str) -> str:
    """The module a public name of the README is, in its layer (``scara.kinematics`` ->
    ``scara.model.kinematics``): the reference documents each module once, where it lives."""
    return importlib.import_module(name).__name__


EXAMPLE_MODULES = tuple(_layered(m) for m in EXAMPLE_MODULES)
PAGES = tuple(_layered(m) for m in PAGES)


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, list[str]]:
    """The reference built into a fresh folder, and the warnings of the build."""
    out = tmp_path_factory.mktemp("api")
    problems = build.build(out)
    return out, problems


def page(out: Path, module: str) -> Path:
    return out / (module.replace(".", "/") + ".html")


def text_of(path: Path) -> str:
    """The page's text: tags removed, entities decoded, whitespace collapsed."""
    raw = re.sub(r"<script.*?</script>|<style.*?</style>", " ", path.read_text(), flags=re.S)
    return " ".join(html.unescape(re.sub(r"<[^>]+>", " ", raw)).split())


def first_line(module: str) -> str:
    """The first docstring line as pdoc shows it: roles and code marks removed."""
    line = (importlib.import_module(module).__doc__ or "").strip().splitlines()[0]
    line = build.layered(line)  # a reference names the module of its layer
    line = re.sub(r":(?:func|meth):`~?([^`]+)`", r"\1()", line)
    line = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", line).replace("`", "")
    return " ".join(line.split())


def squashed(text: str) -> str:
    """Spaces removed, so that tags splitting ``foo()`` into ``foo ( )`` do not matter."""
    return "".join(text.split())


def test_the_reference_builds_without_a_warning(built) -> None:
    out, problems = built
    assert problems == [], "\n".join(problems)
    assert (out / "index.html").is_file() and (out / "search.js").is_file()


def test_a_warning_or_a_log_record_during_the_build_is_reported() -> None:
    with build.captured() as problems:
        warnings.warn("pdoc could not parse something", UserWarning, stacklevel=1)
        logging.getLogger("pdoc").warning("a logged warning")
        warnings.warn(
            "zmq.eventloop.ioloop is deprecated in pyzmq 17", DeprecationWarning, stacklevel=1
        )
    assert len(problems) == 2, problems  # the tolerated zmq deprecation is left out
    assert any("UserWarning" in p and "could not parse something" in p for p in problems)
    assert any("log pdoc WARNING: a logged warning" in p for p in problems)


def test_every_public_module_has_a_page(built) -> None:
    out, _ = built
    modules = build.public_modules()
    expected = {"scara.model.robot", "scara.motion.trajectory.timing"}
    assert expected | {"scara.apps.identification.pipeline"} <= set(modules)
    missing = [m for m in modules if not page(out, m).is_file()]
    assert missing == []
    assert not any(part.startswith("_") for m in modules for part in m.split("."))


def test_the_index_lists_every_module_with_its_first_docstring_line(built) -> None:
    out, _ = built
    index = (out / "index.html").read_text()
    text = squashed(text_of(out / "index.html"))
    for module in build.public_modules():
        assert f'href="{module.replace(".", "/")}.html"' in index, module
        assert squashed(first_line(module)) in text, module


@pytest.mark.parametrize("module", PAGES)
def test_a_module_page_shows_its_docstring(built, module: str) -> None:
    out, _ = built
    assert squashed(first_line(module)) in squashed(text_of(page(out, module)))


def test_the_package_page_links_every_submodule_not_only_those_in_all(built) -> None:
    out, _ = built
    scara_page = page(out, "scara").read_text()
    children = [m for m in build.public_modules() if m.count(".") == 1]
    assert "scara.model" in children
    assert "model" not in importlib.import_module("scara").__all__  # pdoc alone would miss it
    for child in children:
        assert f'href="scara/{child.split(".")[1]}.html"' in scara_page, child
    assert 'href="index.html"' in scara_page  # back to the module list


def test_lazy_exports_resolve_to_their_definitions(built) -> None:
    out, _ = built
    scara_page = page(out, "scara").read_text()
    assert 'id="load_robot"' in scara_page and 'id="Robot"' in scara_page


def test_examples_render_as_highlighted_doctests_without_the_literal_marker(built) -> None:
    out, _ = built
    for module in EXAMPLE_MODULES:
        text = page(out, module).read_text()
        assert '<span class="gp">&gt;&gt;&gt; </span>' in text, module
        assert "Example::" not in text, module


def test_references_are_linked_without_sphinx_tildes(built) -> None:
    out, _ = built
    kinematics = page(out, "scara.model.kinematics").read_text()
    assert '<a href="../core/errors.html#InputError">scara.core.errors.InputError</a>' in kinematics
    assert "~scara." not in kinematics


def test_pages_load_nothing_from_the_network(built) -> None:
    """No math renderer or font from a CDN: the pages read the same offline."""
    out, _ = built
    for path in out.rglob("*.html"):
        remote = re.findall(
            r'<(?:script|link|img)[^>]*(?:src|href)="(?:https?:)?//', path.read_text()
        )
        assert remote == [], path


def test_no_page_holds_latex_that_would_need_a_math_renderer(built) -> None:
    """Formulas are written as text and code; LaTeX (``:math:``, ``\\(``) would show raw."""
    out, _ = built
    for path in out.rglob("*.html"):
        text = text_of(path)
        assert "\\(" not in text and ":math:" not in text, path


def test_a_rebuild_replaces_its_own_output_and_refuses_other_folders(tmp_path: Path) -> None:
    other = tmp_path / "notes"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    with pytest.raises(SystemExit, match="not written by docs/build.py"):
        build.prepare_output(other)
    assert (other / "keep.txt").read_text() == "mine"
    out = tmp_path / "api"
    build.prepare_output(out)
    (out / "stale.html").write_text("from an older build")
    build.prepare_output(out)
    assert sorted(p.name for p in out.iterdir()) == [build.MARKER]


def test_literal_blocks_become_fenced_blocks() -> None:
    text = "Example::\n\n    >>> 1 + 1\n    2\n\nAfter, e.g. ::\n\n    key = 1\n\nEnd."
    assert build.literal_blocks(text) == (
        "Example:\n\n```pycon\n>>> 1 + 1\n2\n```\n\nAfter, e.g.\n\n```\nkey = 1\n```\n\nEnd."
    )


@pytest.mark.parametrize("name", EXAMPLE_MODULES)
def test_module_example_passes_as_a_doctest(name: str) -> None:
    module = importlib.import_module(name)
    docstring = module.__doc__ or ""
    assert docstring.split("\n\n")[1] == "Example::", "the example follows the one-line summary"
    examples = doctest.DocTestParser().get_examples(docstring)
    assert len(examples) >= 3, "a short example: an import, a call and its output"
    # globs={}: each example imports what it uses, as a reader's session would
    result = doctest.testmod(
        module, globs={}, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    )
    assert result.failed == 0
    assert result.attempted >= len(examples)


IMPORT_ALL = """
import importlib, json, pkgutil, threading, psutil, scara
import matplotlib.font_manager  # a fresh environment builds its font cache here, in a thread
before = {t.ident for t in threading.enumerate()}
names = ["scara"] + [m.name for m in pkgutil.walk_packages(scara.__path__, "scara.")]
for name in names:
    importlib.import_module(name)
me = psutil.Process()
connections = me.net_connections if hasattr(me, "net_connections") else me.connections  # < 6
print(json.dumps({
    "modules": len(names),
    "threads": [t.name for t in threading.enumerate() if t.ident not in before],
    "children": [p.pid for p in me.children(recursive=True)],
    "sockets": [str(c.laddr) for c in connections("inet")],
}))
"""


def test_importing_every_module_starts_nothing_and_prints_nothing(tmp_path: Path) -> None:
    """pdoc imports every module: none may start a server, a thread or a process."""
    done = subprocess.run(
        [sys.executable, "-c", IMPORT_ALL],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    *printed, last = done.stdout.splitlines()
    report = json.loads(last)
    assert printed == []
    assert [line for line in done.stderr.splitlines() if "font cache" not in line] == []
    assert report["modules"] > 60
    assert report["threads"] == [] and report["children"] == [] and report["sockets"] == []
    assert list(tmp_path.iterdir()) == []  # no file written in the working folder
