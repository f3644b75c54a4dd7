"""Installable anywhere: declared dependencies, shipped data, a non-editable install.

The dependency drift test (fast) proves that every third-party module ``scara/`` imports is
declared in ``pyproject.toml`` and that every declared dependency is used. The install test
(slow) builds the wheel the way ``pip install .`` does (an isolated build from a clean copy of
the checkout), installs it without dependencies into a new virtual environment, lets that
environment see the test environment's site-packages for the already installed dependencies
(so that pinocchio's wheels are not downloaded again), and runs ``scara`` from a folder outside
the checkout: the data files and the entry point then come from the wheel, and the drift test
covers the declared dependencies.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.metadata
import json
import os
import re
import shutil
import site
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from scara.errors import InputError
from scara.robot import DEFAULT_URDF

import scara
from scara import data

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "scara"
TIMEOUT = 300  # [s] per subprocess, far above the expected time: a hang fails, not blocks
METADATA_CALLS = {"files", "version", "distribution", "metadata", "requires"}


def _normalized(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()  # PEP 503


def _declared() -> set[str]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    names = set()
    for req in project["dependencies"]:
        m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", req)
        assert m, f"unreadable requirement {req!r}"
        names.add(_normalized(m.group(1)))
    return names


def _imports_and_metadata_uses() -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """Third-party top-level modules imported in scara/ and distributions named in metadata
    calls (``importlib.metadata.files("example-robot-data")``), each -> the files using it."""
    imports: dict[str, set[str]] = {}
    dists: dict[str, set[str]] = {}
    for f in sorted(PACKAGE.rglob("*.py")):
        rel = str(f.relative_to(ROOT))
        for node in ast.walk(ast.parse(f.read_text(), filename=rel)):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                names = []
            for n in names:
                top = n.split(".")[0]
                if top != "scara" and top not in sys.stdlib_module_names:
                    imports.setdefault(top, set()).add(rel)
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in METADATA_CALLS
                and "metadata" in ast.unparse(node.func.value)
                and node.args
                and isinstance(node.args[0], ast.Constant)
                and isinstance(node.args[0].value, str)
            ):
                dists.setdefault(_normalized(node.args[0].value), set()).add(rel)
    return imports, dists


@functools.cache
def _providers() -> dict[str, set[str]]:
    """Top-level module -> the installed distributions that provide it (normalized names)."""
    found = {m: set(d) for m, d in importlib.metadata.packages_distributions().items()}
    for dist in importlib.metadata.distributions():  # wheels that install under another prefix
        for f in dist.files or []:  # (pin: cmeel.prefix/lib/python3.X/site-packages/pinocchio)
            p = f.parts
            if len(p) > 3 and p[-3] == "site-packages" and p[-1] == "__init__.py":
                found.setdefault(p[-2], set()).add(dist.metadata["Name"])
    return {m: {_normalized(d) for d in ds} for m, ds in found.items()}


def _distributions_of(module: str) -> set[str]:
    """Installed distributions that provide the top-level ``module``."""
    return _providers().get(module, set())


def test_every_third_party_module_imported_in_scara_is_a_declared_dependency() -> None:
    imports, dists = _imports_and_metadata_uses()
    declared = _declared()
    assert "pinocchio" in imports and "lxml" in imports  # the scan sees the package's imports
    undeclared = {}
    for module, files in sorted(imports.items()):
        providers = _distributions_of(module) or {_normalized(module)}  # not installed: tomli
        if not providers & declared:
            undeclared[module] = (sorted(providers), sorted(files))
    for dist, files in sorted(dists.items()):
        if dist not in declared:
            undeclared[dist] = ([dist], sorted(files))
    assert undeclared == {}, f"imported but not in [project].dependencies: {undeclared}"


def test_every_declared_dependency_is_used_by_the_package() -> None:
    imports, dists = _imports_and_metadata_uses()
    used = set(dists)
    for module in imports:
        used |= _distributions_of(module) or {_normalized(module)}
    assert sorted(_declared() - used) == []


def test_the_checkout_paths_link_to_the_shipped_files() -> None:
    """robots/scara/ and scenarios/*.toml are links into scara/data: one file, two names."""
    for name in data.available():
        old = ROOT / name
        assert old.is_symlink(), f"{old} should be a relative link to scara/data/{name}"
        assert not Path(os.readlink(old)).is_absolute()
        assert old.resolve() == (PACKAGE / "data" / name).resolve()
    assert {"robots/scara/scara.urdf", "scenarios/seed_study.toml"} <= set(data.available())


def test_data_path_finds_shipped_files_and_lists_them_for_a_wrong_name() -> None:
    assert scara.data_path("robots/scara/scara.urdf") == DEFAULT_URDF
    assert scara.data_path("scenarios/seed_path.toml").read_text().startswith("# The seed")
    with pytest.raises(InputError, match="ships no data file .*scenarios/seed_path.toml"):
        scara.data_path("scenarios/no_such.toml")


# --- the non-editable install ---------------------------------------------------------------


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    done = subprocess.run(
        cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=TIMEOUT, check=False
    )
    assert done.returncode == 0, f"{cmd} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    return done.stdout


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["MPLBACKEND"] = "Agg"
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict[str, Path]:
    """A wheel built from a clean copy of the checkout, installed into a new venv."""
    root = tmp_path_factory.mktemp("install")
    src = root / "src"
    shutil.copytree(  # what the checkout holds, without caches, builds and environments
        ROOT,
        src,
        symlinks=True,
        ignore=shutil.ignore_patterns(
            ".git",
            ".venv",
            "venv",
            "results",
            "build",
            "dist",
            "__pycache__",
            "*.egg-info",
            ".*_cache",
            ".hypothesis",
            ".benchmarks",
            ".ipynb_checkpoints",
        ),
    )
    wheels = root / "wheels"
    env = _clean_env()
    pip = [sys.executable, "-m", "pip"]
    _run([*pip, "wheel", "--no-deps", "-q", "-w", str(wheels), str(src)], root, env)
    (wheel,) = wheels.glob("scara-*.whl")
    venv = root / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], root, env)
    python = venv / "bin" / "python"
    # pip of this environment installs into the venv (pip >= 22.3), before the venv sees
    # anything else: only the wheel's files land there.
    install = ["install", "--no-deps", "--no-index", "-q", str(wheel)]
    _run([*pip, "--python", str(python), *install], root, env)
    purelib = _run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], root, env
    ).strip()
    outer = site.getsitepackages() + ([site.getusersitepackages()] if site.ENABLE_USER_SITE else [])
    lines = [f"import site; site.addsitedir({d!r})" for d in outer if Path(d).is_dir()]
    (Path(purelib) / "_scara_test_dependencies.pth").write_text("\n".join(lines) + "\n")
    elsewhere = root / "elsewhere"  # the working folder: outside the checkout
    elsewhere.mkdir()
    return {"wheel": wheel, "venv": venv, "purelib": Path(purelib), "cwd": elsewhere}


@pytest.mark.slow
def test_wheel_ships_every_data_file_with_its_contents_not_a_link(installed) -> None:
    with zipfile.ZipFile(installed["wheel"]) as whl:
        infos = {i.filename: i for i in whl.infolist()}
        links = [n for n, i in infos.items() if stat.S_ISLNK(i.external_attr >> 16)]
        assert links == []
        for name in data.available():
            member = f"scara/data/{name}"
            assert member in infos, f"{member} missing from {installed['wheel'].name}"
            assert whl.read(member) == (PACKAGE / "data" / name).read_bytes(), member
        assert "scara/py.typed" in infos
        entry_points = whl.read(f"scara-{scara.__version__}.dist-info/entry_points.txt").decode()
    assert "scara = scara._entry:entry" in entry_points


@pytest.mark.slow
def test_installed_package_runs_the_study_from_a_folder_outside_the_checkout(installed) -> None:
    venv, cwd, env = installed["venv"], installed["cwd"], _clean_env()
    assert ROOT not in cwd.parents and ROOT not in venv.parents

    assert _run([str(venv / "bin" / "scara"), "--version"], cwd, env) == (
        f"scara {scara.__version__}\n"
    )
    probe = (
        "import importlib.metadata as m, json, scara; r = scara.load_robot(); "
        "print(json.dumps([scara.__file__, str(r.urdf_path), m.version('scara'), r.nq]))"
    )
    module, urdf, version, nq = json.loads(
        _run([str(venv / "bin" / "python"), "-c", probe], cwd, env)
    )
    assert Path(module).is_relative_to(installed["purelib"])  # the wheel's copy, not the checkout
    assert Path(urdf) == installed["purelib"] / "scara" / "data" / "robots" / "scara" / "scara.urdf"
    assert (version, nq) == (scara.__version__, 4)

    out = installed["cwd"].parent / "study"
    done = subprocess.run(
        [str(venv / "bin" / "scara"), "study", "--no-figures", "--quiet", "--out", str(out)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        check=False,
    )
    assert (done.returncode, done.stderr) == (0, "")
    summary = json.loads((out / "summary.json").read_text())
    prov = summary["provenance"]
    shipped = installed["purelib"] / "scara" / "data"
    assert prov["scara"] == scara.__version__
    assert prov["urdf"]["path"] == str(shipped / "robots" / "scara" / "scara.urdf")
    assert prov["study_file"]["path"] == str(shipped / "scenarios" / "seed_study.toml")
    assert prov["trajectory_file"]["path"] == str(shipped / "scenarios" / "seed_path.toml")
    for key, name in (
        ("urdf", data.URDF),
        ("study_file", data.SEED_STUDY),
        ("trajectory_file", data.SEED_PATH),
    ):
        assert (
            prov[key]["sha256"]
            == hashlib.sha256((PACKAGE / "data" / name).read_bytes()).hexdigest()
        )
    assert prov["git"] is None and "not run from a git checkout" in prov["git_null_reason"]
    from scara.study_config import CLIK_RUNS

    assert sorted(summary["clik"]) == sorted(CLIK_RUNS)  # a run per scheme, and the variant
    assert len(summary["control"]) >= 6
    assert not (out / "figures").exists() and (out / "control" / "adaptive.npz").is_file()

    # the installed package computes what the checkout computes on the same shipped data (one
    # scheme, the controllers' reference, keeps the test short)
    got = summary["clik"]["second_order"]
    traj = scara.trajectory.load(data.path(data.SEED_PATH))
    want = scara.clik.solve(
        scara.load_robot(), traj, "second_order", dt=summary["study"]["dt"], **got["gains"]
    ).metrics()
    for key in ("max_position_error_m", "rms_position_error_m", "max_orientation_error_rad"):
        assert got[key] == pytest.approx(want[key], rel=1e-9), key
