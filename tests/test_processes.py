"""`scara study` as real processes: refused targets, atomic replacement under SIGKILL, the
output lock, workers that end with their parent, a full disk, and run names in errors."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import psutil
import pytest
from scara.errors import FrameNotFoundError, GainError, ScaraError

from scara import manifest, outdir, study_runs
from scara.cli import main
from tests.conftest import SHORT_PATH

CLI = [sys.executable, "-c", "from scara.cli import entry; entry()"]  # as the console script
EXIT_WITHIN = 5.0  # [s] a killed study's processes must all be gone by then


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> tuple[Path, Path]:
    """A scenario file (3 s path) and one complete result of it, made once for the module."""
    from scara.study import run_study

    root = tmp_path_factory.mktemp("processes")
    scenario = root / "short.toml"
    scenario.write_text(SHORT_PATH)
    result = root / "base"
    run_study(scenario=scenario, out=result, figures=False, progress=False, jobs=1)
    return scenario, result


def _study(scenario: Path, out: Path, *extra: str, env: dict | None = None, **kw):
    argv = ["study", "--scenario", str(scenario), "--out", str(out), "--no-figures", "--quiet"]
    return subprocess.Popen(
        CLI + argv + list(extra),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **(env or {})},
        start_new_session=True,  # so that a group signal reaches the study and its workers only
        **kw,
    )


def _stop_all(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.communicate()


def _tree(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (hidden ones too) with the hash of its bytes."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _old_copy(base_result: Path, out: Path) -> dict[str, str]:
    """A previous result at ``out``, tagged with a file a new run would not write."""
    shutil.copytree(base_result, out, symlinks=True)
    (out / "OLD").write_text("the previous result\n")
    manifest.write(out)  # as if the package had written OLD: the folder may be replaced
    return _tree(out)


def _state(out: Path, old: dict[str, str]) -> str:
    """'old' or 'new' for a complete result at ``out`` (else 'missing' or 'broken')."""
    if not out.exists():
        return "missing"
    marker = outdir.read_marker(out)
    try:
        json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return "broken"
    if not marker or not marker["complete"] or not (out / "control" / "adaptive.npz").is_file():
        return "broken"
    if (out / "OLD").exists():
        return "old" if _tree(out) == old else "broken"
    return "new"


def _leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(".scara-"))


def _alive(pids) -> list[int]:
    out = []
    for pid in pids:
        try:
            if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                out.append(pid)
        except psutil.NoSuchProcess:
            pass
    return out


# ------------------------------------------------------------------ refused targets


@pytest.mark.slow
def test_out_dot_with_overwrite_is_refused_and_deletes_nothing(base, tmp_path: Path) -> None:
    scenario, _ = base
    cwd = tmp_path / "work"
    (cwd / "sub").mkdir(parents=True)
    (cwd / "notes.txt").write_text("my notes\n")
    (cwd / "sub" / "data.csv").write_text("1,2,3\n")
    before = _tree(cwd)
    p = _study(scenario, Path("."), "--overwrite", cwd=cwd)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 2
    assert err.strip().splitlines() == [
        "scara: error: refusing to write a result to .: it is the current folder"
    ]
    assert _tree(cwd) == before and sorted(os.listdir(cwd)) == ["notes.txt", "sub"]


@pytest.mark.parametrize(
    "target, message",
    [
        ("", "the output folder is an empty name"),
        ("..", "it contains the current folder"),
        ("{cwd}", "it is the current folder"),
        ("link-to-cwd", "it is the current folder"),  # symlinks are resolved first
        ("{home}", "it is the home folder"),
        ("{home}/..", "it contains the current folder"),
        ("/", "it is the filesystem root"),
        ("sub", "is not a result of scara (no .scara-output marker)"),
        ("notes.txt", "is a file, not a folder"),
    ],
)
def test_targets_holding_other_files_are_refused_even_with_overwrite(
    base, tmp_path: Path, monkeypatch, capsys, target: str, message: str
) -> None:
    scenario, _ = base
    home, cwd = tmp_path / "home", tmp_path / "work"
    (home / "Documents").mkdir(parents=True)
    (home / "Documents" / "thesis.tex").write_text("chapter 1\n")
    (cwd / "sub").mkdir(parents=True)
    (cwd / "notes.txt").write_text("my notes\n")
    (cwd / "sub" / "data.csv").write_text("1,2,3\n")
    (cwd / "link-to-cwd").symlink_to(cwd)
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.chdir(cwd)
    before = _tree(tmp_path)
    out = target.format(cwd=cwd, home=home)
    argv = ["study", "--scenario", str(scenario), "--out", out, "--overwrite", "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert _tree(tmp_path) == before


# ------------------------------------------------------------------ kills during --overwrite

# (kill point, atomic exchange available, what --out holds right after the kill)
KILL_POINTS = [
    ("before_swap", True, "old"),
    ("after_swap", True, "new"),
    ("during_delete", True, "new"),
    ("before_swap", False, "old"),
    ("after_aside", False, "missing"),  # move-aside fallback: restored by the next run
    ("after_swap", False, "new"),
    ("during_delete", False, "new"),
]


@pytest.mark.slow
def test_overwrite_killed_at_each_step_leaves_the_old_or_the_new_result(
    base, tmp_path: Path, capsys
) -> None:
    scenario, base_result = base
    assert outdir.exchange_supported(tmp_path)  # this machine: renameat2(RENAME_EXCHANGE)
    cases = []
    try:
        for i, (point, exchange, _) in enumerate(KILL_POINTS):
            out = tmp_path / f"case{i}" / "out"
            out.parent.mkdir()
            old = _old_copy(base_result, out)
            env = {"SCARA_TEST_KILL_AT": point}
            if not exchange:
                env["SCARA_TEST_NO_RENAMEAT2"] = "1"
            cases.append((out, old, _study(scenario, out, "--overwrite", "--jobs", "1", env=env)))
        for (point, exchange, expected), (out, old, p) in zip(KILL_POINTS, cases):
            p.communicate(timeout=120)
            assert p.returncode == -signal.SIGKILL, (point, exchange)
            assert _state(out, old) == expected, (point, exchange)
            assert _leftovers(out.parent) != []  # the kill left a build folder or an old one
            # the next run tidies up (and here refuses to replace without --overwrite)
            argv = ["study", "--scenario", str(scenario), "--out", str(out), "--quiet"]
            assert main(argv) == 2
            assert "pass --overwrite" in capsys.readouterr().err
            assert _state(out, old) == ("old" if expected == "missing" else expected)
            assert _leftovers(out.parent) == [], (point, exchange)
    finally:
        _stop_all(p for _, _, p in cases)


@pytest.mark.slow
def test_overwrite_killed_at_random_times_leaves_a_complete_result(
    base, tmp_path: Path, capsys
) -> None:
    """SIGKILL at seeded random moments over the whole run, with the exchange and without."""
    scenario, base_result = base
    rng = random.Random(20261213)
    cases = []
    try:
        for i in range(6):
            out = tmp_path / f"case{i}" / "out"
            out.parent.mkdir()
            old = _old_copy(base_result, out)
            env = {} if i % 2 == 0 else {"SCARA_TEST_NO_RENAMEAT2": "1"}
            delay = rng.uniform(1.0, 9.0)  # [s] the runs take about 4-9 s here, 6 at once
            cases.append((out, old, delay, _study(scenario, out, "--overwrite", env=env)))
        t0 = time.monotonic()
        for _, _, delay, p in sorted(cases, key=lambda c: c[2]):
            time.sleep(max(0.0, t0 + delay - time.monotonic()))
            if p.poll() is None:
                p.send_signal(signal.SIGKILL)
        states = []
        for i, (out, old, _, p) in enumerate(cases):
            p.communicate(timeout=120)
            state = _state(out, old)
            if i % 2 == 0:
                assert state in ("old", "new"), (i, state)
            else:  # the fallback may leave --out missing between its two moves
                assert state in ("old", "new", "missing"), (i, state)
            assert main(["study", "--scenario", str(scenario), "--out", str(out), "--quiet"]) == 2
            assert _state(out, old) in ("old", "new") and _leftovers(out.parent) == []
            states.append((round(cases[i][2], 1), p.returncode, state))
    finally:
        _stop_all(p for *_, p in cases)
    with capsys.disabled():
        print(f"\n(kill after [s], status, state): {states}")
    assert sum(rc == -signal.SIGKILL for _, rc, _ in states) >= 2  # killed mid-run, not done


# ------------------------------------------------------------------ workers and temporaries


def _start_and_watch(scenario: Path, out: Path, env: dict | None = None):
    """Start a 2-worker study; return it once its second pool (the controller runs, the
    longest section) is running, with every pid seen."""
    p = _study(scenario, out, "--overwrite", "--jobs", "2", env=env)
    seen: set[int] = set()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and p.poll() is None:
        try:
            parent = psutil.Process(p.pid)
            kids = {k.pid for k in parent.children(recursive=True) if _is_fork(k, parent)}
        except psutil.NoSuchProcess:
            break
        seen |= kids
        if len(seen) >= 4 and len(_alive(kids)) >= 2:  # the CLIK pool's 2, then these 2
            time.sleep(0.1)
            return p, seen
        time.sleep(0.01)
    _stop_all([p])
    pytest.fail("the study never started its second pool of worker processes")


def _is_fork(child: psutil.Process, parent: psutil.Process) -> bool:
    """A worker forked from the study (same command line), not a short-lived helper process
    such as the ``git`` calls that record the provenance."""
    try:
        return child.cmdline() == parent.cmdline()
    except psutil.Error:
        return False


@pytest.mark.slow
@pytest.mark.skipif(study_runs.default_jobs() < 2, reason="needs 2 usable cores for 2 workers")
@pytest.mark.parametrize(
    "how, status, line",
    [
        ("SIGTERM", 128 + signal.SIGTERM, "scara: stopped by SIGTERM"),
        ("SIGINT to the group", 130, "scara: interrupted"),  # what Ctrl-C in a terminal does
        ("SIGKILL", -signal.SIGKILL, None),
        ("SIGKILL, watchdog only", -signal.SIGKILL, None),  # prctl off: the portable fallback
    ],
)
def test_no_process_of_a_killed_study_survives(
    base, tmp_path: Path, capsys, how: str, status: int, line: str | None
) -> None:
    scenario, base_result = base
    out = tmp_path / "out"
    old = _old_copy(base_result, out)
    env = {"SCARA_TEST_NO_PDEATHSIG": "1"} if "watchdog" in how else None
    p, pids = _start_and_watch(scenario, out, env)
    try:
        assert len(_alive(pids)) >= 2  # the workers run when the signal is sent
        if how.startswith("SIGINT"):
            os.killpg(p.pid, signal.SIGINT)
        else:
            p.send_signal(signal.SIGTERM if how == "SIGTERM" else signal.SIGKILL)
        t0 = time.monotonic()
        while _alive(pids) and time.monotonic() - t0 < EXIT_WITHIN:
            time.sleep(0.01)
        t_workers = time.monotonic() - t0
        assert _alive(pids) == [], f"{how}: still running {EXIT_WITHIN} s later"
        _, err = p.communicate(timeout=30)
        t_parent = time.monotonic() - t0
        assert t_parent < EXIT_WITHIN and p.returncode == status
        with capsys.disabled():
            print(
                f"\n{how}: {len(pids)} workers gone after {t_workers:.2f} s, "
                f"the study exited after {t_parent:.2f} s"
            )
    finally:
        _stop_all([p])
        for pid in _alive(pids):
            os.kill(pid, signal.SIGKILL)
    assert _state(out, old) == "old"
    if line is not None:  # stopped by a signal it can handle: one line, nothing left behind
        assert err.strip().splitlines() == [line]
        assert _leftovers(out.parent) == []
    else:  # SIGKILL: the build folder stays until the next run removes it
        assert any(n.startswith(".scara-tmp.out.") for n in _leftovers(out.parent))
        assert main(["study", "--scenario", str(scenario), "--out", str(out), "--quiet"]) == 2
        capsys.readouterr()
        assert _leftovers(out.parent) == [] and _state(out, old) == "old"


# ------------------------------------------------------------------ the output lock


@pytest.mark.slow
def test_two_concurrent_studies_on_one_folder_exactly_one_succeeds(base, tmp_path: Path) -> None:
    scenario, _ = base
    out = tmp_path / "out"
    procs = [_study(scenario, out, "--jobs", "1") for _ in range(2)]
    try:
        t0, ended = time.monotonic(), {}
        while len(ended) < 2 and time.monotonic() - t0 < 120:
            for i, p in enumerate(procs):
                if i not in ended and p.poll() is not None:
                    ended[i] = time.monotonic() - t0
            time.sleep(0.02)
        results = [(p.returncode, p.communicate()[1].strip().splitlines()) for p in procs]
    finally:
        _stop_all(procs)
    codes = sorted(rc for rc, _ in results)
    assert codes == [0, 2], results
    winner, loser = (0, 1) if results[0][0] == 0 else (1, 0)
    locked = [
        f"scara: error: output folder {out} is being written by another scara run "
        f"(pid {procs[winner].pid}); wait for it to end or choose another --out"
    ]
    late = [  # the loser reached the folder after the winner had ended: a result is there
        f"scara: error: output folder {out} exists and is not empty; pass --overwrite to "
        "replace it, or choose another --out"
    ]
    assert results[loser][1] in (locked, late), results[loser][1]
    if results[loser][1] == locked:
        assert ended[loser] < ended[winner]  # it failed at once, it did not wait
    else:
        assert ended[loser] > ended[winner]
    assert outdir.read_marker(out) == {
        "tool": "scara",
        "kind": "study",
        "version": "0.1.0",
        "complete": True,
    }
    assert _leftovers(tmp_path) == []


# ------------------------------------------------------------------ a full disk


def _check_full_disk(p, out: Path, old: dict[str, str], reason: str) -> None:
    _, err = p.communicate(timeout=120)
    lines = err.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, lines
    assert f"cannot write the output folder {out}: the disk is full" in lines[0]
    assert reason in lines[0] and "the previous result is unchanged" in lines[0]
    assert _tree(out) == old  # the previous result, byte for byte
    assert _leftovers(out.parent) == []  # the partial output was removed


@pytest.mark.slow
def test_file_size_limit_during_overwrite_keeps_the_old_result(base, tmp_path: Path) -> None:
    """RLIMIT_FSIZE with SIGXFSZ ignored: the first run file (555 kB) fails with EFBIG."""
    scenario, base_result = base
    out = tmp_path / "out"
    old = _old_copy(base_result, out)

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    p = _study(scenario, out, "--overwrite", "--jobs", "1", preexec_fn=limit)
    _check_full_disk(p, out, old, os.strerror(errno.EFBIG))


@pytest.mark.slow
def test_full_filesystem_during_overwrite_keeps_the_old_result(base, tmp_path: Path) -> None:
    """A real ENOSPC: a tmpfs with room for the old result and a third of a new one."""
    scenario, base_result = base
    mnt = tmp_path / "small"
    mnt.mkdir()
    used = sum(f.stat().st_size for f in base_result.rglob("*") if f.is_file())
    size_kb = (used + 3_000_000) // 1024
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(mnt)],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {r.stderr.strip() or r.returncode}")
    try:
        out = mnt / "out"
        old = _old_copy(base_result, out)
        p = _study(scenario, out, "--overwrite", "--jobs", "1")
        _check_full_disk(p, out, old, os.strerror(errno.ENOSPC))
        free_kb = shutil.disk_usage(mnt).free // 1024
        assert free_kb > 2_500  # the partial output's space came back
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


# ------------------------------------------------------------------ errors name the run


def _ok(x: float) -> float:
    return 2 * x


def _bad_gain(x: float) -> float:
    raise GainError(f"kp must be > 0, got {x}")


def _no_frame(x: float) -> float:
    raise FrameNotFoundError("tool0", ["flange", "base"])  # pickle cannot rebuild this one


def _slow(x: float) -> float:
    time.sleep(x)
    return x


def _crash(x: float) -> float:
    os._exit(7)


@pytest.mark.parametrize("jobs", [1, 2])
def test_an_error_in_a_run_names_the_run_and_keeps_its_class(jobs: int) -> None:
    tasks = {"fine": partial(_ok, 1.0), "adaptive": partial(_bad_gain, -3.0)}
    with pytest.raises(GainError) as info:
        study_runs.run_all(tasks, jobs)
    assert str(info.value) == "run 'adaptive': kp must be > 0, got -3.0"


def test_an_error_that_pickle_cannot_rebuild_still_comes_back_from_a_worker() -> None:
    tasks = {"fine": partial(_ok, 1.0), "osc": partial(_no_frame, 0.0)}
    with pytest.raises(FrameNotFoundError) as info:
        study_runs.run_all(tasks, 2)
    assert str(info.value) == "run 'osc': frame 'tool0' not found; valid frames: flange, base"
    assert info.value.valid == ["flange", "base"]


@pytest.mark.slow
def test_an_error_in_one_run_stops_the_others_at_once() -> None:
    """The long run is cancelled and its worker terminated, not waited for (30 s)."""
    before = {c.pid for c in psutil.Process().children()}
    t0 = time.monotonic()
    with pytest.raises(GainError, match="run 'bad'"):
        study_runs.run_all({"long": partial(_slow, 30.0), "bad": partial(_bad_gain, 0.0)}, 2)
    assert time.monotonic() - t0 < 10
    workers = {c.pid for c in psutil.Process().children()} - before
    assert _alive(workers) == []


def test_a_worker_that_dies_is_reported_with_its_run() -> None:
    with pytest.raises(ScaraError, match=r"^run 'crash': a worker process ended without a result"):
        study_runs.run_all({"crash": partial(_crash, 0.0), "fine": partial(_ok, 1.0)}, 2)
