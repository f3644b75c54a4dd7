"""Fault injection, round 3: a data file is data, and a plug-in cannot damage a study.

Classes (issue "a data file is data"):

* no code from data: a run file naming a module (beside it, on PYTHONPATH, in the standard
  library) is replayed without importing anything;
* plug-ins: a controller that changes its model, ends its process, starts a child, returns
  logs, gains or metrics that are not what a run file and a summary hold;
* collisions and contradictions: two runs' sweeps of one gain, two blends at one waypoint,
  a DH table for an arm whose joint-1 axis is reversed;
* one-line errors: gains given per joint in labels, a sensor delay beyond the control
  steps, gains too small to act, a name the terminal's encoding cannot show.

Each CLI case asserts exit status 2 (or 0 where the input is legal), exactly one line on
stderr and that it names the run, key or path concerned.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scara.control import ConstantTorque
from scara.errors import GainError, ScaraError, ScenarioError
from scara.simulation import SimResult, simulate

import scara
from scara import kinematics as kin
from scara.cli import main

URDF = Path(scara.data_path("robots/scara/scara.urdf"))

# a 0.5 s path: the CLIK stage and a run take a fraction of a second
SHORT_PATH = """
name = "short"
duration = 0.5
waypoints = [[0.30, 0.20, 0.0, "0"], [0.35, 0.20, 0.0, "pi/12"], [0.40, 0.20, 0.1, "pi/10"]]
"""

PLUGIN = '''
"""Plug-ins that misbehave on purpose, one per ``mode``."""
import os
import subprocess
import sys

import numpy as np
import pinocchio as pin

from scara.control import JointSpaceController


class PD(JointSpaceController):
    name = "plug_pd"
    title = "Plug-in PD"

    def __init__(self, model, kp=400.0, kd=40.0, mode=0):
        super().__init__(model)
        modes = ("fine", "mutate", "exit", "child", "short_logs", "object_gains")
        self.kp, self.kd, self.mode = float(kp), float(kd), modes[int(mode)]
        if self.mode == "mutate":  # a plug-in that changes the model it was given
            model.model.armature = np.asarray(model.model.armature) * 5.0 + 0.1

    def torque(self, k, q, dq):
        if self.mode == "exit" and k == 5:
            os._exit(0)
        if self.mode == "child" and k == 1:
            child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
            with open(os.environ["SCARA_TEST_CHILD_PID"], "w") as fh:
                fh.write(str(child.pid))
        e, de = self.q_d[k] - q, self.dq_d[k] - dq
        a = self.ddq_d[k] + self.kp * e + self.kd * de
        return pin.rnea(self.model.model, self.data, q, dq, a)

    def logs(self):
        if self.mode == "short_logs":
            return {"x": np.zeros(3)}
        return {}

    def gains(self):
        if self.mode == "object_gains":
            return {"KP": self.kp, "how": object()}
        return {"KP": self.kp, "KD": self.kd}

    @classmethod
    def metrics(cls, run):
        if run.name.startswith("set_metrics"):
            return {"odd": {1, 2}}
        return {}
'''


def _study(d: Path, runs: str, extra: str = "") -> Path:
    (d / "p.toml").write_text(SHORT_PATH)
    (d / "plugs.py").write_text(PLUGIN)
    study = d / "study.toml"
    study.write_text(f'[study]\npath = "p.toml"\n{extra}\n{runs}\n')
    return study


MODES = ("fine", "mutate", "exit", "child", "short_logs", "object_gains")  # as PLUGIN's


def _run(name: str, mode: str, gains: str = "") -> str:
    more = f", {gains}" if gains else ""
    return (
        f'[[runs]]\nname = "{name}"\ncontroller = "plugs:PD"\n'
        f"gains = {{ mode = {MODES.index(mode)}{more} }}\n"
    )


def _cli(argv: list[str], capfd) -> tuple[int, str]:
    status = main(argv)
    err = capfd.readouterr().err.strip()
    return status, err


def _one_line(argv: list[str], capfd) -> str:
    status, err = _cli(argv, capfd)
    assert status == 2, err
    assert err.count("\n") == 0 and "Traceback" not in err, err
    return err


# --- no code from data ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    """A real 0.05 s run file of the package's ConstantTorque."""
    d = tmp_path_factory.mktemp("run")
    robot = scara.load_robot()
    ctrl = ConstantTorque(robot, q0=np.array([0.1, 0.5, 0.7, 0.0]))
    run = simulate(robot, ctrl, ctrl, dt=1e-3, duration=0.05, progress=False, name="free")
    path = d / "free.npz"
    run.save(path)
    return path


EVIL = """
from pathlib import Path
Path(__file__).with_name("{marker}").write_text("imported")
class X:
    title = "evil"
"""


def _crafted(src: Path, d: Path, controller: str) -> Path:
    """``src`` with its meta naming ``controller`` and no recorded title."""
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    meta["controller"] = controller
    meta.pop("title", None)
    arrays["meta"] = np.array(json.dumps(meta))
    path = d / f"crafted_{abs(hash(controller))}.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    "controller, module",
    [("evil_plugin:X", "evil_plugin"), ("this:X", "this"), ("antigravity:X", "antigravity")],
)
def test_replaying_a_run_file_imports_nothing_it_names(
    run_file, tmp_path, capfd, controller, module
) -> None:
    (tmp_path / "evil_plugin.py").write_text(EVIL.format(marker="MARKER"))
    path = _crafted(run_file, tmp_path, controller)
    before = set(sys.modules)
    sys.path.insert(0, str(tmp_path))  # the module beside the file, importable
    try:
        status, err = _cli(["replay", str(path), "--html", str(tmp_path / "r.html")], capfd)
    finally:
        sys.path.remove(str(tmp_path))
    assert status == 0, err
    assert not (tmp_path / "MARKER").exists()
    assert module not in set(sys.modules) - before
    assert (tmp_path / "r.html").stat().st_size > 100_000


def test_replay_in_a_fresh_process_with_the_module_on_pythonpath_imports_nothing(
    run_file, tmp_path
) -> None:
    (tmp_path / "evil_plugin.py").write_text(EVIL.format(marker="MARKER"))
    path = _crafted(run_file, tmp_path, "evil_plugin:X")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    code = (
        "import sys; from scara.cli import main; "
        f"s = main(['replay', {str(path)!r}, '--html', {str(tmp_path / 'r.html')!r}]); "
        "print('evil_plugin' in sys.modules, 'this' in sys.modules); sys.exit(s)"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-2:] == ["False", "False"]
    assert not (tmp_path / "MARKER").exists()


def test_the_replay_takes_its_title_from_the_text_the_run_file_records(run_file) -> None:
    from scara.replay import _controller_title

    with np.load(run_file) as z:
        arrays = {k: z[k] for k in z.files}
    assert _controller_title(arrays) == ConstantTorque.title
    assert SimResult.load(run_file).title == ConstantTorque.title


# --- plug-ins cannot damage a study --------------------------------------------------------


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_a_plugin_that_changes_its_model_gives_the_same_results_with_1_and_2_jobs(
    tmp_path, capfd
) -> None:
    """Three runs of a plug-in that scales its model's armature: each run builds on its own
    copy, so every run equals the first and --jobs does not matter (relative 1e-12)."""
    runs = "".join(_run(f"m{i}", "mutate") for i in range(3))
    study = _study(tmp_path, runs)
    errors = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"out{jobs}"
        argv = ["study", "--scenario", str(study), "--out", str(out), "--no-figures", "-q"]
        status, err = _cli([*argv, "--jobs", jobs], capfd)
        assert status == 0, err
        control = _summary(out)["control"]
        errors[jobs] = [control[f"m{i}"]["max_position_error_m"] for i in range(3)]
    np.testing.assert_allclose(errors["1"], errors["2"], rtol=1e-12)
    np.testing.assert_allclose(errors["1"], errors["1"][0], rtol=1e-12)


def test_each_run_builds_its_controller_on_its_own_copy_of_the_model(tmp_path) -> None:
    """In one process (a worker's, a campaign's): the plug-in scales the armature of the model
    it was given, and the model the next run is built on is untouched."""
    from scara.study_config import load_study

    from scara import study_runs

    study = _study(tmp_path, _run("m0", "mutate"))
    cfg = load_study(study)
    task = study_runs.control_tasks(cfg, sweep=False)["m0"]
    shared = study_runs._robot(task.urdf, 0.0)
    before = np.asarray(shared.model.armature).copy()
    for _ in range(2):
        with pytest.raises(ScaraError, match="needs a reference"):  # built, then no reference
            task.parts()
    np.testing.assert_array_equal(np.asarray(shared.model.armature), before)
    study_runs._clear_caches()


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_plugin_that_ends_its_process_is_an_error_naming_the_run(tmp_path, capfd, jobs):
    study = _study(tmp_path, _run("quitter", "exit") + _run("fine", "fine"))
    out = tmp_path / "out"
    argv = ["study", "--scenario", str(study), "--out", str(out), "--no-figures", "-q"]
    err = _one_line([*argv, "--jobs", jobs], capfd)
    assert "run 'quitter'" in err and "ended without a result (exit status 0)" in err, err
    assert "--jobs 1" not in err and not out.exists()


def test_a_plugins_child_process_ends_with_its_run(tmp_path, capfd, monkeypatch) -> None:
    pid_file = tmp_path / "child.pid"
    monkeypatch.setenv("SCARA_TEST_CHILD_PID", str(pid_file))
    study = _study(tmp_path, _run("parent", "child"))
    argv = ["study", "--scenario", str(study), "--out", str(tmp_path / "out"), "--no-figures"]
    status, err = _cli([*argv, "-q", "--jobs", "1"], capfd)
    assert status == 0, err
    pid = int(pid_file.read_text())
    import psutil

    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                break
        except psutil.NoSuchProcess:
            break
        time.sleep(0.1)
    else:
        os.kill(pid, 9)
        pytest.fail(f"the plug-in's child {pid} outlived the study")


@pytest.mark.parametrize(
    "mode, name, message",
    [
        ("short_logs", "r", r"logs\(\)\['x'\] has shape \(3,\); its first axis must be the run's"),
        ("object_gains", "r", r"gains\(\)\.how: object is not JSON data"),
        ("fine", "set_metrics", r"metrics\(\)\.odd: set is not JSON data"),
    ],
)
def test_a_plugins_logs_gains_and_metrics_are_checked_when_its_run_ends(
    tmp_path, capfd, mode, name, message
) -> None:
    import re

    study = _study(tmp_path, _run(name, mode))
    out = tmp_path / "out"
    argv = ["study", "--scenario", str(study), "--out", str(out), "--no-figures", "-q"]
    err = _one_line([*argv, "--jobs", "1"], capfd)
    assert f"run {name!r}: controller plugs:PD" in err, err
    assert re.search(message, err), err
    assert not out.exists()


# --- nothing collides, contradictions refused ----------------------------------------------


@pytest.mark.slow
def test_two_runs_sweeping_one_gain_keep_their_own_runs_figures_and_entries(tmp_path) -> None:
    from scara.study import run_study

    runs = "".join(
        f'[[runs]]\nname = "{n}"\ncontroller = "robust"\n'
        f"gains = {{ kp = 50, kd = 150, rho = 10, eps = {eps}, p = 20 }}\n"
        "sweep = { p = [1.0, 5.0] }\n"
        for n, eps in (("a", 0.005), ("b", 0.05))
    )
    study = _study(tmp_path, runs)
    out = tmp_path / "out"
    summary = run_study(scenario=study, out=out, progress=False)
    a, b = summary["a_p_sweep"], summary["b_p_sweep"]
    assert list(a) == list(b) == ["p = 1", "p = 5"]
    for label in a:  # the sweeps differ by their eps: distinct runs, distinct errors
        assert a[label]["eps"] == 0.005 and b[label]["eps"] == 0.05
        assert a[label]["max_position_error_m"] != b[label]["max_position_error_m"]
    figures = out / "figures"
    assert (figures / "a_p_sweep.png").exists() and (figures / "b_p_sweep.png").exists()
    report = (out / "report.md").read_text()
    assert "a_p_sweep.png" in report and "b_p_sweep.png" in report


def test_every_sweep_value_of_many_runs_is_its_own_run() -> None:
    from scara.study_config import RunSpec

    runs = [
        RunSpec(name=f"r{i}", controller="robust", gains={"p": 20.0}, sweep=("p", (1.0, 5.0)))
        for i in range(100)
    ]
    names = [v.name for r in runs for v in r.sweep_runs().values()]
    assert len(names) == len(set(names)) == 200


def test_two_blends_at_one_waypoint_are_refused(tmp_path) -> None:
    path = tmp_path / "p.toml"
    path.write_text(
        'duration = 3.0\nwaypoints = [[0.30, 0.20, 0.0, "0"], [0.35, 0.20, 0.0, "0"], '
        '[0.40, 0.20, 0.1, "0"]]\nblends = [{ at = 2, dt = 0.2 }, { at = 2, dt = 0.1 }]\n'
    )
    with pytest.raises(ScenarioError, match=r"blend 2: a second blend at waypoint 2 \(blend 1"):
        scara.trajectory.load(path)


def _dh_pose(table: list[dict[str, str]], q: np.ndarray) -> np.ndarray:
    """[x, y, z, phi] from a DH table's rows (A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha)),
    written independently of the kinematics module."""
    env = {"th1": q[0], "th2": q[1], "d3": q[2], "th4": q[3], "pi": np.pi}

    def value(text: str) -> float:
        sign = -1.0 if text.startswith("-") else 1.0
        text = text.lstrip("-")
        return sign * float(env[text]) if text in env else sign * float(text)

    T = np.eye(4)
    for row in table:
        th, d, a, al = (value(row[k]) for k in ("theta", "d", "a", "alpha"))
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        T = T @ np.array(
            [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
             [0, sa, ca, d], [0, 0, 0, 1]]
        )  # fmt: skip
    return np.array([T[0, 3], T[1, 3], T[2, 3], np.arctan2(T[1, 0], T[0, 0])])


@pytest.mark.parametrize("axis", ["0 0 1", "0 0 -1"])
def test_the_dh_table_describes_the_arm_it_is_printed_for(tmp_path, axis) -> None:
    """The table's own forward kinematics agrees with the model's pose to 1e-12 at 20 random
    postures, for the reference arm and for one whose joint-1 axis is reversed."""
    from scara.info import dh_table

    text = URDF.read_text()
    old = '<origin xyz="0 0 1.0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>'
    assert old in text
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text.replace(old, old.replace('axis xyz="0 0 1"', f'axis xyz="{axis}"')))
    robot = scara.load_robot(urdf)
    table = dh_table(robot)
    assert table[1]["theta"] == ("-th1" if axis.endswith("-1") else "th1")
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(robot.q_lower, robot.q_upper)
        got, want = _dh_pose(table, q), kin.pose(robot, q)
        np.testing.assert_allclose(got[:3], want[:3], atol=1e-12)
        assert abs(kin.wrap_angle(got[3] - want[3])) < 1e-12


def test_a_dh_table_that_cannot_describe_the_arm_is_refused_not_printed(tmp_path) -> None:
    from scara.info import describe, dh_table

    text = URDF.read_text()
    old = '<origin xyz="0 0 1.0" rpy="0 0 0"/>'
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text.replace(old, '<origin xyz="0.1 0 1.0" rpy="0 0 0"/>', 1))
    robot = scara.load_robot(urdf)
    with pytest.raises(ScaraError, match=r"cannot describe this arm: joint 1 stands at"):
        dh_table(robot)
    assert "DH table: unavailable (a DH table of the seed's form cannot" in describe(robot)


# --- one line, the right cause -------------------------------------------------------------


def test_run_labels_show_gains_given_per_joint() -> None:
    from scara.study_config import RunSpec, run_labels

    runs = tuple(
        RunSpec(name=f"r{i}", controller="computed_torque", gains={"kp": kp})
        for i, kp in enumerate(([100.0, 100.0, 50.0, 20.0], [200.0, 200.0, 50.0, 20.0]))
    )
    labels = dict(run_labels(runs))
    assert labels["r0"].endswith("k_p = [100, 100, 50, 20]"), labels
    assert labels["r1"].endswith("k_p = [200, 200, 50, 20]"), labels


def test_a_sensor_delay_beyond_the_control_steps_is_refused_before_any_work(tmp_path) -> None:
    """0.5 s at a 10 Hz control rate is 6 control steps: a delay of 10 is longer than the
    run, though it is shorter than the 501 plant steps."""
    from scara.study_config import load_study

    run = (
        '[[runs]]\nname = "late"\ncontroller = "pd_gravity"\ncontrol_rate = 10.0\n'
        "sensors = { delay = 10 }\n"
    )
    study = _study(tmp_path, run)
    with pytest.raises(ScenarioError, match=r"late.*sensors: sensor option delay = 10 is longer"):
        load_study(study)


def test_gains_too_small_to_act_are_named_as_such() -> None:
    from scara.control.base import check_acceleration_gains

    with pytest.raises(GainError, match=r"too small for the sampled loop") as info:
        check_acceleration_gains(np.array([1e-300]), np.array([1e-300]), 1e-3, "gains")
    assert "near 2" not in str(info.value) and "largest stable KD is 0" not in str(info.value)
    with pytest.raises(GainError, match=r"unstable near 2"):  # the other edge, as before
        check_acceleration_gains(np.array([100.0]), np.array([2500.0]), 1e-3, "gains")


def test_info_in_a_latin1_terminal_escapes_a_name_it_cannot_show(tmp_path) -> None:
    text = URDF.read_text().replace('"link1"', '"link1\u2192arm"')
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    env = {**os.environ, "PYTHONIOENCODING": "latin-1"}
    argv = ["info", "--urdf", str(urdf)]
    code = f"import sys; from scara.cli import main; sys.exit(main({argv!r}))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True)
    assert out.returncode == 0, out.stderr.decode("latin-1")
    assert b"link1\\u2192arm" in out.stdout


# --- a campaign's partial folder: never through a link, named within NAME_MAX ---------------


@pytest.mark.parametrize("overwrite", [False, True])
def test_a_link_in_place_of_a_campaigns_partial_folder_is_refused(tmp_path, overwrite) -> None:
    from scara.campaign.store import Partial, partial_folder
    from scara.errors import OutputError

    target = tmp_path / "camp"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "data.csv").write_text("1,2\n")
    partial_folder(target).symlink_to(mine)
    with pytest.raises(OutputError, match="symbolic link") as info:
        Partial.open(target, target, "key", overwrite, 8)
    assert "\n" not in str(info.value)
    assert [p.name for p in mine.iterdir()] == ["data.csv"]
    assert (mine / "data.csv").read_text() == "1,2\n"


def test_a_campaigns_partial_folder_of_a_250_character_name_can_be_made(tmp_path) -> None:
    from scara.campaign.store import Partial

    target = tmp_path / ("c" * 250)
    partial, resumed = Partial.open(target, target, "key", False, 8)
    assert not resumed and partial.folder.is_dir()
    assert len(os.fsencode(partial.folder.name)) <= 255
    partial.remove()
    assert not partial.folder.exists()
