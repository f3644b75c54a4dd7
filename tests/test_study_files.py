"""Study files end to end: another arm (``--urdf`` and the file's ``urdf``), a run of every
registered controller, a plug-in controller ("module:Class") beside the study file or on
PYTHONPATH, and bad ``[[runs]]`` entries (exit status 2, one line naming the key)."""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import os
import subprocess
import sys
import textwrap
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scara.simulation import SimResult

import scara
from scara import control
from scara.cli import main
from tests.conftest import SHORT_PATH

REFERENCE_URDF = Path(scara.__file__).parent / "data" / "robots" / "scara" / "scara.urdf"
A2_EDITED = 0.6  # [m] the edited arm's second link (the reference has 0.5 m)
ROOT = Path(__file__).resolve().parents[1]  # the repository (scara importable from here)


# --- helpers -----------------------------------------------------------------------------


def _xyz(elem: ET.Element) -> list[float]:
    return [float(v) for v in elem.get("xyz", "0 0 0").split()]


def _set_xyz(elem: ET.Element, xyz: list[float]) -> None:
    elem.set("xyz", " ".join(repr(float(v)) for v in xyz))


def reference_lengths() -> tuple[float, float]:
    """(a1, a2) read from the reference URDF: joint2's origin (link 1 to joint 2) and the
    origin of the prismatic joint on link 2 (link 2 to the quill)."""
    root = ET.parse(REFERENCE_URDF).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    a1 = math.hypot(*_xyz(joints["joint2"].find("origin"))[:2])
    a2 = math.hypot(*_xyz(joints["joint3"].find("origin"))[:2])
    return a1, a2


def edited_urdf(dst: Path, a2: float = A2_EDITED) -> Path:
    """The reference URDF with link 2 of length ``a2``: every joint on link 2 (the quill's
    and the motor mounts at its far end) moved out to a2, and link 2 kept a uniform cuboid of
    the same mass and section (its box, visual origin, centre of mass and inertia scaled)."""
    tree = ET.parse(REFERENCE_URDF)
    root = tree.getroot()
    _, a2_old = reference_lengths()
    moved = 0
    for joint in root.findall("joint"):
        if joint.find("parent").get("link") != "link2":
            continue
        origin = joint.find("origin")
        xyz = _xyz(origin)
        assert abs(xyz[0] - a2_old) < 1e-12 and xyz[1] == 0.0, (joint.get("name"), xyz)
        xyz[0] = a2
        _set_xyz(origin, xyz)
        moved += 1
    assert moved >= 1  # at least joint3
    link2 = next(lk for lk in root.findall("link") if lk.get("name") == "link2")
    inertial = link2.find("inertial")
    mass = float(inertial.find("mass").get("value"))
    com = _xyz(inertial.find("origin"))
    com[0] = a2 / 2
    _set_xyz(inertial.find("origin"), com)
    box = None
    for visual in link2.findall("visual"):
        geom = visual.find("geometry").find("box")
        if geom is None:
            continue
        size = [float(v) for v in geom.get("size").split()]
        size[0] = a2
        geom.set("size", " ".join(repr(v) for v in size))
        box = size
        vo = _xyz(visual.find("origin"))
        vo[0] = a2 / 2
        _set_xyz(visual.find("origin"), vo)
    assert box is not None
    lx, ly, lz = box
    inertia = inertial.find("inertia")  # solid cuboid about its centre of mass
    inertia.set("ixx", repr(mass / 12 * (ly**2 + lz**2)))
    inertia.set("iyy", repr(mass / 12 * (lx**2 + lz**2)))
    inertia.set("izz", repr(mass / 12 * (lx**2 + ly**2)))
    tree.write(dst, xml_declaration=True, encoding="utf-8")
    return dst


def write_study(folder: Path, runs: str, head: str = "", path: str = "short_path.toml") -> Path:
    """A study file in ``folder`` on the 3 s path (written beside it) with ``runs`` (TOML)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "short_path.toml").write_text(SHORT_PATH)
    study = folder / "study.toml"
    study.write_text(f'{head}\n[study]\nname = "test"\npath = "{path}"\n\n{textwrap.dedent(runs)}')
    return study


def study(scenario: Path, out: Path, *extra: str, figures: bool = False) -> list[str]:
    argv = ["study", "--scenario", str(scenario), "--out", str(out), "--quiet"]
    return argv + (["--no-figures"] if not figures else []) + list(extra)


def summary_of(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


PD_RUN = """
[[runs]]
name = "pd"
controller = "pd_gravity"
gains = { kp = [1000.0, 500.0, 2000.0, 100.0], kd = [200.0, 100.0, 250.0, 20.0] }
"""

CT_RUN = """
[[runs]]
name = "ct"
controller = "computed_torque"
gains = { kp = 50.0, kd = 150.0 }
"""


def check_arm(summary: dict, urdf: Path, a2: float) -> None:
    a1_ref, _ = reference_lengths()
    kin = summary["kinematics"]
    assert kin["a2"] == pytest.approx(a2, abs=1e-12)
    assert kin["a1"] == pytest.approx(a1_ref, abs=1e-12)
    rec = summary["provenance"]["urdf"]
    assert Path(rec["path"]) == urdf.resolve()
    assert rec["sha256"] == sha256(urdf)


# --- 1. another arm ----------------------------------------------------------------------


def test_edited_urdf_is_a_valid_scara(tmp_path) -> None:
    """The helper's arm: a SCARA with a2 = 0.6 m, a1 and the other links as the reference's,
    link 2 a heavier-inertia cuboid of the same mass."""
    urdf = edited_urdf(tmp_path / "arm.urdf")
    ref, arm = scara.load_robot(), scara.load_robot(urdf)
    gr, ga = scara.kinematics.geometry(ref), scara.kinematics.geometry(arm)
    assert ga.a2 == pytest.approx(A2_EDITED, abs=1e-12)
    assert ga.a1 == pytest.approx(gr.a1, abs=1e-12)
    assert ga.d0 == pytest.approx(gr.d0, abs=1e-12)
    m_ref = sum(i.mass for i in ref.model.inertias)
    m_arm = sum(i.mass for i in arm.model.inertias)
    assert m_arm == pytest.approx(m_ref, rel=1e-12)


def test_urdf_option_sets_the_arm(tmp_path) -> None:
    urdf = edited_urdf(tmp_path / "arm.urdf")
    scenario = write_study(tmp_path, PD_RUN + CT_RUN)
    assert main(study(scenario, tmp_path / "edited", "--jobs", "1", "--urdf", str(urdf))) == 0
    edited = summary_of(tmp_path / "edited")
    check_arm(edited, urdf, A2_EDITED)
    assert sorted(edited["control"]) == ["ct", "pd"]
    assert Path(edited["provenance"]["study_file"]["path"]) == scenario.resolve()

    # the same study without --urdf: the reference arm, as its file says
    assert main(study(scenario, tmp_path / "reference", "--jobs", "1")) == 0
    ref = summary_of(tmp_path / "reference")
    check_arm(ref, REFERENCE_URDF, reference_lengths()[1])
    # the arm changes the runs
    for name in ("pd", "ct"):
        e = edited["control"][name]["max_position_error_m"]
        r = ref["control"][name]["max_position_error_m"]
        assert math.isfinite(e) and math.isfinite(r) and e != r


def test_urdf_key_of_the_study_file_and_the_option_over_it(tmp_path, monkeypatch) -> None:
    folder = tmp_path / "study"
    folder.mkdir()
    urdf = edited_urdf(folder / "arm.urdf")
    scenario = write_study(folder, PD_RUN, head='urdf = "arm.urdf"')

    # from another folder: the key is relative to the study file, not to the current folder
    monkeypatch.chdir(tmp_path)
    assert main(study(scenario, tmp_path / "from_file", "--jobs", "1")) == 0
    check_arm(summary_of(tmp_path / "from_file"), urdf, A2_EDITED)

    # --urdf wins over the file's key (the reference arm here)
    argv = study(scenario, tmp_path / "option", "--jobs", "1", "--urdf", str(REFERENCE_URDF))
    assert main(argv) == 0
    check_arm(summary_of(tmp_path / "option"), REFERENCE_URDF, reference_lengths()[1])

    # --urdf is relative to the current folder
    other = edited_urdf(tmp_path / "other.urdf", a2=0.55)
    assert main(study(scenario, tmp_path / "relative", "--jobs", "1", "--urdf", "other.urdf")) == 0
    check_arm(summary_of(tmp_path / "relative"), other, 0.55)


def test_urdf_key_and_option_agree(tmp_path) -> None:
    """The edited arm through the file's key and through --urdf: the same results."""
    urdf = edited_urdf(tmp_path / "arm.urdf")
    keyed = write_study(tmp_path / "keyed", PD_RUN, head='urdf = "../arm.urdf"')
    plain = write_study(tmp_path / "plain", PD_RUN)
    assert main(study(keyed, tmp_path / "a", "--jobs", "1")) == 0
    assert main(study(plain, tmp_path / "b", "--jobs", "1", "--urdf", str(urdf))) == 0
    a, b = summary_of(tmp_path / "a"), summary_of(tmp_path / "b")
    check_arm(a, urdf, A2_EDITED)
    check_arm(b, urdf, A2_EDITED)
    assert a["kinematics"] == b["kinematics"]
    assert a["control"] == b["control"]


# --- 2. every registered controller ------------------------------------------------------


def test_a_run_of_every_registered_controller_with_default_gains(tmp_path) -> None:
    names = list(control.CONTROLLERS)
    assert len(names) >= 5
    runs = ""
    for i, name in enumerate(names):  # gains = {} and gains left out, alternately
        runs += f'[[runs]]\nname = "run_{name}"\ncontroller = "{name}"\n'
        runs += "gains = {}\n\n" if i % 2 == 0 else "\n"
    scenario = write_study(tmp_path, runs)
    out = tmp_path / "out"
    assert main(study(scenario, out)) == 0  # parallel workers (default jobs)
    ctrl = summary_of(out)["control"]
    assert sorted(ctrl) == sorted(f"run_{n}" for n in names)
    for name in names:
        m = ctrl[f"run_{name}"]
        assert m["controller"] == name
        assert math.isfinite(m["max_position_error_m"]), name
        assert m["max_position_error_m"] >= 0.0
        run = SimResult.load(out / "control" / f"run_{name}.npz")
        assert len(run.t) == round(3.0 / 0.001) + 1 and np.isfinite(run.tau).all(), name


# --- 3. a plug-in controller -------------------------------------------------------------

PLUGIN = '''
"""A plug-in controller: PD with gravity compensation in plain NumPy and Pinocchio."""

import numpy as np
import pinocchio as pin

from scara.control import JointSpaceController


class MyPD(JointSpaceController):
    name = "my_pd"
    title = "My PD with gravity compensation"

    def __init__(self, model, kp=1000.0, kd=200.0):
        super().__init__(model)
        n = model.model.nv
        self.kp = np.broadcast_to(np.asarray(kp, dtype=float), (n,)).copy()
        self.kd = np.broadcast_to(np.asarray(kd, dtype=float), (n,)).copy()

    def _after_prepare(self):
        self._m = self.model.model

    def torque(self, k, q, dq):
        g = pin.computeGeneralizedGravity(self._m, self.data, q)
        return self.kp * (self.q_d[k] - q) + self.kd * (self.dq_d[k] - dq) + np.asarray(g)

    def gains(self):
        return {"KP": self.kp.tolist(), "KD": self.kd.tolist()}
'''

PLUGIN_RUNS = (
    """
[[runs]]
name = "mine"
controller = "my_controllers:MyPD"
gains = { kp = [1000.0, 500.0, 2000.0, 100.0], kd = [200.0, 100.0, 250.0, 20.0] }
"""
    + PD_RUN
)


def check_plugin_metrics(summary: dict) -> None:
    """The plug-in is the same law as pd_gravity: the same run, to rounding."""
    ctrl = summary["control"]
    mine, pd = ctrl["mine"], ctrl["pd"]
    assert mine["controller"] == "my_controllers:MyPD"
    assert mine["gains"] == {
        "KP": [1000.0, 500.0, 2000.0, 100.0],
        "KD": [200.0, 100.0, 250.0, 20.0],
    }
    for key in ("max_position_error_m", "rms_position_error_m", "max_orientation_error_rad"):
        assert math.isfinite(mine[key])
        assert mine[key] == pytest.approx(pd[key], rel=1e-6, abs=1e-12), key
    assert np.allclose(mine["peak_torque"], pd["peak_torque"], rtol=1e-6)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_plugin_beside_the_study_file(tmp_path, monkeypatch, jobs) -> None:
    folder = tmp_path / "study"
    scenario = write_study(folder, PLUGIN_RUNS)
    (folder / "my_controllers.py").write_text(PLUGIN)
    monkeypatch.chdir(tmp_path)  # not the study's folder: found through the study file only
    # a stale module of the same name (another study's, or an older version) is not used:
    # the file beside the study file is
    monkeypatch.setitem(sys.modules, "my_controllers", types.ModuleType("my_controllers"))
    try:
        assert main(study(scenario, tmp_path / "out", "--jobs", jobs)) == 0
    finally:
        sys.modules.pop("my_controllers", None)
    assert str(folder) not in sys.path and str(folder.resolve()) not in sys.path
    check_plugin_metrics(summary_of(tmp_path / "out"))
    assert (tmp_path / "out" / "control" / "mine.npz").is_file()


def test_plugin_on_pythonpath_in_a_subprocess(tmp_path) -> None:
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    (plugins / "my_controllers.py").write_text(PLUGIN)
    scenario = write_study(tmp_path / "study", PLUGIN_RUNS)
    assert not (scenario.parent / "my_controllers.py").exists()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugins), str(ROOT)])}
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "scara.cli", *study(scenario, out, "--jobs", "1")]
    r = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    check_plugin_metrics(summary_of(out))

    # without PYTHONPATH the module is not found: exit status 2, one line naming it
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run(
        [sys.executable, "-m", "scara.cli", *study(scenario, tmp_path / "none")],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "my_controllers" in lines[0] and "runs[0]" in lines[0], lines
    assert not (tmp_path / "none").exists()


def test_plugin_report_section_and_figures(tmp_path) -> None:
    folder = tmp_path / "study"
    scenario = write_study(folder, '[[runs]]\nname = "mine"\ncontroller = "my_controllers:MyPD"\n')
    (folder / "my_controllers.py").write_text(PLUGIN)
    out = tmp_path / "out"
    try:
        assert main(study(scenario, out, "--jobs", "1", figures=True)) == 0
    finally:
        sys.modules.pop("my_controllers", None)
    summary = summary_of(out)
    assert math.isfinite(summary["control"]["mine"]["max_position_error_m"])
    report = (out / "report.md").read_text()
    headings = [line for line in report.splitlines() if line.startswith("### ")]
    assert any(h.endswith("My PD with gravity compensation") for h in headings), headings
    for kind in ("errors", "torques", "accelerations"):
        f = out / "figures" / f"my_pd_{kind}.png"
        assert f.is_file() and f.stat().st_size > 0, f
        assert f"figures/my_pd_{kind}.png" in report
    assert (out / "replay" / "mine.html").is_file()


# --- 4. bad run entries ------------------------------------------------------------------

BOOM = """
from scara.control import JointSpaceController


class Boom(JointSpaceController):
    name = "boom"

    def __init__(self, model, kp=1.0):
        super().__init__(model)
        raise RuntimeError("boom in __init__")

    def torque(self, k, q, dq):
        return q
"""


def _gains_of(cls: type) -> list[str]:
    return list(inspect.signature(cls.__init__).parameters)[2:]


BAD_RUNS = {
    "unknown controller": (
        '[[runs]]\nname = "a"\ncontroller = "nope"\n',
        ["runs[0]", "controller", "'nope'", *control.CONTROLLERS],
    ),
    "unknown gain": (
        '[[runs]]\nname = "a"\ncontroller = "robust"\ngains = { zeta = 1.0 }\n',
        ["runs[0]", "gains", "'zeta'", *_gains_of(control.CONTROLLERS["robust"])],
    ),
    "duplicate name": (
        '[[runs]]\nname = "a"\ncontroller = "robust"\n\n'
        '[[runs]]\nname = "a"\ncontroller = "adaptive"\n',
        ["runs[1]", "'a'", "twice"],
    ),
    "name not a file name": (
        '[[runs]]\nname = "../x"\ncontroller = "robust"\n',
        ["runs[0]", "name", "../x", "file name"],
    ),
    "reference on operational_space": (
        '[[runs]]\nname = "a"\ncontroller = "operational_space"\nreference = "inverse"\n',
        ["runs[0]", "reference", "operational_space"],
    ),
    "missing module": (
        '[[runs]]\nname = "a"\ncontroller = "nope.mod:X"\n',
        ["runs[0]", "controller", "nope.mod:X", "cannot import"],
    ),
    "not a controller": (
        '[[runs]]\nname = "a"\ncontroller = "os:getcwd"\n',
        ["runs[0]", "controller", "os:getcwd", "Controller"],
    ),
    "plug-in init raises": (
        '[[runs]]\nname = "a"\ncontroller = "boom_controllers:Boom"\n',
        ["runs[0]", "boom_controllers:Boom", "RuntimeError", "boom in __init__"],
    ),
    "disturbance length": (
        '[[runs]]\nname = "a"\ncontroller = "robust"\ndisturbance = [1.0, 2.0]\n',
        ["runs[0]", "disturbance", "2 values", "4 joints"],
    ),
    "empty runs": ("runs = []\n", ["runs", "empty", "[[runs]]"]),
    "old-style control table": (
        '[control.robust]\nkp = 50.0\nkd = 150.0\n\n[[runs]]\nname = "a"\ncontroller = "robust"\n',
        ["control.robust", "[[runs]]"],
    ),
}


@pytest.mark.parametrize("case", list(BAD_RUNS), ids=list(BAD_RUNS))
def test_bad_run_entry_is_one_line_and_status_2(tmp_path, capsys, case) -> None:
    runs, words = BAD_RUNS[case]
    if case == "empty runs":  # a top-level key: before the [study] table
        scenario = write_study(tmp_path, "", head=runs)
    else:
        scenario = write_study(tmp_path, runs)
    (tmp_path / "boom_controllers.py").write_text(BOOM)
    capsys.readouterr()
    try:
        status = main(study(scenario, tmp_path / "out", "--jobs", "1"))
    finally:
        sys.modules.pop("boom_controllers", None)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert status == 2, err
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith("scara: error: "), line
    assert str(scenario) in line, line
    missing = [w for w in words if w not in line]
    assert missing == [], line
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()  # refused before any output


# --- plug-ins: one module per study folder, unique figure files, errors during a run ------


def test_each_study_folder_gets_its_own_plugin_module(tmp_path, monkeypatch) -> None:
    """Two studies in one process, each with its own my_controllers.py (the second's KP
    halved): each runs its own code, not the module the first one left in sys.modules; an
    edit of the file between two studies is seen too."""
    monkeypatch.chdir(tmp_path)
    run = PLUGIN_RUNS.split(PD_RUN)[0]
    outs = {}
    for name, text in (("a", PLUGIN), ("b", PLUGIN.replace("self.kp * (", "0.5 * self.kp * ("))):
        (tmp_path / name).mkdir()
        (tmp_path / name / "my_controllers.py").write_text(text)
        scenario = write_study(tmp_path / name, run)
        assert main(study(scenario, tmp_path / f"out_{name}", "--jobs", "1")) == 0
        outs[name] = summary_of(tmp_path / f"out_{name}")["control"]["mine"]
    assert outs["a"]["max_position_error_m"] != outs["b"]["max_position_error_m"]
    # edit a's module (KP halved as in b): the next study in a/ follows the edit
    plugin_a = tmp_path / "a" / "my_controllers.py"
    plugin_a.write_text(plugin_a.read_text().replace("self.kp * (", "0.5 * self.kp * ("))
    os.utime(plugin_a, ns=(plugin_a.stat().st_atime_ns, plugin_a.stat().st_mtime_ns + 10**9))
    assert main(study(tmp_path / "a" / "study.toml", tmp_path / "out_a2", "--jobs", "1")) == 0
    again = summary_of(tmp_path / "out_a2")["control"]["mine"]
    assert again["max_position_error_m"] == outs["b"]["max_position_error_m"]


TWO_UNNAMED = """
import pinocchio as pin

from scara.control import JointSpaceController


class PlainPD(JointSpaceController):
    title = "Plain PD"  # no name: the base class's "controller"

    def torque(self, k, q, dq):
        g = pin.computeGeneralizedGravity(self.model.model, self.data, q)
        return 1000.0 * (self.q_d[k] - q) + 200.0 * (self.dq_d[k] - dq) + g


class SofterPD(PlainPD):
    title = "Softer PD"

    def torque(self, k, q, dq):
        return 0.5 * super().torque(k, q, dq)
"""


def test_plugins_without_a_name_get_figure_files_of_their_own(tmp_path) -> None:
    """Two plug-ins that keep the base's name (one a subclass of the other) and a plug-in
    called like a registered controller: each controller's figures have their own files,
    named after the study file's controller string, and its report section links its own."""
    (tmp_path / "unnamed.py").write_text(TWO_UNNAMED)
    (tmp_path / "clash.py").write_text(
        "from scara.control import ComputedTorqueController\n\n\n"
        "class Clash(ComputedTorqueController):\n    title = 'Clash'\n"
    )
    runs = "".join(
        f'\n[[runs]]\nname = "{n}"\ncontroller = "{c}"\n'
        for n, c in (("plain", "unnamed:PlainPD"), ("softer", "unnamed:SofterPD"),
                     ("ct", "computed_torque"), ("clash", "clash:Clash"))
    )  # fmt: skip
    scenario = write_study(tmp_path, runs)
    assert main(study(scenario, tmp_path / "out", "--jobs", "1", figures=True)) == 0
    figures = tmp_path / "out" / "figures"
    prefixes = ["unnamed_PlainPD", "unnamed_SofterPD", "computed_torque", "clash_Clash"]
    for prefix in prefixes:
        assert (figures / f"{prefix}_errors.png").is_file(), sorted(
            p.name for p in figures.iterdir()
        )
    report = (tmp_path / "out" / "report.md").read_text()
    for title, prefix in zip(
        ("Plain PD", "Softer PD", "Computed-torque control", "Clash"), prefixes
    ):
        section = report.split(f" {title}\n", 1)[1].split("\n### ", 1)[0]
        assert f"figures/{prefix}_errors.png" in section, title


def test_a_plugin_that_raises_during_a_run_is_a_one_line_error(tmp_path, capsys) -> None:
    """An exception in a plug-in's torque() is the plug-in's error (status 2, naming the run,
    the class, the step and the exception), not the package's internal error (status 3)."""
    (tmp_path / "flaky.py").write_text(
        "from scara.control import JointSpaceController\n\n\n"
        "class Flaky(JointSpaceController):\n"
        "    def torque(self, k, q, dq):\n"
        "        if k == 7:\n"
        "            raise ValueError('oops')\n"
        "        return 0 * q\n"
    )
    scenario = write_study(tmp_path, '[[runs]]\nname = "f"\ncontroller = "flaky:Flaky"\n')
    capsys.readouterr()
    for jobs in ("1", "2"):
        status = main(study(scenario, tmp_path / f"out{jobs}", "--jobs", jobs))
        err = capsys.readouterr().err.strip().splitlines()
        assert status == 2 and len(err) == 1, err
        assert "run 'f': the controller flaky:Flaky raised ValueError at step 7" in err[0]
        assert err[0].endswith("oops"), err[0]


# --- each worker receives a small picklable description of its run ---------------------


def _spawned(task):
    """Run ``task`` in a fresh interpreter (spawn: nothing inherited from this process)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(task).result(timeout=300)


def test_a_run_is_a_small_picklable_description_that_runs_anywhere(tmp_path) -> None:
    """The study's tasks are a few hundred bytes pickled (files by path, the run's entry), and
    a task run in a spawned interpreter, which has none of this process's state, gives the
    same arrays as the same task run here."""
    import pickle

    from scara.study_config import load_study

    from scara import study_runs

    edited = edited_urdf(tmp_path / "arm.urdf")
    scenario = write_study(tmp_path, PD_RUN + CT_RUN, head='urdf = "arm.urdf"')
    cfg = load_study(scenario)
    clik_tasks = study_runs.clik_tasks(cfg)
    ref = clik_tasks["second_order"]()
    ref.save(tmp_path / "clik" / "second_order.npz")
    tasks = study_runs.control_tasks(cfg, sweep=True, clik_dir=tmp_path / "clik")
    for task in [*clik_tasks.values(), *tasks.values()]:
        blob = pickle.dumps(task)
        assert len(blob) < 2000, (task, len(blob))
        assert pickle.loads(blob) == task
    assert tasks["pd"].urdf == str(edited) and tasks["pd"].run.controller == "pd_gravity"
    here, there = tasks["pd"](), _spawned(tasks["pd"])
    for key in ("q", "dq", "tau", "x"):
        assert np.array_equal(getattr(here, key), getattr(there, key)), key


def test_a_run_at_250_hz_controls_every_4_ms_on_the_1_ms_plant(tmp_path) -> None:
    """control_rate = 250 with study.dt = 1 ms: the controller's grid is 4 ms, the plant
    takes four 1 ms RK4 steps per control period; the run tracks like the 1 kHz one, a little
    worse (largest error within 2x of it, both finite)."""
    runs = PD_RUN + PD_RUN.replace('name = "pd"', 'name = "pd_250"').replace(
        "gains =", "control_rate = 250.0\ngains ="
    )
    scenario = write_study(tmp_path, runs)
    from scara.study_config import load_study

    specs = {r.name: r for r in load_study(scenario).runs}
    assert specs["pd_250"].substeps == 4 and specs["pd"].substeps == 1
    assert main(study(scenario, tmp_path / "out", "--jobs", "1")) == 0
    from scara.simulation import SimResult

    fast = SimResult.load(tmp_path / "out" / "control" / "pd.npz")
    slow = SimResult.load(tmp_path / "out" / "control" / "pd_250.npz")
    assert np.allclose(np.diff(slow.t), 0.004) and np.allclose(np.diff(fast.t), 0.001)
    e_fast = fast.metrics()["max_position_error_m"]
    e_slow = slow.metrics()["max_position_error_m"]
    assert e_fast <= 2 * e_slow and e_slow <= 2 * e_fast, (e_fast, e_slow)
