"""``[study] base = "seed"``: a study file's runs added to the seed study's (issue 30: a
plug-in compared with the seed controllers), and its one-line refusals."""

from __future__ import annotations

from pathlib import Path

import pytest

from scara.core.errors import ScenarioError

RUN = """
[[runs]]
name = "{name}"
controller = "pd_gravity"
gains = {{ kp = 400, kd = 40 }}
"""


def _study(tmp_path: Path, head: str, name: str = "mine") -> Path:
    path = tmp_path / "study.toml"
    path.write_text(head + RUN.format(name=name))
    return path


def test_base_seed_adds_the_files_runs_after_the_seeds(tmp_path) -> None:
    from scara.apps.study_config import load_study

    seed = load_study()
    cfg = load_study(_study(tmp_path, '[study]\nbase = "seed"\n'))
    assert [r.name for r in cfg.runs] == [*(r.name for r in seed.runs), "mine"]
    assert cfg.runs[:-1] == seed.runs  # the seed's runs as the seed study has them
    mine = cfg.runs[-1]
    assert mine.controller == "pd_gravity" and mine.gains == {"kp": 400, "kd": 40}
    assert mine.search_path == str(tmp_path.resolve())  # a plug-in is looked up beside the file
    # without base, the file's runs are the study's only runs (as before)
    alone = load_study(_study(tmp_path, ""))
    assert [r.name for r in alone.runs] == ["mine"]


def test_base_seed_without_runs_is_the_seeds_runs(tmp_path) -> None:
    from scara.apps.study_config import load_study

    path = tmp_path / "study.toml"
    path.write_text('[study]\nbase = "seed"\npayload = 2.0\n')
    cfg = load_study(path)
    assert [r.name for r in cfg.runs] == [r.name for r in load_study().runs]
    assert cfg.payload == 2.0


@pytest.mark.parametrize(
    "head, name, message",
    [
        ('[study]\nbase = "seed"\n', "pd_gravity",
         "runs[0]: the name 'pd_gravity' is a run of the seed study already"),
        ('[study]\nbase = "mine"\n', "x", "study.base must be 'seed'"),
        ("[study]\nbase = 1\n", "x", "study.base must be 'seed'"),
        ('[study]\nbasis = "seed"\n', "x", "allowed here: base, dt, name, path, payload"),
    ],
)  # fmt: skip
def test_bad_base_is_a_one_line_error(tmp_path, head, name, message) -> None:
    from scara.apps.study_config import load_study

    with pytest.raises(ScenarioError) as err:
        load_study(_study(tmp_path, head, name))
    text = str(err.value)
    assert message in text and "\n" not in text and str(tmp_path) in text
