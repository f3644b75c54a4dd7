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


def _blocks() -> tuple[str, str]:
    text = README.read_text()
    section = text.split("## Adding a controller", 1)[1].split("\n## ", 1)[0]
    code = re.findall(r"```(\w+)\n(.*?)```", section, flags=re.S)
    python = next(body for lang, body in code if lang == "python")
    toml = next(body for lang, body in code if lang == "toml")
    return python, toml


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
