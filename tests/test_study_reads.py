"""Each input of a study is read once (issue 26, item 7): the study file and its path
scenario are parsed into one StudyConfig that the checks, the runs, the figures and the
report receive, and the identified URDF's writer reads and checks its source once."""

from __future__ import annotations

import hashlib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import SHORT_PATH

STUDY = """
[study]
name = "reads"
path = "short_path.toml"

[[runs]]
name = "robust"
controller = "robust"
gains = { kp = 50, kd = 150, rho = 10, eps = 0.005 }
"""


def _count_reads(monkeypatch) -> Counter:
    """Bytes read per file name (Path.read_bytes and provenance's digest of a file)."""
    from scara.apps import provenance

    reads: Counter = Counter()
    read_bytes, digest = Path.read_bytes, provenance.sha256

    def counted_read(self: Path) -> bytes:
        reads[self.name] += 1
        return read_bytes(self)

    def counted_digest(path) -> str:
        reads[Path(path).name] += 1
        return digest(path)

    monkeypatch.setattr(Path, "read_bytes", counted_read)
    monkeypatch.setattr(provenance, "sha256", counted_digest)
    return reads


@pytest.fixture()
def study_file(tmp_path: Path) -> Path:
    (tmp_path / "short_path.toml").write_text(SHORT_PATH)
    path = tmp_path / "study.toml"
    path.write_text(STUDY)
    return path


def test_load_study_reads_each_file_once_and_hands_on_the_built_path(study_file, monkeypatch):
    from scara.apps import study_runs
    from scara.apps.study_config import load_study

    reads = _count_reads(monkeypatch)
    cfg = load_study(study_file)
    assert reads["study.toml"] == 1 and reads["short_path.toml"] == 1
    assert reads["seed_study.toml"] == 1  # the schema and the defaults, read once
    # the scenario as read is what every task carries: no task reads the path file again
    tasks = [*study_runs.clik_tasks(cfg).values(), *study_runs.control_tasks(cfg, True).values()]
    assert tasks and all(t.trajectory is cfg.path_scenario for t in tasks)
    traj = cfg.path_trajectory()
    assert (
        traj is cfg.path_scenario.trajectory and study_runs._trajectory(tasks[0].trajectory) is traj
    )
    assert cfg.duration == traj.duration == 3.0
    # the digests are of the bytes that were read (computed here independently)
    for key, path in (("study_file", study_file), ("trajectory_file", cfg.path_file)):
        assert cfg.sha256[key] == hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_the_seed_study_is_read_once_though_it_is_also_the_schema(monkeypatch):
    from scara.apps.study_config import load_study

    reads = _count_reads(monkeypatch)
    cfg = load_study()
    assert reads["seed_study.toml"] == 1 and reads["seed_path.toml"] == 1
    assert [r.name for r in cfg.runs][:3] == ["robust_eps_0.005", "robust_eps_0.001",
                                              "robust_eps_0.01"]  # fmt: skip


def test_a_bare_trajectory_scenario_is_read_once_for_both_roles(tmp_path, monkeypatch):
    from scara.apps.study_config import load_study
    from scara.motion.trajectory import load as load_trajectory

    path = tmp_path / "bare.toml"
    path.write_text(SHORT_PATH)
    reads = _count_reads(monkeypatch)
    cfg = load_study(path)
    assert reads["bare.toml"] == 1
    truth = load_trajectory(path)  # built again here, from the file: the same path
    t = np.linspace(0.0, truth.duration, 31)
    np.testing.assert_array_equal(cfg.path_trajectory().sample(t).x, truth.sample(t).x)


def test_a_pickled_scenario_builds_its_path_from_its_table_not_the_file(study_file, monkeypatch):
    """A task's path sent to a worker is the table (a few hundred bytes), built there without
    reading the file (here: deleted first), to the same samples as the path read here."""
    import pickle

    from scara.apps.study_config import load_study
    from scara.motion.trajectory import scenario

    cfg = load_study(study_file)
    blob = pickle.dumps(cfg.path_scenario)
    assert len(blob) < 2000
    (study_file.parent / "short_path.toml").unlink()
    monkeypatch.setattr(scenario, "_BUILT", {})  # as in a fresh worker process
    there = pickle.loads(blob)
    assert there == cfg.path_scenario
    t = np.linspace(0.0, 3.0, 41)
    here = cfg.path_trajectory().sample(t)
    for key in ("x", "xdot", "xddot"):
        np.testing.assert_array_equal(getattr(there.trajectory.sample(t), key), getattr(here, key))


@pytest.mark.slow
@pytest.mark.parametrize("jobs", [1, 2])
def test_a_whole_study_reads_its_study_and_path_files_once(study_file, tmp_path, monkeypatch,
                                                           jobs):  # fmt: skip
    """The whole study (report included, without figures): one read of each, the checks,
    the CLIK and controller runs, the trajectory stage, the report and the provenance
    included; the provenance's digests are the files' (computed here)."""
    from scara.apps.study import run_study

    reads = _count_reads(monkeypatch)
    summary = run_study(study_file, out=tmp_path / "out", figures=False, progress=False,
                        jobs=jobs)  # fmt: skip
    assert reads["study.toml"] == 1 and reads["short_path.toml"] == 1, reads
    prov = summary["provenance"]
    for key, path in (
        ("study_file", study_file),
        ("trajectory_file", tmp_path / "short_path.toml"),
    ):
        assert prov[key]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()


def test_write_urdf_reads_and_checks_its_source_once(tmp_path, monkeypatch):
    """The identified URDF's writer parses the source once for its document and its fixed
    parts; the nominal parameters written back load as the nominal arm (to 1e-9)."""
    import scara
    from scara.model import dynamics as dyn
    from scara.model import urdf
    from scara.motion.identification import consistency

    arm = scara.load_robot()
    calls = Counter()
    read = urdf.read_urdf

    def counted(path):
        calls[Path(path).name] += 1
        return read(path)

    monkeypatch.setattr(urdf, "read_urdf", counted)
    out = consistency.write_urdf(arm, dyn.parameters(arm), tmp_path / "same.urdf")
    assert calls["scara.urdf"] == 1, calls
    monkeypatch.undo()
    back = scara.load_robot(out)
    np.testing.assert_allclose(dyn.parameters(back), dyn.parameters(arm), rtol=1e-9, atol=1e-12)
