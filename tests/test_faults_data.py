"""Fault injection on the data the toolkit reads and writes (issue 12, items 8, 9 and 11).

Every case mutates a real input: the seed study (scenarios/seed_study.toml), the seed path
(scenarios/seed_path.toml), or a run file written by ``ClikResult.save`` / ``SimResult.save``.
Each asserts the exception type and that the message names the offending key or array;
the CLI cases assert exit status 2, exactly one line on stderr and no traceback.
"""

from __future__ import annotations

import json
import math
import pickle
import re
import shutil
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest

import scara
from scara import clik, simulation
from scara import dynamics as dyn
from scara.cli import main
from scara.control import ConstantTorque
from scara.errors import ResourceError, RunFileError, ScaraError, ScenarioError
from scara.io import check_replay_frames, check_run_arrays, json_safe, write_json
from scara.study_config import load_study, memory_estimate
from scara.trajectory import build, load

ROOT = Path(__file__).resolve().parent.parent
SEED_PATH = ROOT / "scenarios" / "seed_path.toml"
SEED_STUDY = ROOT / "scenarios" / "seed_study.toml"
Q0 = np.array([0.3, 0.8, 0.8, 0.1])
SHORT_PATH = """
name = "short"
duration = 0.5
waypoints = [[0.30, 0.20, 0.0, "0"], [0.35, 0.20, 0.0, "pi/12"], [0.40, 0.20, 0.1, "pi/10"]]
"""


# --- fixtures: a folder with the seed files, and two real run files ----------------------------


@pytest.fixture(scope="module")
def seed_dir(tmp_path_factory) -> Path:
    """A folder holding copies of the seed path and the seed study (path relative to it)."""
    d = tmp_path_factory.mktemp("seed")
    shutil.copy(SEED_PATH, d / "seed_path.toml")
    shutil.copy(SEED_STUDY, d / "seed_study.toml")
    return d


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """A CLIK run (0.5 s at 10 ms) and a simulation run (50 ms) saved by the package."""
    d = tmp_path_factory.mktemp("runs")
    robot = scara.load_robot()
    short = d / "short.toml"
    short.write_text(SHORT_PATH)
    res = clik.solve(robot, load(short), "inverse", dt=1e-2, duration=0.5)
    res.save(d / "clik.npz")
    ctrl = ConstantTorque(robot, dyn.gravity(robot, Q0), q0=Q0)
    run = simulation.simulate(robot, ctrl, None, duration=0.05, progress=False)
    run.logs["w_norm"] = np.zeros(len(run.t))  # a per-step log, as the robust controller's
    run.save(d / "sim.npz")
    return {"clik": d / "clik.npz", "sim": d / "sim.npz", "dir": d}


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _save_raw(path: Path, arrays: dict[str, object], allow_pickle: bool = False) -> Path:
    """Write arrays with NumPy directly (no checks), as a foreign tool would."""
    with zipfile.ZipFile(path, "w") as zf:
        for k, v in arrays.items():
            with zf.open(f"{k}.npy", "w") as fh:
                np.lib.format.write_array(fh, np.asanyarray(v), allow_pickle=allow_pickle)
    return path


def _one_line_cli(argv: list[str], capfd) -> str:
    rc = main(argv)
    out, err = capfd.readouterr()
    assert rc == 2, f"exit status {rc}, stderr {err!r}"
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    return err


# --- item 8: the study file ----------------------------------------------------------------------

STUDY_CASES = [
    # (TOML text of the study file, key the message must name)
    ('[control.robust]\nkp = "50"', "control.robust.kp"),
    ("[control.robust]\nkp = [50, 60]", "control.robust.kp"),
    ("[control.robust]\nkp = { value = 50 }", "control.robust.kp"),
    ("[control.robust]\nkp = true", "control.robust.kp"),
    ("[control.robust]\neps = 0.005", "control.robust.eps"),
    ('[control.robust]\neps = [0.005, "0.001"]', r"control.robust.eps\[1\]"),
    ("[control.robust]\neps = [0.005, [0.001]]", r"control.robust.eps\[1\]"),
    ("[control.robust]\neps = []", "control.robust.eps"),
    ("[control.robust]\neps = [0.005, 0.005]", "control.robust.eps"),
    ("[control.robust]\nrho = -1.0", "control.robust.rho"),
    ("[control.robust]\nkq = 1.0", "control.robust.kq"),
    ("[control]\nrobust = 3", "control.robust"),
    ('[control]\nreference = "euler"', "control.reference"),
    ("[control]\nreference = 2", "control.reference"),
    ("[control.adaptive]\nkd = 1979-05-27", "control.adaptive.kd"),
    ("[control.adaptive]\ngamma = 0.0", "control.adaptive.gamma"),
    ("[control.operational_space]\nki = 1e9", "control.operational_space"),
    ("[control.operational_space]\nkd = 1e6", r"control.operational_space \(run"),
    ("[control.robust]\neps = [1e-9]", r"control.robust \(run robust_eps_1e-09\)"),
    ("[control.adaptive]\nkd = 1e7", r"control.adaptive \(run adaptive\)"),
    ("[clik.inverse]\nK = { a = 1 }", "clik.inverse.K"),
    ("[clik.inverse]\nK = 1e6", "clik.inverse.K"),
    ("[clik.inverse]\nK = " + "9" * 400, "clik.inverse.K"),
    ("[clik.second_order]\nKD = 1e5", "clik.second_order"),
    ("[clik.pseudoinverse]\nk0 = -1.0", "clik.pseudoinverse.k0"),
    ("[clik]\ninverse = [1, 2]", "clik.inverse"),
    ("[clik.euler]\nK = 1.0", "clik.euler"),
    ("[kinematics]\nellipsoid_th2_deg = 90.0", "kinematics.ellipsoid_th2_deg"),
    ('[kinematics]\nellipsoid_th2_deg = [90.0, "x"]', r"kinematics.ellipsoid_th2_deg\[1\]"),
    ("[kinematics]\nellipsoid_th2_deg = [90.0, nan]", r"kinematics.ellipsoid_th2_deg\[1\]"),
    ("[study]\ndt = true", "study.dt"),
    ("[study]\ndt = nan", "study.dt"),
    ("[study]\ndt = inf", "study.dt"),
    ("[study]\ndt = -0.001", "study.dt"),
    ("[study]\ndt = 0", "study.dt"),
    ("[study]\ndt = 1e-12", "study.dt"),
    ("[study]\ndt = 100.0", "study.dt"),
    ('[study]\ndt = "1 ms"', "study.dt"),
    ("[study]\npayload = -3.0", "study.payload"),
    ("[study]\npayload = 1e7", "study.payload"),
    ("[study]\nname = 5", "study.name"),
    ("[study]\npath = 3", "study.path"),
    ('[study]\npath = "missing.toml"', "study.path"),
    ("[bogus]\nx = 1", "bogus"),
    ("study = 3", "study"),
    ("[control.robust.kp]\nx = [1, { y = 2 }]", "control.robust.kp"),
]


@pytest.mark.parametrize("text, key", STUDY_CASES, ids=[k for _, k in STUDY_CASES])
def test_study_file_fault_names_the_key(seed_dir: Path, tmp_path: Path, text: str, key: str):
    bad = seed_dir / f"bad_{abs(hash(text))}.toml"
    bad.write_text(text + "\n")
    with pytest.raises(ScenarioError, match=key) as info:
        load_study(bad)
    assert str(bad) in str(info.value)
    assert "\n" not in str(info.value)


def test_unknown_key_lists_the_allowed_ones(seed_dir: Path) -> None:
    bad = seed_dir / "unknown.toml"
    bad.write_text("[control.robust]\nkq = 1.0\n")
    with pytest.raises(ScenarioError, match=r"allowed here: eps, kd, kp, p, p_sweep, rho"):
        load_study(bad)


@pytest.mark.parametrize("duration", ["1e9", "1e5"])
def test_huge_duration_is_refused_up_front_with_estimate_and_limit(seed_dir, duration) -> None:
    path = seed_dir / f"path_{duration}.toml"
    path.write_text(SEED_PATH.read_text().replace("duration = 60.0", f"duration = {duration}"))
    study = seed_dir / f"study_{duration}.toml"
    study.write_text(f'[study]\npath = "{path.name}"\n')
    with pytest.raises(ResourceError, match=r"would need about .* of memory; the limit here is"):
        load_study(study)


def test_tiny_step_is_refused_by_the_memory_estimate(seed_dir: Path) -> None:
    study = seed_dir / "tiny_dt.toml"
    study.write_text("[study]\ndt = 2e-6\n")  # above MIN_DT: 3e7 samples per run
    with pytest.raises(ResourceError, match=r"3e\+07 samples per run"):
        load_study(study)


def test_memory_estimate_is_counted_per_sample_and_per_job() -> None:
    cfg = load_study()  # the seed: 60 s at 1 ms
    assert cfg.n_samples == 60001
    one, two = memory_estimate(cfg, 1), memory_estimate(cfg, 2)
    # at least the floats the study keeps: 4 CLIK results of 23 columns, 8 control runs of 29
    assert one >= 8 * cfg.n_samples * (4 * 23 + 8 * 29)
    assert two > one
    assert one < 1e9  # the seed study itself fits anywhere


@pytest.mark.parametrize(
    "content, message",
    [
        (b"\xff\xfe[study]\n", "not a UTF-8 text file"),
        (b"", "the scenario file is empty"),
        (b"   \n\n", "the scenario file is empty"),
        (b"[study\ndt = 1", "not valid TOML"),
        (b"a = " + b"[" * 50000, "not valid TOML"),
        (b"x" * (5 * 2**20), "too large"),
    ],
    ids=["non-utf8", "empty", "blank", "bad-toml", "too-deep", "too-large"],
)
def test_unreadable_study_files_are_one_line_errors(tmp_path: Path, content: bytes, message: str):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(content)
    with pytest.raises(ScenarioError, match=message) as info:
        load_study(bad)
    assert "\n" not in str(info.value)


def test_directory_and_unreadable_file_are_one_line_errors(tmp_path: Path, monkeypatch) -> None:
    with pytest.raises(ScenarioError, match="is a directory"):
        load_study(tmp_path)
    path = tmp_path / "locked.toml"
    path.write_text("[study]\n")

    def denied(self: Path) -> bytes:
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_bytes", denied)
    with pytest.raises(ScenarioError, match="cannot read the scenario file: Permission denied"):
        load_study(path)


# --- item 8: the path scenario --------------------------------------------------------------------

ANGLES = ['"pi/0"', '".pi"', '"pi/"', '"2pi/0.0"', '"1e400pi"', '"nan"', "nan", "inf", "true"]


@pytest.mark.parametrize("angle", ANGLES)
def test_bad_angle_expression_is_a_one_line_scenario_error(tmp_path: Path, angle: str) -> None:
    text = SEED_PATH.read_text().replace(
        '[0.35, 0.20, 0.0, "pi/12"]', f"[0.35, 0.20, 0.0, {angle}]"
    )
    bad = tmp_path / "angle.toml"
    bad.write_text(text)
    with pytest.raises(ScenarioError, match=r"angle.toml: waypoint 2 phi") as info:
        load(bad)
    assert "\n" not in str(info.value)


def test_angle_expressions_that_are_numbers_still_read() -> None:
    from scara.trajectory import parse_angle

    assert parse_angle("0.5*pi", "t") == pytest.approx(math.pi / 2, abs=1e-15)
    assert parse_angle(" 3pi / 4 ", "t") == pytest.approx(3 * math.pi / 4, abs=1e-15)
    assert parse_angle("+.5pi", "t") == pytest.approx(math.pi / 2, abs=1e-15)
    assert parse_angle("-0.25", "t") == -0.25


PATH_CASES = [
    ('[0.35, 0.20, 0.0, "pi/12"]', '["0.35", 0.20, 0.0, "pi/12"]', r"waypoint 2\[0\]"),
    ('[0.35, 0.20, 0.0, "pi/12"]', "[0.35, 0.20, 0.0]", "waypoint 2: expected 4 numbers"),
    ('[0.35, 0.20, 0.0, "pi/12"]', "[0.35, 0.20, [0.0], 0.1]", r"waypoint 2\[2\]"),
    ("duration = 60.0", 'duration = "60"', "duration"),
    ("duration = 60.0", "duration = nan", "duration"),
    ("duration = 60.0", "duration = -60.0", "duration"),
    ('name = "seed"', "name = 5", "name"),
    ('timing = "per_segment"', 'timing = ["global"]', "timing"),
    ('elbow = "positive"', "elbow = { up = true }", "elbow"),
    ('{ type = "line", from = 1, to = 2 }', '{ type = ["line"], from = 1, to = 2 }', "segment 1"),
    ('{ type = "line", from = 1, to = 2 }', '{ type = "line", from = 1.0, to = 2 }', "segment 1"),
    ("center = [0.46, 0.175, 0.4]", "center = [1e200, 0.175, 0.4]", "segment 6"),
    ("normal = [0.0, 0.0, 1.0]", "normal = [0.0, 0.0, 0.0]", "segment 6"),
    ('direction = "ccw"', 'direction = ["ccw"]', "segment 6"),
    ("{ at = 4, dt = 0.3 }", '{ at = 4, dt = "0.3" }', "blend 1 dt"),
    ("{ at = 4, dt = 0.3 }", "{ at = true, dt = 0.3 }", "blend 1"),
    ("orientation_length = 0.1", "orientation_length = [0.1]", "orientation_length"),
]


@pytest.mark.parametrize("old, new, key", PATH_CASES, ids=[k for *_, k in PATH_CASES])
def test_path_scenario_fault_names_the_key(tmp_path: Path, old: str, new: str, key: str) -> None:
    text = SEED_PATH.read_text()
    assert old in text
    bad = tmp_path / "path.toml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(ScenarioError, match=key) as info:
        load(bad)
    assert "\n" not in str(info.value)


def test_feasibility_check_refuses_a_sampling_that_does_not_fit(robot) -> None:
    traj = build(
        {"duration": 1e9, "waypoints": [[0.5, 0.2, 0.1, 0.0], [0.6, 0.2, 0.1, 0.0]], "name": "long"}
    )
    with pytest.raises(ResourceError, match=r"feasibility check of long .*limit here is"):
        traj.check_feasible(robot)


# --- item 9: run files ----------------------------------------------------------------------------


def _mutated(runs, kind: str, tmp_path: Path, **changes) -> Path:
    a = _arrays(runs[kind])
    for k, v in changes.items():
        if v is None:
            a.pop(k)
        else:
            a[k] = v(a) if callable(v) else v
    return _save_raw(tmp_path / f"{kind}_mutated.npz", a)


def _load(kind: str, path: Path):
    return (clik.ClikResult if kind == "clik" else simulation.SimResult).load(path)


def _swap_first_times(a):
    t = a["t"].copy()
    t[[1, 2]] = t[[2, 1]]
    return t


def _with(key: str, index: tuple, value: float):
    def change(a):
        out = a[key].astype(float)  # a copy
        out[index] = value
        return out

    return change


ARRAY_CASES = [
    # (run kind, array, replacement (value or function of the arrays), message pattern)
    ("clik", "q", lambda a: a["q"][:-1], r"'q' must have shape \(51, 4\), got \(50, 4\)"),
    ("clik", "q", lambda a: a["q"][:, :3], r"'q' must have shape \(N, 4\), got \(51, 3\)"),
    ("clik", "q", lambda a: a["q"][..., None], r"'q' must have shape \(N, 4\), got \(51, 4, 1\)"),
    ("clik", "x", lambda a: a["x"][:, :3], r"'x' must have shape \(51, 4\)"),
    ("clik", "t", lambda a: a["t"][:, None], r"'t' must have shape \(N,\)"),
    ("clik", "t", _swap_first_times, r"'t' must be strictly increasing"),
    ("clik", "t", lambda a: np.zeros_like(a["t"]), r"'t' must be strictly increasing"),
    ("clik", "t", _with("t", (3,), np.nan), r"'t'\[3\] is nan"),
    ("clik", "q", _with("q", (5, 1), np.inf), r"'q'\[5, 1\] is inf"),
    ("clik", "dq", _with("dq", (0, 0), np.nan), r"'dq'\[0, 0\] is nan"),
    ("clik", "x_ref", _with("x_ref", (2, 3), -np.inf), r"'x_ref'\[2, 3\] is -inf"),
    ("clik", "manipulability", lambda a: -a["manipulability"], "'manipulability' holds -"),
    ("clik", "q", lambda a: a["q"].astype(complex), "'q' must hold real numbers"),
    ("clik", "q", lambda a: a["q"].astype(str), "'q' must hold real numbers"),
    ("clik", "q", lambda a: a["q"] > 0, "'q' must hold real numbers"),
    ("clik", "scheme", np.array("euler"), "'scheme' is 'euler'"),
    ("clik", "scheme", np.array([1.0, 2.0]), "'scheme'"),
    ("clik", "gains", np.array("{not json"), "'gains' is not valid JSON"),
    ("clik", "gains", np.array("[1, 2]"), "'gains' must hold a JSON object"),
    ("clik", "tracked", np.array([0, 1, 7]), "'tracked' holds 7, above its maximum 3"),
    ("clik", "tracked", np.array([1, 1]), "'tracked' repeats"),
    ("clik", "q", None, r"missing arrays \['q'\]"),
    ("sim", "tau", lambda a: a["tau"][:, :2], r"'tau' must have shape \(51, 4\)"),
    ("sim", "q_ref", _with("q_ref", (0, 0), np.inf), r"'q_ref'\[0, 0\] is inf"),
    ("sim", "effort_limit", lambda a: -a["effort_limit"], "'effort_limit' holds -"),
    ("sim", "joint_limit_steps", np.zeros(4), "'joint_limit_steps' must hold integers"),
    ("sim", "torque_limit_steps", np.array([0, -1, 0, 0]), "'torque_limit_steps' holds -1"),
    ("sim", "meta", np.array('{"name": 3}'), "'meta': 'name' must be a str"),
    ("sim", "meta", np.array("null"), "'meta' must hold a JSON object"),
    ("sim", "log_w_norm", lambda a: a["log_w_norm"][:-2], r"'log_w_norm' must have shape \(51,\)"),
    ("sim", "t", lambda a: a["t"] * 1e9, r"'t' spans .* would need about .* the limit here is"),
]


@pytest.mark.parametrize(
    "kind, key, change, message",
    ARRAY_CASES,
    ids=[f"{k}-{a}-{i}" for i, (k, a, _, _) in enumerate(ARRAY_CASES)],
)
def test_run_file_fault_names_the_array(runs, tmp_path, kind, key, change, message) -> None:
    bad = _mutated(runs, kind, tmp_path, **{key: change})
    with pytest.raises(RunFileError, match=message) as info:
        _load(kind, bad)
    assert str(bad) in str(info.value) and "\n" not in str(info.value)


def test_sound_run_files_load_and_legitimate_variants_are_accepted(runs, tmp_path) -> None:
    back = clik.ClikResult.load(runs["clik"])
    assert back.q.shape == (51, 4) and back.scheme == "inverse"
    sim = simulation.SimResult.load(runs["sim"])
    assert np.isnan(sim.x_ref).all()  # a controller without a pose reference: NaN by design
    assert sim.logs["w_norm"].shape == (51,)
    # integer times are numbers: converted to float64 (documented in check_run_arrays)
    ints = _mutated(runs, "clik", tmp_path, t=lambda a: np.arange(len(a["t"])))
    assert clik.ClikResult.load(ints).t.dtype == np.float64
    # float32 arrays are converted too
    f32 = _mutated(runs, "clik", tmp_path, q=lambda a: a["q"].astype(np.float32))
    assert clik.ClikResult.load(f32).q.dtype == np.float64


def _truncated(src: Path, dst: Path) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[: len(data) // 2])
    return dst


def _corrupted(src: Path, dst: Path) -> Path:
    data = bytearray(src.read_bytes())
    i = data.index(b"\x93NUMPY", data.index(b"q.npy")) + 200  # inside the data of q
    data[i : i + 8] = b"\x00\x01\x02\x03\x04\x05\x06\x07"
    dst.write_bytes(bytes(data))
    return dst


def _header_bomb(src: Path, dst: Path) -> Path:
    """A member whose .npy header declares 10^12 samples (8 TB) in a few bytes."""
    with zipfile.ZipFile(dst, "w") as zf:
        with zf.open("t.npy", "w") as fh:
            np.lib.format.write_array_header_1_0(
                fh, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
            )
            fh.write(b"\x00" * 64)
    return dst


def _size_bomb(src: Path, dst: Path) -> Path:
    """Members whose zip directory declares 4 GB each once expanded (a zip bomb's header)."""
    with zipfile.ZipFile(dst, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for k in ("t", "q", "dq", "ddq"):
            zf.writestr(f"{k}.npy", b"\x00" * 1000)
    data = bytearray(dst.read_bytes())
    at = 0
    while (at := data.find(b"PK\x01\x02", at)) >= 0:  # central directory: uncompressed size
        data[at + 24 : at + 28] = struct.pack("<I", 0xFFFFFFF0)
        at += 4
    dst.write_bytes(bytes(data))
    return dst


def _pickled(src: Path, dst: Path) -> Path:
    a = _arrays(src)
    a["q"] = np.array([{"evil": 1}, None], dtype=object)
    return _save_raw(dst, a, allow_pickle=True)


def _bare_pickle(src: Path, dst: Path) -> Path:
    dst.write_bytes(pickle.dumps(_arrays(src)))
    return dst


def _npy(src: Path, dst: Path) -> Path:
    with open(dst, "wb") as fh:
        np.save(fh, _arrays(src)["q"])
    return dst


def _foreign_member(src: Path, dst: Path) -> Path:
    shutil.copy(src, dst)
    with zipfile.ZipFile(dst, "a") as zf:
        zf.writestr("evil.txt", "hello")
    return dst


def _empty(src: Path, dst: Path) -> Path:
    dst.write_bytes(b"")
    return dst


FILE_CASES = [
    (_truncated, "not a .npz run file"),
    (_corrupted, "corrupt"),
    (_header_bomb, r"'t' declares shape \(1000000000000,\)"),
    (_size_bomb, "more than the memory limit .*zip bomb"),
    (_pickled, "'q' holds Python objects"),
    (_bare_pickle, "not a .npz run file"),
    (_npy, "not a .npz run file"),
    (_foreign_member, "member 'evil.txt' is not an array"),
    (_empty, "not a .npz run file"),
]


@pytest.mark.parametrize("make, message", FILE_CASES, ids=[m.__name__[1:] for m, _ in FILE_CASES])
@pytest.mark.parametrize("kind", ["clik", "sim"])
def test_broken_run_file_is_a_run_file_error(runs, tmp_path, make, message, kind) -> None:
    bad = make(runs[kind], tmp_path / "bad.npz")
    with pytest.raises(RunFileError, match=message) as info:
        _load(kind, bad)
    assert str(bad) in str(info.value) and "\n" not in str(info.value)


def test_missing_path_and_directory_are_run_file_errors(tmp_path: Path) -> None:
    with pytest.raises(RunFileError, match="file not found"):
        simulation.SimResult.load(tmp_path / "none.npz")
    with pytest.raises(RunFileError, match="is a directory"):
        clik.ClikResult.load(tmp_path)


def test_replay_frame_check_refuses_a_huge_span_before_any_frame() -> None:
    assert check_replay_frames(np.linspace(0.0, 2.0, 11)) == 51  # 2 s at 25 frames/s, + 1
    with pytest.raises(ResourceError, match=r"spans 1e\+09 s.*limit here is"):
        check_replay_frames(np.array([0.0, 1e9]), what="run.npz: array 't' spans")
    with pytest.raises(ResourceError, match="at speed 1e-06"):
        check_replay_frames(np.array([0.0, 1e4]), speed=1e-6)


def test_check_run_arrays_is_usable_on_arrays_in_memory() -> None:
    t = np.linspace(0, 1, 5)
    ok = check_run_arrays({"t": t, "q": np.zeros((5, 4))}, "mine")
    assert ok["q"].dtype == np.float64
    with pytest.raises(
        RunFileError, match=r"mine: array 'q' must have shape \(5, 4\), got \(4, 4\)"
    ):
        check_run_arrays({"t": t, "q": np.zeros((4, 4))}, "mine")


# --- item 11: strict JSON ------------------------------------------------------------------------


def _strict(text: str):
    def refuse(token: str):
        raise AssertionError(f"non-strict JSON constant {token}")

    return json.loads(text, parse_constant=refuse)


def test_write_json_turns_non_finite_values_into_null_with_a_reason(tmp_path: Path) -> None:
    summary = {
        "mean": float("nan"),
        "peak": np.float32("inf"),
        "peak_torque": [1.0, float("-inf"), 2.0, np.nan],
        "axes": np.array([[1.0, np.inf], [2.0, 3.0]]),
        "runs": [{"rms": np.float64("nan"), "ok": np.bool_(True), "n": np.int64(3)}],
        "fine": 0.5,
        "path": Path("/a/b"),
    }
    data = _strict(write_json(tmp_path / "s.json", summary).read_text())
    assert data["mean"] is None and data["mean_null_reason"] == "not finite (nan)"
    assert data["peak"] is None and data["peak_null_reason"] == "not finite (inf)"
    assert data["peak_torque"] == [1.0, None, 2.0, None]
    assert data["peak_torque_null_reason"] == "[1] not finite (-inf); [3] not finite (nan)"
    assert data["axes"] == [[1.0, None], [2.0, 3.0]]
    assert data["axes_null_reason"] == "[0][1] not finite (inf)"
    assert data["runs"][0] == {
        "rms": None,
        "rms_null_reason": "not finite (nan)",
        "ok": True,
        "n": 3,
    }
    assert data["fine"] == 0.5 and "fine_null_reason" not in data
    assert data["path"] == "/a/b"


def test_metrics_of_a_run_without_pose_reference_write_as_strict_json(runs, tmp_path) -> None:
    run = simulation.SimResult.load(runs["sim"])  # x_ref is NaN: errors have no finite value
    metrics = run.metrics()
    assert math.isnan(metrics["max_position_error_m"])
    data = _strict(write_json(tmp_path / "m.json", {"control": {"c": metrics}}).read_text())
    entry = data["control"]["c"]
    assert entry["max_position_error_m"] is None
    assert entry["max_position_error_m_null_reason"] == "not finite (nan)"
    assert "NaN" not in (tmp_path / "m.json").read_text()


def test_write_json_refuses_what_is_not_json_data(tmp_path: Path) -> None:
    with pytest.raises(ScaraError, match="object is not JSON data"):
        write_json(tmp_path / "x.json", {"a": [object()]})
    with pytest.raises(ScaraError, match="dtype <U1 is not JSON data"):
        json_safe({"a": np.array(["x"])})
    assert not (tmp_path / "x.json").exists()


# --- the CLI: exit status 2, one line, no traceback -----------------------------------------------

CLI_STUDY = [
    ('[control.robust]\nkp = "50"', "control.robust.kp"),
    ("[study]\ndt = 1e-12", "study.dt"),
    ('[study]\npath = "huge.toml"', "would need about"),
    ('[study]\npath = "pi0.toml"', "divides by zero"),
    (b"\xff\xfe\x00", "not a UTF-8"),
    ("", "empty"),
]


@pytest.mark.parametrize("text, message", CLI_STUDY, ids=[m for _, m in CLI_STUDY])
def test_cli_study_with_a_bad_scenario_fails_before_any_work(
    seed_dir, tmp_path, capfd, text, message
):
    (seed_dir / "huge.toml").write_text(
        SEED_PATH.read_text().replace("duration = 60.0", "duration = 1e9")
    )
    (seed_dir / "pi0.toml").write_text(SEED_PATH.read_text().replace('"pi/12"', '"pi/0"'))
    bad = seed_dir / "cli_bad.toml"
    bad.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "out"
    err = _one_line_cli(["study", "--scenario", str(bad), "--out", str(out)], capfd)
    assert re.search(message, err), err
    assert "[1/" not in err  # refused before the first progress line
    assert not out.exists()


CLI_REPLAY = [_truncated, _header_bomb, _pickled, _empty]


@pytest.mark.parametrize("make", CLI_REPLAY, ids=[m.__name__[1:] for m in CLI_REPLAY])
def test_cli_replay_of_a_bad_run_file_is_one_line(runs, tmp_path, capfd, make) -> None:
    bad = make(runs["sim"], tmp_path / "bad.npz")
    html = tmp_path / "out.html"
    err = _one_line_cli(["replay", str(bad), "--html", str(html)], capfd)
    assert "bad.npz" in err and not html.exists()


@pytest.mark.parametrize(
    "key, change, message",
    [
        ("t", _swap_first_times, "strictly increasing"),
        ("t", lambda a: a["t"] * 1e9, "'t' spans"),
        ("q", lambda a: a["q"].astype(complex), "'q' must hold real numbers"),
    ],
    ids=["t-order", "t-span", "q-dtype"],
)
def test_cli_replay_of_a_run_with_bad_arrays_is_one_line(
    runs, tmp_path, capfd, key, change, message
):
    bad = _mutated(runs, "sim", tmp_path, **{key: change})
    err = _one_line_cli(["replay", str(bad), "--html", str(tmp_path / "o.html")], capfd)
    assert message in err
