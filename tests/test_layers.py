"""The package's layers, read from its own source with ``ast``: every import (at module level
and inside functions alike) goes to the same layer or one below, no module imports the
package root, there is no import cycle, no module is over 500 lines, and the model and
motion layers import no figure, report, viewer, cluster or table library.

Layers, from the bottom (README, "Layout"): ``scara.core``, ``scara.model``,
``scara.motion``, ``scara.views``, ``scara.apps``, ``scara.cli`` (with ``scara._entry``).
``scara.data`` (the shipped files) counts as the foundation. The package root, ``scara``,
is the facade above them all: it re-exports, and nothing imports it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "scara"
LAYERS = ("core", "model", "motion", "views", "apps", "cli")
FOUNDATION = {"data": "core"}  # top-level names that belong to a layer without its folder
TOP = {"cli": "cli", "_entry": "cli"}
MAX_LINES = 500
#: third-party libraries that only the presentation and the applications may import
HEAVY = ("matplotlib", "markdown", "meshcat", "dask", "distributed", "pyarrow")


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def layer(module: str) -> str:
    """The layer of a package module (``scara.motion.control.robust`` -> ``motion``)."""
    parts = module.split(".")
    if len(parts) == 1:
        return "root"
    head = parts[1]
    if head in LAYERS:
        return head
    if head in FOUNDATION:
        return FOUNDATION[head]
    if head in TOP:
        return TOP[head]
    raise AssertionError(f"{module}: in no layer; put it in one of {', '.join(LAYERS)}")


def _target(module: str, node: ast.ImportFrom | ast.Import, alias: ast.alias) -> str:
    """The module an import names (``from .x import y``: ``<package>.x.y`` if that is a module,
    else ``<package>.x``)."""
    if isinstance(node, ast.Import):
        return alias.name
    base = node.module or ""
    if node.level:
        package = module.split(".")
        if MODULES[module].name != "__init__.py":
            package = package[:-1]
        package = package[: len(package) - node.level + 1]
        base = ".".join([*package, *([base] if base else [])])
    full = f"{base}.{alias.name}"
    return full if full in MODULES else base


def imports(module: str) -> list[tuple[int, str]]:
    """(line, imported name) of every import in ``module``, nested ones included."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            for alias in node.names:
                out.append((node.lineno, _target(module, node, alias)))
    return out


def _package_target(name: str) -> str | None:
    """The package module ``name`` resolves to (its longest module prefix), or None."""
    if name != "scara" and not name.startswith("scara."):
        return None
    while name not in MODULES:
        name = name.rpartition(".")[0]
    return name


def graph() -> dict[str, dict[str, int]]:
    """module -> {imported package module: first line}."""
    out: dict[str, dict[str, int]] = {}
    for module in MODULES:
        edges: dict[str, int] = {}
        for line, name in imports(module):
            target = _package_target(name)
            if target is not None and target != module:
                edges.setdefault(target, line)
        out[module] = edges
    return out


def cycles(g: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in g:
        if v not in index:
            visit(v)
    return found


def _where(module: str, line: int) -> str:
    return f"{MODULES[module].relative_to(PACKAGE.parent)}:{line}"


def test_every_module_is_in_a_layer() -> None:
    for module in MODULES:
        layer(module)


def test_no_import_goes_up_a_layer_or_to_the_package_root() -> None:
    bad = []
    for module, edges in graph().items():
        if module == "scara":
            continue
        rank = LAYERS.index(layer(module))
        for target, line in edges.items():
            if target == "scara":
                bad.append(f"{_where(module, line)}: imports the package root (the facade)")
            elif LAYERS.index(layer(target)) > rank:
                bad.append(
                    f"{_where(module, line)}: {module} ({layer(module)}) imports {target} "
                    f"({layer(target)}), a layer above it"
                )
    assert not bad, "\n".join(bad)


def test_the_model_and_motion_layers_import_no_figure_report_viewer_or_cluster() -> None:
    bad = []
    for module in MODULES:
        if module == "scara" or layer(module) not in ("core", "model", "motion"):
            continue
        for line, name in imports(module):
            if name.split(".")[0] in HEAVY:
                bad.append(f"{_where(module, line)}: {module} imports {name}")
    assert not bad, "\n".join(bad)


def test_there_is_no_import_cycle() -> None:
    g = graph()
    found = cycles(g)
    lines = []
    for comp in found:
        edges = [f"{_where(a, g[a][b])}: {a} -> {b}" for a in comp for b in g[a] if b in comp]
        lines.append(f"cycle of {len(comp)} modules: " + "; ".join(edges))
    assert not found, "\n".join(lines)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_is_over_500_lines(module: str) -> None:
    n = len(MODULES[module].read_text(encoding="utf-8").splitlines())
    assert n <= MAX_LINES, f"{MODULES[module].relative_to(PACKAGE.parent)}: {n} lines"


def test_the_checks_see_what_they_look_for(tmp_path) -> None:
    """The finder is not blind: it reads a nested import, resolves relative imports and finds
    a planted cycle."""
    g = {"a": {"b": 1}, "b": {"c": 2}, "c": {"a": 3}, "d": {"a": 4}}
    assert cycles(g) == [["a", "b", "c"]]
    # nested imports count: the CLI imports the applications inside its functions
    assert any(name.startswith("scara.apps") for _, name in imports("scara.cli.study"))
    assert layer("scara.motion.control.robust") == "motion" and layer("scara.data") == "core"
