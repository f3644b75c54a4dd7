"""Provenance: one package version, file digests, library versions, git state, date."""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numba
import numpy as np
import pinocchio as pin
import pytest
import scipy
from scara.robot import DEFAULT_URDF

import scara
from scara import provenance
from scara.cli import main

ROOT = Path(__file__).resolve().parent.parent
needs_git = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# --- one version ----------------------------------------------------------------------------


def test_installed_metadata_version_is_the_package_version() -> None:
    assert importlib.metadata.version("scara") == scara.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+", scara.__version__)


def test_pyproject_takes_the_version_from_the_package_and_states_none_of_its_own() -> None:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in meta["project"]
    assert "version" in meta["project"]["dynamic"]
    assert meta["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "scara.__version__"}


def test_version_option_prints_the_package_version(capsys) -> None:
    assert main(["--version"]) == 0
    captured = capsys.readouterr()
    assert (captured.out, captured.err) == (f"scara {scara.__version__}\n", "")


# --- the provenance object ------------------------------------------------------------------


def test_collect_records_each_file_with_its_digest_and_the_library_versions(tmp_path) -> None:
    study, path = tmp_path / "study.toml", tmp_path / "path.toml"
    study.write_text('[study]\npath = "path.toml"\n')
    path.write_text('name = "p"\n')
    before = datetime.now(timezone.utc).replace(microsecond=0)
    p = provenance.collect(DEFAULT_URDF, study, path)
    after = datetime.now(timezone.utc)
    assert p["scara"] == scara.__version__
    for key, file in (("urdf", DEFAULT_URDF), ("study_file", study), ("trajectory_file", path)):
        assert p[key] == {"path": str(Path(file).absolute()), "sha256": _sha256(file)}
    assert p["study_file"]["sha256"] != p["trajectory_file"]["sha256"]
    versions = {k: p[k] for k in ("python", "pinocchio", "numpy", "scipy", "numba")}
    assert versions == {
        "python": ".".join(map(str, sys.version_info[:3])),
        "pinocchio": pin.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
    }
    date = datetime.fromisoformat(p["date_utc"])
    assert date.utcoffset() == timedelta(0) and before <= date <= after
    json.dumps(p, allow_nan=False)  # strict JSON


def test_a_relative_path_is_recorded_absolute_and_a_link_is_kept_as_given(
    tmp_path, monkeypatch
) -> None:
    (tmp_path / "real.urdf").write_bytes(DEFAULT_URDF.read_bytes())
    (tmp_path / "link.urdf").symlink_to("real.urdf")
    monkeypatch.chdir(tmp_path)
    rec = provenance.file_record("link.urdf")
    assert rec == {"path": str(tmp_path / "link.urdf"), "sha256": _sha256(DEFAULT_URDF)}


# --- git state ------------------------------------------------------------------------------


def _git(top: Path, *args: str) -> str:
    env = {
        **os.environ,
        "GIT_AUTHOR_NAME": "t",
        "GIT_AUTHOR_EMAIL": "t@example.invalid",
        "GIT_COMMITTER_NAME": "t",
        "GIT_COMMITTER_EMAIL": "t@example.invalid",
    }
    cmd = ["git", "-c", "commit.gpgsign=false", "-c", "init.defaultBranch=main", "-C", str(top)]
    done = subprocess.run([*cmd, *args], env=env, capture_output=True, text=True, check=True)
    return done.stdout.strip()


@pytest.fixture()
def checkout(tmp_path) -> Path:
    """A git repository holding a package folder scara/ with one commit."""
    top = tmp_path / "repo"
    (top / "scara").mkdir(parents=True)
    (top / "scara" / "__init__.py").write_text('__version__ = "0"\n')
    _git(top, "init", "-q")
    _git(top, "add", "scara/__init__.py")
    _git(top, "commit", "-q", "-m", "one")
    return top


@needs_git
def test_git_state_of_a_checkout_is_its_commit_and_tracked_changes_make_it_dirty(
    checkout, capfd
) -> None:
    head = _git(checkout, "rev-parse", "HEAD")
    assert provenance.git_state(checkout / "scara") == ({"commit": head, "dirty": False}, "")
    (checkout / "untracked.txt").write_text("x")  # untracked files do not count
    assert provenance.git_state(checkout / "scara")[0] == {"commit": head, "dirty": False}
    (checkout / "scara" / "__init__.py").write_text('__version__ = "1"\n')
    assert provenance.git_state(checkout / "scara")[0] == {"commit": head, "dirty": True}
    assert capfd.readouterr() == ("", "")


@needs_git
def test_a_package_installed_inside_a_checkout_has_no_commit(checkout, capfd) -> None:
    """A wheel installed into the checkout's .venv is not the checkout's code."""
    installed = checkout / ".venv" / "lib" / "python3" / "site-packages" / "scara"
    installed.mkdir(parents=True)
    assert provenance.git_state(installed) == (
        None,
        "the package is not run from a git checkout (an installed copy)",
    )
    assert capfd.readouterr() == ("", "")


@needs_git
def test_a_repository_that_does_not_track_the_package_or_is_broken_has_no_commit(
    tmp_path, capfd
) -> None:
    other = tmp_path / "other"
    (other / "scara").mkdir(parents=True)
    (other / "scara" / "__init__.py").write_text("")
    _git(other, "init", "-q")
    assert provenance.git_state(other / "scara") == (None, f"{other} does not track the package")
    broken = tmp_path / "broken"
    shutil.copytree(other / "scara", broken / "scara")
    (broken / ".git").write_text("gitdir: nowhere\n")
    git, reason = provenance.git_state(broken / "scara")
    assert git is None and reason == f"git failed in {broken}: CalledProcessError"
    assert capfd.readouterr() == ("", "")  # git's complaints do not reach the user


def test_without_git_the_commit_is_null_with_its_reason_and_nothing_is_printed(
    tmp_path, monkeypatch, capfd
) -> None:
    (tmp_path / ".git").mkdir()
    (tmp_path / "scara").mkdir()
    monkeypatch.setenv("PATH", str(tmp_path / "no-bin"))
    assert provenance.git_state(tmp_path / "scara") == (None, "git is not installed")
    p = provenance.collect(DEFAULT_URDF, DEFAULT_URDF, DEFAULT_URDF)
    assert p["git"] is None and p["git_null_reason"]
    assert capfd.readouterr() == ("", "")


# --- in the study's summary and report ------------------------------------------------------


def test_summary_provenance_follows_the_study_files_and_the_checkout(short_study) -> None:
    out, summary, scenario = short_study
    on_disk = json.loads((out / "summary.json").read_text())
    p = on_disk["provenance"]
    assert p == summary["provenance"]
    assert p["urdf"] == {"path": str(DEFAULT_URDF), "sha256": _sha256(DEFAULT_URDF)}
    # a bare trajectory file is both the study file and the path
    assert (
        p["study_file"]
        == p["trajectory_file"]
        == {
            "path": str(scenario),
            "sha256": _sha256(scenario),
        }
    )
    if (ROOT / ".git").exists() and shutil.which("git"):
        assert p["git"]["commit"] == _git(ROOT, "rev-parse", "HEAD")
        assert isinstance(p["git"]["dirty"], bool)


def test_report_opens_with_the_provenance_table(short_study) -> None:
    out, summary, _ = short_study
    report = (out / "report.md").read_text()
    headings = [line for line in report.splitlines() if line.startswith("## ")]
    assert headings[0] == "## Provenance"
    first = report.split("## Provenance", 1)[1].split("\n## ", 1)[0]
    p = summary["provenance"]
    for value in (
        p["scara"],
        p["urdf"]["path"],
        p["urdf"]["sha256"],
        p["trajectory_file"]["sha256"],
        p["pinocchio"],
        p["numpy"],
        p["scipy"],
        p["numba"],
        p["python"],
        p["date_utc"],
    ):
        assert value in first
    assert '<h2 id="provenance">Provenance</h2>' in (out / "report.html").read_text()
