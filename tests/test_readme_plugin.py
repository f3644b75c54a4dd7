"""The README's plug-in controller example, run as the README says (issue: a newcomer adds a
controller from the README alone).

The two code blocks under "## Adding a controller" are taken from README.md as they are: the
module is written beside the study file, the study file gets a 3 s path instead of the seed's
60 s one (the only change), and `scara study` runs it without PYTHONPATH.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

from scara.cli import main
from tests.conftest import SHORT_PATH

README = Path(__file__).resolve().parents[1] / "README.md"


def _code() -> list[tuple[str, str]]:
    text = README.read_text()
    section = text.split("## Adding a controller", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```(\w+)\n(.*?)```", section, flags=re.S)


def _blocks() -> tuple[str, str]:
    code = _code()
    python = next(body for lang, body in code if lang == "python")
    toml = next(body for lang, body in code if lang == "toml")
    return python, toml


def test_the_plugins_own_view_draws_its_figures_and_writes_its_paragraph(
    tmp_path: Path, capfd
) -> None:
    """The README's second Python block, added below the controller as it says: the study
    draws the view's two figures (not the default three) and prints its paragraph."""
    python, toml = _blocks()
    view = [body for lang, body in _code() if lang == "python"][1]
    assert view.startswith("# my_controllers.py, below the controller")
    (tmp_path / "my_controllers.py").write_text(python + "\n\n" + view)
    (tmp_path / "short.toml").write_text(SHORT_PATH)
    study = tmp_path / "my_study.toml"
    study.write_text('[study]\npath = "short.toml"\n\n' + toml)
    out = tmp_path / "out"
    argv = ["study", "--scenario", str(study), "--out", str(out), "--quiet", "--jobs", "1"]
    assert main(argv) == 0, capfd.readouterr().err
    figures = {p.name for p in (out / "figures").glob("joint_pd_*.png")}
    assert figures == {"joint_pd_errors.png", "joint_pd_torques.png"}
    report = (out / "report.md").read_text()
    assert re.search(r"\*\*Conclusion\.\*\* The joint PD stays within \d+\.\d mm\.", report)


def test_the_example_is_about_twenty_lines() -> None:
    python, toml = _blocks()
    assert python.startswith("# my_controllers.py") and toml.startswith("# my_study.toml")
    lines = [ln for ln in python.splitlines() if ln.strip() and not ln.startswith("#")]
    assert len(lines) <= 20, len(lines)


def test_the_readme_plugin_runs_in_a_study(tmp_path: Path, capfd) -> None:
    python, toml = _blocks()
    (tmp_path / "my_controllers.py").write_text(python)
    (tmp_path / "short.toml").write_text(SHORT_PATH)
    study = tmp_path / "my_study.toml"
    study.write_text('[study]\npath = "short.toml"\n\n' + toml)
    out = tmp_path / "out"
    argv = ["study", "--scenario", str(study), "--out", str(out), "--no-figures", "--quiet"]
    assert main([*argv, "--jobs", "1"]) == 0, capfd.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["control"]) == ["joint_pd"]
    run = summary["control"]["joint_pd"]
    assert run["controller"] == "my_controllers:JointPD"
    assert run["gains"] == {"KP": 1500.0, "KD": 250.0}
    # PD with gravity on a 3 s path from rest at the reference: millimetres, not a divergence
    assert math.isfinite(run["max_position_error_m"]) and run["max_position_error_m"] < 0.05
    assert (out / "control" / "joint_pd.npz").is_file()


def test_the_readmes_compiled_plugin_runs_compiled_and_tracks(tmp_path: Path, monkeypatch):
    """The README's third Python block (the compiled PD) as a module: its run goes through
    the compiled loop (scara.control.base.compiled_law) and equals the first block's Python
    PD to 1e-9 m (the same law, stepped from Python)."""
    import sys

    import numpy as np
    from scara.control.base import compiled_law

    import scara
    from scara import clik, simulation

    blocks = [body for lang, body in _code() if lang == "python"]
    (tmp_path / "my_controllers.py").write_text(blocks[0])
    (tmp_path / "my_fast_controllers.py").write_text(blocks[2])
    monkeypatch.syspath_prepend(str(tmp_path))
    for mod in ("my_controllers", "my_fast_controllers"):
        sys.modules.pop(mod, None)
    import my_controllers
    import my_fast_controllers

    model = scara.load_robot()
    traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    ref = clik.solve(model, traj, "second_order", duration=2.0)
    fast = my_fast_controllers.FastJointPD(model, kp=1500.0, kd=250.0)
    run = simulation.simulate(model, fast, ref, duration=2.0)
    assert compiled_law(fast) is not None
    slow = simulation.simulate(
        model, my_controllers.JointPD(model, kp=1500.0, kd=250.0), ref, duration=2.0
    )
    assert np.abs(run.q - slow.q).max() < 1e-9
    assert run.metrics()["max_position_error_m"] < 0.05
