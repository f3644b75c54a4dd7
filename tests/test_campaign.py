"""The campaign runner on Dask (scara.campaign.runner): reproducible tables, percentiles
recomputed from the table, failed runs as rows, bad configs as one-line errors.

Each campaign here is 4 samples of two runs on a 3 s path (a LocalCluster of processes on
127.0.0.1 starts in a few seconds), so the whole file takes about half a minute.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from scara.campaign.runner import PERCENTILES, load_campaign, run_campaign, summarise
from scara.errors import ScenarioError

from tests.conftest import SHORT_PATH

STUDY = """
[study]
path = "short.toml"
[[runs]]
name = "ct"
controller = "computed_torque"
[[runs]]
name = "pd"
controller = "pd_gravity"
"""
CAMPAIGN = """
[campaign]
study = "study.toml"
samples = 4
seed = 3
[uncertainty]
mass_scale = { dist = "truncnormal", mean = 1.0, std = 0.1, low = 0.7, high = 1.3 }
payload = { dist = "uniform", low = 0.0, high = 2.0 }
"""


def _files(tmp_path, campaign: str = CAMPAIGN, study: str = STUDY):
    (tmp_path / "short.toml").write_text(SHORT_PATH)
    (tmp_path / "study.toml").write_text(study)
    (tmp_path / "camp.toml").write_text(campaign)
    return tmp_path / "camp.toml"


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    """The same campaign with 1 and with 2 local workers."""
    root = tmp_path_factory.mktemp("campaign")
    cfg = load_campaign(_files(root))
    out = {}
    for workers in (1, 2):
        out[workers] = run_campaign(cfg, root / f"w{workers}", workers=workers, report=False)
    return cfg, out


def test_the_table_does_not_depend_on_the_number_of_workers(tables) -> None:
    cfg, out = tables
    assert len(out[1]) == cfg.samples * len(cfg.runs) == 8
    assert out[1] == out[2]
    assert all(r["status"] == "ok" for r in out[1])
    masses = {r["sample"]: r["mass_scale"] for r in out[1]}
    assert len(set(masses.values())) == 4 and all(0.7 <= m <= 1.3 for m in masses.values())


def test_the_summary_percentiles_are_those_of_the_table(tables) -> None:
    cfg, out = tables
    summary = summarise(cfg, out[1])
    for run in ("ct", "pd"):
        values = [r["rms_position_error_m"] for r in out[1] if r["run"] == run]
        got = summary[run]["rms_position_error_m"]
        # 4 samples support the median only (p5 and p95 need 20, p99 100: scara.core.stats)
        assert got["p50"] == pytest.approx(float(np.median(values)), rel=1e-12)
        assert not {f"p{p}" for p in PERCENTILES if p != 50} & set(got)
        assert got["min"] == min(values) and got["max"] == got["worst"] == max(values)
        assert got["n"] == 4 and summary[run]["samples"] == 4


def test_a_run_that_diverges_is_a_row_not_a_crash(tmp_path) -> None:
    """A 500 kg payload: 4.9 kN on a quill whose motor saturates at 300 N; the quill falls
    far beyond its limit and the simulator stops the run. The row says diverged and why."""
    campaign = CAMPAIGN.replace("samples = 4", "samples = 1").replace(
        'payload = { dist = "uniform", low = 0.0, high = 2.0 }', "payload = 500.0"
    )
    cfg = load_campaign(_files(tmp_path, campaign))
    rows = run_campaign(cfg, tmp_path / "out", workers=1, report=False)
    for row in rows:
        assert row["status"] == "diverged", row
        assert f"run '{row['run']}'" in row["message"] and "far beyond its limits" in row["message"]


@pytest.mark.parametrize(
    "campaign, message",
    [
        ("[campaign]\nsamples = 3", r"must name its study file"),
        ('[campaign]\nstudy = "study.toml"\nsamples = 0', r"campaign.samples must be a whole"),
        ('[campaign]\nstudy = "study.toml"\nruns = ["nope"]', r"no run 'nope' in .*runs: ct, pd"),
        ('[campaign]\nstudy = "study.toml"\ncolour = 1', r"unknown key 'campaign.colour'"),
        ('[campaign]\nstudy = "study.toml"\n[uncertainty]\npayload = { dist = "beta" }', "beta"),
        ('[campaign]\nstudy = "study.toml"\n[bogus]\nx = 1', r"unknown key 'bogus'"),
        (
            '[campaign]\nstudy = "study.toml"\n[uncertainty]\npayload = { dist = "uniform", '
            "low = -1.0, high = 2.0 }",
            r"uncertainty.payload: must stay >= 0",
        ),
        (
            '[campaign]\nstudy = "study.toml"\n[uncertainty]\nmass_scale = { dist = "normal", '
            "mean = 1.0, std = 0.1 }",
            r"mass_scale: must stay > 0.*truncnormal",
        ),
        ('[campaign]\nstudy = "study.toml"\nsaturated_out = 2', r"saturated_out must be a fr"),
        ('[campaign]\nstudy = "missing.toml"', r"missing.toml"),
    ],
)
def test_bad_campaign_files_are_one_line_errors(tmp_path, campaign, message) -> None:
    with pytest.raises(ScenarioError, match=message) as info:
        load_campaign(_files(tmp_path, campaign))
    assert "\n" not in str(info.value)


def test_the_worst_sample_of_each_run_is_kept_as_a_run_file(tables) -> None:
    """work/worst/<run>.npz is the sample with the largest RMS error, as a worker ran it:
    its metric is that row's (to 1e-12), it loads as a normal run file, and it records the
    sampled plant (scara.estimates.plant_of rebuilds its masses to 1e-12)."""
    from pathlib import Path

    from scara.campaign.uncertainty import perturbed_plant
    from scara.estimates import plant_of
    from scara.robot import load_robot
    from scara.simulation import SimResult

    cfg, out = tables
    root = Path(cfg.source).parent / "w1"  # the fixture's campaign with 1 worker
    for run in ("ct", "pd"):
        rows = [r for r in out[1] if r["run"] == run]
        worst = max(rows, key=lambda r: r["rms_position_error_m"])
        saved = SimResult.load(root / "worst" / f"{run}.npz")
        got = saved.metrics()["rms_position_error_m"]
        assert got == pytest.approx(worst["rms_position_error_m"], rel=1e-12)
        sample = {k: worst[k] for k in ("mass_scale", "payload_kg")}
        expected = perturbed_plant(load_robot(payload=cfg.runs[0].payload), sample)
        rebuilt = plant_of(saved)
        for a, b in zip(rebuilt.model.inertias, expected.model.inertias):
            assert a.mass == pytest.approx(b.mass, rel=1e-12, abs=1e-12)


def test_the_worst_runs_come_from_the_workers_not_a_second_run(tmp_path, monkeypatch) -> None:
    """In a campaign that is not resumed every worst run is the one a worker kept: running a
    sample again in the client (SampleTask.simulate, patched here to fail) never happens."""
    from scara.campaign import runner

    def no_rerun(self):
        raise AssertionError("the client ran a sample again")

    monkeypatch.setattr(runner.SampleTask, "simulate", no_rerun)
    cfg = load_campaign(_files(tmp_path))
    run_campaign(cfg, tmp_path / "out", workers=2, report=False)
    assert sorted(p.name for p in (tmp_path / "out" / "worst").iterdir()) == ["ct.npz", "pd.npz"]


def test_the_workers_write_the_worst_runs_themselves(tmp_path, caplog) -> None:
    """The worst runs are saved by the workers that hold them, into the campaign's folder:
    no run comes back to the client (the fallback's log line never appears)."""
    import logging

    caplog.set_level(logging.INFO, logger="scara")
    cfg = load_campaign(_files(tmp_path))
    run_campaign(cfg, tmp_path / "out", workers=2, report=False)
    assert sorted(p.name for p in (tmp_path / "out" / "worst").iterdir()) == ["ct.npz", "pd.npz"]
    assert not [r for r in caplog.records if "could not write the worst runs" in r.message]


def test_a_worker_that_cannot_write_the_folder_sends_its_worst_runs(tmp_path, monkeypatch,
                                                                       caplog) -> None:  # fmt: skip
    """A worker whose save fails (patched: an in-process cluster on 127.0.0.1, whose worker
    shares this module) sends the run instead, and the client saves it: the same run files,
    each the worst row's (RMS error to 1e-12), and the fallback logged."""
    import logging

    from distributed import LocalCluster
    from scara.campaign import runner, worst
    from scara.simulation import SimResult

    def cannot_write(key, wanted):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(worst, "_save_kept", cannot_write)
    caplog.set_level(logging.INFO, logger="scara")
    cfg = load_campaign(_files(tmp_path))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      host="127.0.0.1", dashboard_address=None) as cluster:  # fmt: skip
        rows = run_campaign(cfg, tmp_path / "out", scheduler=cluster.scheduler_address,
                            report=False)  # fmt: skip
    assert [r for r in caplog.records if "could not write the worst runs" in r.message]
    for run in ("ct", "pd"):
        worst = max((r for r in rows if r["run"] == run), key=lambda r: r["rms_position_error_m"])
        saved = SimResult.load(tmp_path / "out" / "worst" / f"{run}.npz")
        got = saved.metrics()["rms_position_error_m"]
        assert got == pytest.approx(worst["rms_position_error_m"], rel=1e-12)
    assert not runner._WORST  # nothing left behind in the (in-process) worker


@pytest.mark.slow
def test_an_external_cluster_gives_the_same_table(tables, tmp_path) -> None:
    """`dask scheduler` and `dask worker` started here as subprocesses on 127.0.0.1 (and
    stopped by their ids): the campaign on that scheduler gives the table of the local one."""
    import socket
    import subprocess
    import sys
    import time

    cfg, out = tables
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", "127.0.0.1:0"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # the scheduler listens
            with socket.socket() as sock:
                if sock.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        worker = [sys.executable, "-m", "distributed.cli.dask_worker", address,
                  "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                  "--dashboard-address", "127.0.0.1:0"]  # fmt: skip
        procs.append(subprocess.Popen(worker, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))  # fmt: skip
        rows = run_campaign(cfg, tmp_path / "out", scheduler=address, report=False)
        assert rows == out[1]
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)


def test_the_shipped_example_campaign_has_every_controller() -> None:
    from scara.control import CONTROLLERS

    import scara

    cfg = load_campaign(scara.data_path("scenarios/campaign.toml"))
    assert {r.controller for r in cfg.runs} == set(CONTROLLERS) and cfg.samples == 200
    first = cfg.uncertainty.draw(cfg.seed, 0)
    offsets = {f"q0_offset_{k}" for k in range(1, 5)}
    assert set(first) == {"mass_scale", "payload_kg", "viscous_scale"} | offsets
    assert 0.7 <= first["mass_scale"] <= 1.3 and 0.0 <= first["payload_kg"] <= 5.0


def test_local_workers_start_without_the_nannys_malloc_trim_setting(monkeypatch) -> None:
    """QUIET_WORKERS removes MALLOC_TRIM_THRESHOLD_ from what the Nanny sets in a worker's
    environment (distributed's own function, which drops a None) and keeps the rest."""
    import dask
    from distributed.nanny import _get_env_variables
    from scara.campaign.runner import QUIET_WORKERS

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    key = "distributed.nanny.pre-spawn-environ"
    assert "MALLOC_TRIM_THRESHOLD_" in _get_env_variables(key)  # Dask's default sets it
    with dask.config.set(QUIET_WORKERS):
        env = _get_env_variables(key)
    assert "MALLOC_TRIM_THRESHOLD_" not in env and env.get("OMP_NUM_THREADS") == "1"


def _affinities(dask_worker=None):
    """In a worker: its name, the cores of each of its threads, and those of a thread it
    starts inside ``_unpinned`` (as the worst runs' savers are)."""
    import os
    import threading

    from scara.campaign.runner import _unpinned

    threads = {int(t): sorted(os.sched_getaffinity(int(t))) for t in os.listdir("/proc/self/task")}
    seen: list[list[int]] = []
    with _unpinned():
        t = threading.Thread(target=lambda: seen.append(sorted(os.sched_getaffinity(0))))
        t.start()
        t.join()
    return dask_worker.name, threads, seen[0]


@pytest.mark.skipif(
    not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) < 2,
    reason="needs two usable cores",
)
def test_local_workers_are_pinned_to_a_core_each_when_they_fit() -> None:
    """Workers fitting on the usable cores: every thread of worker k is on the k-th core
    from the last, the workers on distinct cores, and the threads the cluster starts in this
    process (its scheduler's) on the cores left over, if any; a thread started to save the
    worst runs may use every core again. One worker more than the cores: none is pinned."""
    from scara.campaign.runner import _Cluster

    cores = sorted(os.sched_getaffinity(0))
    cases = [(len(cores) - 1, True), (len(cores), True), (len(cores) + 1, False)]
    for n, pinned in cases:
        before = set(os.listdir("/proc/self/task"))
        with _Cluster(n, None) as cluster:
            client = cluster.client()
            client.wait_for_workers(n)
            client.submit(int, 1, pure=False).result()  # a task thread exists
            seen = list(client.run(_affinities).values())
            mine = [sorted(os.sched_getaffinity(int(t)))
                    for t in set(os.listdir("/proc/self/task")) - before]  # fmt: skip
        assert len(seen) == n and mine
        spare = cores[: len(cores) - n] if pinned and n < len(cores) else cores
        assert all(aff == spare for aff in mine), (n, mine)
        for name, threads, saver in seen:
            expected = [cores[len(cores) - 1 - name]] if pinned else cores
            assert all(aff == expected for aff in threads.values()), (n, name, threads)
            assert saver == cores
        if pinned:
            assert len({aff[0] for _, threads, _ in seen for aff in threads.values()}) == n
