"""A campaign killed and started again (scara.campaign.store), and what a sample changes in
a run: the initial-state offsets, the sensors' noise seed, the saturated-out status.

The campaign is the one of tests/test_campaign.py (4 samples of two runs on a 3 s path),
run through the command line as a user runs it.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest
from scara.campaign.runner import load_campaign, read_table, run_campaign, tasks
from scara.errors import OutputError

from tests.test_campaign import CAMPAIGN, STUDY, _files


def _cli(config, out, *extra, kill_after: int | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("SCARA_TEST_KILL_AFTER_BATCHES", None)
    if kill_after is not None:
        env["SCARA_TEST_KILL_AFTER_BATCHES"] = str(kill_after)
    cmd = [sys.executable, "-c", "from scara.cli import main; raise SystemExit(main())"]
    return subprocess.run([*cmd, "campaign", str(config), "--out", str(out), "--workers", "2",
                           "--quiet", *extra], env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The campaign run once without interruption (its table, read back from Parquet)."""
    root = tmp_path_factory.mktemp("whole")
    cfg = load_campaign(_files(root))
    run_campaign(cfg, root / "out", workers=2, report=False)
    return read_table(root / "out" / "runs.parquet")


def test_a_killed_campaign_resumes_with_each_pair_once(tmp_path, reference) -> None:
    """SIGKILL after 3 batch files (one row each): 3 of the 8 pairs are kept; started again
    on the same --out it computes the other 5 and its table is the uninterrupted one."""
    config = _files(tmp_path)
    out = tmp_path / "out"
    killed = _cli(config, out, kill_after=3)
    assert killed.returncode == -9, killed.stderr
    partial = tmp_path / ".scara-partial.out"
    batches = sorted((partial / "batches").glob("batch-*.parquet"))
    assert len(batches) == 3 and not out.exists()
    kept = [r for b in batches for r in read_table(b)]
    assert len(kept) == 3
    done = _cli(config, out)
    assert done.returncode == 0, done.stderr
    rows = read_table(out / "runs.parquet")
    pairs = [(r["sample"], r["run"]) for r in rows]
    assert len(pairs) == len(set(pairs)) == 8
    assert rows == reference
    assert not partial.exists() and (out / "summary.json").is_file()


#: when the Ctrl-C comes: (the campaign's samples, whether the moment has come given the
#: state of the run, :class:`_Run`, and how long after it [s] the signal goes). While the
#: workers start, the signal comes 0.25 s after both worker interpreters exist, inside their
#: start (some seconds: they import Dask); a worker it reached there once printed "Fatal
#: Python error: init_import_site" and a traceback.
MOMENTS = {
    "while the workers start": (40, lambda r: r.workers >= 2 and r.up == 0, 0.25),
    "just after the workers are up, before the first run finishes": (
        40,
        lambda r: r.up >= 2 and r.batches == 0,
        0.0,
    ),
    "while the runs go": (40, lambda r: r.batches >= 2, 0.0),
    "as the last rows come in": (6, lambda r: r.batches >= r.rows - 1, 0.0),
}


class _Run:
    """What a campaign started as process ``pid`` has done so far, seen from outside: every
    process it started (``seen``), its Dask worker interpreters (``workers``), those of them
    connected to the scheduler (``up``), its batch files (``batches``) of ``rows`` rows."""

    def __init__(self, pid: int, batches, rows: int) -> None:
        self.pid, self.folder, self.rows = pid, batches, rows
        self.seen: set[int] = set()
        self.workers = self.up = self.batches = 0

    def look(self) -> _Run:
        with contextlib.suppress(psutil.Error):
            kids = psutil.Process(self.pid).children(recursive=True)
            self.seen |= {k.pid for k in kids}
            workers = up = 0
            for k in kids:
                with contextlib.suppress(psutil.Error):
                    if "--multiprocessing-fork" in k.cmdline():  # spawned, not the tracker
                        workers += 1
                        up += any(c.status == "ESTABLISHED" for c in k.net_connections("tcp"))
            self.workers, self.up = workers, up
        self.batches = len(list(self.folder.glob("batch-*.parquet")))
        return self


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signal masks")
@pytest.mark.parametrize("moment", list(MOMENTS))
def test_ctrl_c_in_a_terminal_stops_a_campaign_with_one_line_and_no_process_left(
    tmp_path, moment
) -> None:
    """SIGINT to the campaign's whole process group, as a terminal's Ctrl-C sends it, at
    four moments of the run (the workers starting, the workers up before a first row, the
    runs under way, the last rows in, when the worst runs are gathered and the cluster
    closes): exit status 130 and on stderr the one line "scara: interrupted", no worker's
    traceback nor any record of Dask's under it; every process the campaign started gone
    within 10 s; the rows already written kept for a resume."""
    samples, come, wait = MOMENTS[moment]
    config = _files(tmp_path)
    out = tmp_path / "out"
    cmd = [sys.executable, "-c", "from scara.cli import entry; entry()", "campaign",
           str(config), "--out", str(out), "--workers", "2", "--samples", str(samples),
           "--quiet"]  # fmt: skip
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)  # fmt: skip
    batches = tmp_path / ".scara-partial.out" / "batches"
    run = _Run(p.pid, batches, 2 * samples)
    try:
        deadline, came = time.monotonic() + 300, False
        while time.monotonic() < deadline and p.poll() is None and not came:
            came = come(run.look())
            time.sleep(0.02)
        time.sleep(wait)
        run.look()
        if p.poll() is not None and p.returncode == 0:
            pytest.skip(f"the campaign ended before the signal {moment}")
        assert p.poll() is None, p.communicate()[1]
        assert came, f"the moment {moment!r} did not come within 300 s"
        assert run.workers >= 2, run.seen  # the two worker processes at least
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
        t0 = time.monotonic()
        while any(_running(pid) for pid in run.seen) and time.monotonic() - t0 < 10:
            time.sleep(0.05)
        assert [pid for pid in run.seen if _running(pid)] == []
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)
        p.wait()
    assert p.returncode == 130, err
    assert err.strip().splitlines() == ["scara: interrupted"], err
    if moment == "while the runs go":
        assert not out.exists()
        kept = [r for b in batches.glob("batch-*.parquet") for r in read_table(b)]
        assert 2 <= len(kept) < 80


def _running(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def test_resuming_another_campaign_is_refused_and_overwrite_starts_afresh(tmp_path) -> None:
    config = _files(tmp_path)
    out = tmp_path / "out"
    assert _cli(config, out, kill_after=2).returncode == -9
    other = _files(tmp_path, CAMPAIGN.replace("seed = 3", "seed = 4"))
    refused = _cli(other, out)
    assert refused.returncode == 2
    assert "interrupted campaign of another configuration" in refused.stderr
    assert refused.stderr.count("\n") == 1
    fresh = _cli(other, out, "--overwrite")
    assert fresh.returncode == 0, fresh.stderr
    rows = read_table(out / "runs.parquet")
    assert len(rows) == 8 and not (tmp_path / ".scara-partial.out").exists()
    again = _cli(other, out)  # a complete campaign is replaced only with --overwrite
    assert again.returncode == 2 and "--overwrite" in again.stderr


def test_the_initial_offset_and_the_noise_seed_of_a_sample_reach_the_run(tmp_path) -> None:
    """Sample i's q0_offset_k is the run's q(0) minus the reference's start (to 1e-15), and
    its noise_seed is the seed of the run's sensors; a run without sensors ignores it."""
    study = STUDY.replace(
        'controller = "pd_gravity"',
        'controller = "pd_gravity"\nsensors = { noise_std = [1e-4, 1e-4, 1e-5, 1e-4] }',
    )
    campaign = CAMPAIGN + (
        'q0_offset = { dist = "normal", mean = 0.0, std = 0.01 }\nnoise_seed = true\n'
    )
    cfg = load_campaign(_files(tmp_path, campaign, study))
    from scara.campaign.runner import _write_references

    _write_references(cfg, tmp_path / "clik")
    todo = tasks(cfg, tmp_path / "clik")
    seeds = set()
    for t in todo[:4]:  # samples 0 and 1, both runs
        p = dict(t.params)
        result = t.simulate()
        offset = np.array([p[f"q0_offset_{k}"] for k in range(1, 5)])
        start = t.task.parts()[2].q[0]
        assert np.abs(result.q[0] - start - offset).max() <= 1e-15
        if t.task.run.name == "pd":
            assert result.sensors["seed"] == int(p["noise_seed"])
            seeds.add(result.sensors["seed"])
        else:
            assert not result.sensors
    assert len(seeds) == 2


def test_a_run_at_its_torque_limit_too_long_is_saturated_out(tmp_path) -> None:
    """An 18 kg payload: the quill's motor (300 N) still holds the arm under PD control but
    is at its limit about 7 % of the time, above campaign.saturated_out = 5 %: that row is
    saturated-out, its metrics kept and its message naming the fraction; computed torque
    never reaches the limit there and its row is ok."""
    campaign = CAMPAIGN.replace("samples = 4", "samples = 1\nsaturated_out = 0.05").replace(
        'payload = { dist = "uniform", low = 0.0, high = 2.0 }', "payload = 18.0"
    )
    # the PD gains the premise was measured with (not the default bandwidth's, which fit
    # the arm and its 18 kg otherwise)
    study = STUDY.replace('controller = "pd_gravity"',
                          'controller = "pd_gravity"\ngains = { kp = 1000.0, kd = 200.0 }')  # fmt: skip
    cfg = load_campaign(_files(tmp_path, campaign, study))
    ct, pd = run_campaign(cfg, tmp_path / "out", workers=1, report=False)
    assert ct["status"] == "ok" and ct["saturated_fraction"] == 0.0, ct
    assert pd["status"] == "saturated-out" and pd["saturated_fraction"] > 0.05, pd
    assert f"{pd['saturated_fraction']:.0%} of the time (above 5%)" in pd["message"]
    assert np.isfinite(pd["rms_position_error_m"])


def test_a_campaign_refuses_an_output_folder_of_other_files(tmp_path) -> None:
    config = _files(tmp_path)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    cfg = load_campaign(config)
    with pytest.raises(OutputError, match="not a result of scara"):
        run_campaign(cfg, tmp_path / "mine", workers=1, report=False)
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize(
    "address", ["localhost:8786", "tcp://:8786", "tcp://host:port", "tcp://h:0"]
)
def test_a_malformed_scheduler_address_is_a_one_line_error(tmp_path, address) -> None:
    from scara.errors import InputError

    cfg = load_campaign(_files(tmp_path))
    with pytest.raises(InputError, match="PROTOCOL://HOST:PORT") as info:
        run_campaign(cfg, tmp_path / "out", scheduler=address)
    assert "\n" not in str(info.value) and not (tmp_path / "out").exists()


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path, monkeypatch) -> None:
    """A port where nothing listens: the campaign stops with an error naming the address
    (after the connection timeout, 2 s here); no output folder is made, and the partial
    folder holds no rows (a retry on the right address starts from there)."""
    import socket

    from scara.campaign import cluster
    from scara.errors import ScaraError

    monkeypatch.setattr(cluster, "SCHEDULER_TIMEOUT", 2.0)
    with socket.socket() as sock:  # a free port, closed again
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    cfg = load_campaign(_files(tmp_path))
    address = f"tcp://127.0.0.1:{port}"
    with pytest.raises(ScaraError, match=f"cannot reach the Dask scheduler {address}"):
        run_campaign(cfg, tmp_path / "out", scheduler=address)
    assert not (tmp_path / "out").exists()
    assert not list((tmp_path / ".scara-partial.out" / "batches").iterdir())


# --- the fingerprint a resume checks: everything the rows depend on ---------------------------


def _interrupted(cfg, out, rows: bool = True):
    """``out``'s partial folder as a killed campaign of ``cfg`` leaves it: its campaign.json
    and, with ``rows``, every row (computed here, in this process: no cluster)."""
    from scara.campaign.runner import _write_references
    from scara.campaign.store import Partial, campaign_key, campaign_parts

    parts = campaign_parts(cfg)
    partial, resumed = Partial.open(out, out.resolve(), campaign_key(cfg, parts), False,
                                    parts=parts)  # fmt: skip
    assert not resumed
    if rows:
        _write_references(cfg, partial.folder / "clik")
        for t in tasks(cfg, partial.folder / "clik"):
            partial.add(t())
        partial.flush()
    return partial.folder


@pytest.fixture()
def no_cluster(monkeypatch):
    """Any Dask cluster the campaign would start fails the test instead."""
    from scara.campaign import runner

    def refuse(*args, **kwargs):
        raise AssertionError("a Dask cluster was started")

    monkeypatch.setattr(runner, "_Cluster", refuse)


def _resume_cli(config, out, capfd) -> str:
    """``scara campaign CONFIG --out OUT`` in this process: exit status 2 and the one line."""
    from scara.cli import main

    rc = main(["campaign", str(config), "--out", str(out), "--samples", "1", "--quiet"])
    err = capfd.readouterr().err
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_an_unchanged_campaign_resumes_from_its_rows(tmp_path, no_cluster) -> None:
    """Every row in the partial folder and nothing changed: the resume computes nothing (no
    cluster starts), its table is those rows, and campaign.json recorded a hash per part."""
    import json

    cfg = load_campaign(_files(tmp_path), samples=1)
    folder = _interrupted(cfg, tmp_path / "out")
    meta = json.loads((folder / "campaign.json").read_text())
    assert {"version", "campaign", "study", "control", "plant", "sensors", "runs", "urdf",
            "path", "clik.second_order", "run.ct", "run.pd"} == set(meta["parts"])  # fmt: skip
    kept = read_table(next((folder / "batches").iterdir()))
    rows = run_campaign(load_campaign(_files(tmp_path), samples=1), tmp_path / "out",
                        report=False)  # fmt: skip
    assert rows == kept and read_table(tmp_path / "out" / "runs.parquet") == kept
    assert not folder.exists()


def test_a_resume_after_the_clik_gains_changed_is_refused_naming_them(
    tmp_path, capfd, no_cluster
) -> None:
    """The study file's [clik.second_order] gains (the reference the runs track) changed
    after the interruption: one line naming that table and how to go on; nothing computed,
    the partial folder left as it was."""
    config = _files(tmp_path)
    folder = _interrupted(load_campaign(config, samples=1), tmp_path / "out", rows=False)
    before = (folder / "campaign.json").read_text()
    _files(tmp_path, study=STUDY + "[clik.second_order]\nKP = 60.0\nKD = 150.0\n")
    err = _resume_cli(config, tmp_path / "out", capfd)
    assert "interrupted campaign of another configuration" in err, err
    assert "the study file's [clik.second_order] gains changed since it started" in err, err
    assert "--overwrite" in err and "a new --out" in err and "URDF" not in err, err
    assert (folder / "campaign.json").read_text() == before and not (tmp_path / "out").exists()


def test_a_resume_after_the_urdf_changed_is_refused_naming_it(tmp_path, capfd, no_cluster) -> None:
    """The study's URDF (a copy of the reference SCARA here) edited after the interruption:
    a link's mass from 25 to 26 kg. The refusal names the URDF."""
    from scara.robot import DEFAULT_URDF

    urdf = tmp_path / "arm.urdf"
    urdf.write_text(DEFAULT_URDF.read_text())
    config = _files(tmp_path, study='urdf = "arm.urdf"\n' + STUDY)
    _interrupted(load_campaign(config, samples=1), tmp_path / "out", rows=False)
    urdf.write_text(urdf.read_text().replace('<mass value="25.0"/>', '<mass value="26.0"/>', 1))
    err = _resume_cli(config, tmp_path / "out", capfd)
    assert f"the URDF {urdf} changed since it started" in err, err
    assert "clik" not in err, err


def test_a_report_stage_that_cannot_word_the_gains_does_not_poison_the_resume(
    tmp_path, monkeypatch, no_cluster
) -> None:
    """Two runs of one controller whose gains are lists that differ, 3 samples: the runs'
    labels are made before any run, and if run_labels cannot word them (it raised
    TypeError on such lists) the figures and report name the runs instead of crashing after
    every run was computed, which kept rows that crashed every resume again. The report and
    figures of a 3-sample campaign are written (a resume with every row: no cluster)."""
    from scara.campaign import runner

    study = STUDY.replace('controller = "computed_torque"', 'controller = "pd_gravity"\n'
                          'gains = { kp = [100, 100, 100, 100], kd = [20, 20, 20, 20] }').replace(
        'name = "pd"\ncontroller = "pd_gravity"', 'name = "pd"\ncontroller = "pd_gravity"\n'
        'gains = { kp = [200, 200, 200, 200], kd = [20, 20, 20, 20] }')  # fmt: skip
    cfg = load_campaign(_files(tmp_path, study=study), samples=3)
    _interrupted(cfg, tmp_path / "out")

    def old_run_labels(runs):
        raise TypeError("unsupported format string passed to list.__format__")

    monkeypatch.setattr(runner, "run_labels", old_run_labels)
    rows = run_campaign(cfg, tmp_path / "out", report=True)
    assert len(rows) == 6
    report = (tmp_path / "out" / "report.md").read_text()
    for run in ("ct", "pd"):  # the fallback label, as the report escapes it
        assert re.search(rf"PD control with gravity compensation \\?\({run}\\?\)", report)
    assert len(list((tmp_path / "out" / "figures").glob("*.png"))) >= 6
