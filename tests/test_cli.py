"""The `scara` command line: `info`, and every failure as one line on stderr."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import pytest
from scara.urdf import write_variant

from scara.cli import main


def test_info_prints_model_derived_tables(capsys) -> None:
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert "joint3  prismatic  [0.5, 1.05] m" in out
    assert "DH table (from the model)" in out
    assert "2     0.5    pi     0      th2" in out
    assert "joint1  100      0.001         0.0001           10         1" in out


def test_info_follows_an_edited_urdf(tmp_path: Path, capsys) -> None:
    path = write_variant(
        tmp_path / "v.urdf",
        a1=0.4,
        a2=0.3,
        d0=0.8,
        masses={"link2": 12.0},
        motors={"joint4": {"rotorInertia": 1e-3}},
    )
    assert main(["info", "--urdf", str(path)]) == 0
    out = capsys.readouterr().out
    assert "0     0      0      0.8    0" in out
    assert "1     0.4    0      0      th1" in out
    assert "link2      12" in out
    assert "joint4  50       0.001" in out and "2.5" in out  # k_r^2 I_m = 2500 * 1e-3


@pytest.mark.parametrize(
    "argv, message",
    [
        (["info", "--urdf", "missing.urdf"], "file not found"),
        (["info", "--payload", "-2"], "payload must be"),
        (["info", "--ee-frame", "nope"], "frame 'nope' not found"),
    ],
)
def test_info_errors_are_one_line_with_nonzero_status(argv, message, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    "argv, line",
    [
        (
            ["study", "--jobs", "abc"],
            "scara study: error: argument --jobs: must be a whole number of worker processes "
            ">= 1, got 'abc'",
        ),
        (
            ["study", "--jobs", "0"],
            "scara study: error: argument --jobs: must be a whole number >= 1, got 0",
        ),
        (
            ["study", "--jobs", "-3"],
            "scara study: error: argument --jobs: must be a whole number >= 1, got -3",
        ),
        (
            ["info", "--payload", "heavy"],
            "scara info: error: argument --payload: must be a number, got 'heavy'",
        ),
        (
            ["study", "--bogus"],
            "scara: error: unrecognized arguments: --bogus (see 'scara --help')",
        ),
        ([], "scara: error: the following arguments are required: COMMAND (see 'scara --help')"),
    ],
)
def test_usage_errors_are_one_line_with_status_2(argv, line, capsys) -> None:
    assert main(argv) == 2
    assert capsys.readouterr().err.splitlines() == [line]


@pytest.fixture()
def short_scenario(tmp_path: Path) -> Path:
    from tests.conftest import SHORT_PATH

    path = tmp_path / "short.toml"
    path.write_text(SHORT_PATH)
    return path


@pytest.mark.parametrize(
    "out, message",
    [
        ("", "the output folder is an empty name"),
        ("/proc/x", "cannot write the output folder /proc/x: "),
        ("{file}", "is a file, not a folder"),
        ("{file}/sub", "cannot write the output folder {file}/sub: {file} is a file, not a folder"),
        ("{file}/a/b", "cannot write the output folder {file}/a/b: {file} is a file, not a folder"),
    ],
)
def test_bad_output_folders_are_one_line_errors(
    short_scenario: Path, out: str, message: str, capsys
) -> None:
    blocker = short_scenario.parent / "a-file"
    blocker.write_text("mine\n")
    out, message = out.format(file=blocker), message.format(file=blocker)
    argv = ["study", "--scenario", str(short_scenario), "--out", out, "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and message in err[0]
    assert blocker.read_text() == "mine\n"


def test_more_jobs_than_cores_are_capped_with_a_note(short_scenario: Path, capsys) -> None:
    from scara.study_runs import default_jobs

    out = short_scenario.parent / "out"
    argv = ["study", "--scenario", str(short_scenario), "--out", str(out), "--no-figures"]
    assert main(argv + ["--jobs", "10000"]) == 0
    n = default_jobs()
    err = capsys.readouterr().err
    cores = f"{n} usable core" + ("s" if n != 1 else "")
    assert f"--jobs 10000: only {cores}, using {n}" in err
    assert f"({n} process" in err and "(10000 processes)" not in err


def _raise(exc: BaseException):
    def describe(robot) -> str:
        raise exc

    return describe


@pytest.mark.parametrize(
    "exc, status, line",
    [
        (
            ZeroDivisionError("float division by zero"),
            3,
            "scara: internal error: ZeroDivisionError: float division by zero "
            "(set SCARA_DEBUG=1 for the traceback)",
        ),
        (
            PermissionError(13, "Permission denied", "/root/x"),
            2,
            "scara: error: /root/x: Permission denied",
        ),
        (MemoryError(), 2, "scara: error: out of memory"),
        (KeyboardInterrupt(), 130, "scara: interrupted"),
    ],
)
def test_unexpected_failures_are_one_line_too(monkeypatch, capsys, exc, status, line) -> None:
    monkeypatch.setattr("scara.info.describe", _raise(exc))
    assert main(["info"]) == status
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [line] and "Traceback" not in captured.err


def test_scara_debug_shows_the_traceback_of_an_internal_error(monkeypatch) -> None:
    monkeypatch.setattr("scara.info.describe", _raise(ZeroDivisionError("boom")))
    monkeypatch.setenv("SCARA_DEBUG", "1")
    with pytest.raises(ZeroDivisionError, match="boom"):
        main(["info"])


def test_warnings_add_no_line_to_an_error_and_one_line_each_on_success(monkeypatch, capsys) -> None:
    import warnings

    from scara.errors import ScaraError

    def failing(robot) -> str:
        warnings.warn("overflow encountered in multiply", RuntimeWarning, stacklevel=1)
        raise ScaraError("payload too heavy")

    monkeypatch.setattr("scara.info.describe", failing)
    assert main(["info"]) == 2
    assert capsys.readouterr().err.splitlines() == ["scara: error: payload too heavy"]

    def warning(robot) -> str:
        warnings.warn("overflow encountered in multiply", RuntimeWarning, stacklevel=1)
        return "table"

    monkeypatch.setattr("scara.info.describe", warning)
    assert main(["info"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "table\n"
    assert captured.err.splitlines() == [
        "scara: warning: RuntimeWarning: overflow encountered in multiply"
    ]


def test_sigterm_ends_a_command_with_one_line_and_restores_the_handlers(
    monkeypatch, capsys
) -> None:
    import os
    import signal

    def terminated(robot) -> str:
        os.kill(os.getpid(), signal.SIGTERM)
        return "not reached"

    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr("scara.info.describe", terminated)
    assert main(["info"]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err.splitlines() == ["scara: stopped by SIGTERM"]
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_ctrl_c_that_falls_in_a_garbage_collector_callback_still_stops_the_command(
    monkeypatch, capsys
) -> None:
    """The handler's KeyboardInterrupt raised inside a gc callback (as Dask's scheduler has
    one) is printed and lost by Python: the signal is sent again, and the command stops with
    its one line, not after its end (5 s of work here) nor with the callback's traceback."""
    import gc
    import signal
    import sys

    calls = []

    def callback(phase, info) -> None:
        if phase == "start" and not calls:
            calls.append(phase)
            signal.raise_signal(signal.SIGINT)  # the handler runs at the next instruction
            calls.append("after the signal")

    def busy(robot) -> str:
        gc.callbacks.append(callback)
        try:
            gc.collect()
            t0 = time.monotonic()
            while time.monotonic() - t0 < 5.0:
                sum(range(100))
        finally:
            gc.callbacks.remove(callback)
        return "not reached"

    hook = sys.unraisablehook
    monkeypatch.setattr("scara.info.describe", busy)
    assert main(["info"]) == 130
    assert calls == ["start"]  # the handler ran inside the callback, and the rest was cut
    assert capsys.readouterr().err.splitlines() == ["scara: interrupted"]
    assert sys.unraisablehook is hook


# --- help, defaults, messages and the default output folder (issue 17, items 9 and 10) ---


def test_help_has_no_markup_and_every_command_has_examples_and_defaults(capsys) -> None:
    from scara.cli import build_parser

    text = build_parser().format_help()
    assert "``" not in text and "COMMAND" in text
    for command in ("info", "study", "campaign", "identify", "cycle", "replay"):
        assert main([command, "--help"]) == 0
        out = capsys.readouterr().out
        assert "``" not in out
        assert "examples:" in out and out.count(f"scara {command}") >= 2, command
        assert "-v, --verbose" in out and "-q, --quiet" in out
    assert main(["identify", "--help"]) == 0
    out = capsys.readouterr().out
    for shown in ("(default: 3.0)", "(default: 4096)", "(default: 5)", "(default: 0.1)",
                  "(default: 1.0)"):  # fmt: skip
        assert shown in out, shown


def test_help_shows_the_default_of_every_option_that_takes_a_value() -> None:
    """Each option of each command that takes a value says its default, as a value or in
    words ("(default: the reference SCARA)")."""
    import argparse

    from scara.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    seen = 0
    for name, command in sub.choices.items():
        formatter = command._get_formatter()
        for action in command._actions:
            if not action.option_strings or action.nargs == 0:
                continue  # positional arguments and flags
            text = formatter._expand_help(action) if action.help else ""
            assert "(default" in text, f"scara {name} {action.option_strings[0]}: {text!r}"
            seen += 1
    assert seen >= 20


def test_the_default_output_folder_can_be_run_again(short_scenario: Path, monkeypatch,
                                                    capsys) -> None:  # fmt: skip
    """Without --out the study goes to results/seed-study and may replace a previous study
    there (the quick start runs twice); it names its report on its last line; anything else
    in the default folder is refused."""
    monkeypatch.chdir(short_scenario.parent)
    argv = ["study", "--scenario", str(short_scenario), "--no-figures", "-q"]
    assert main(argv) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == (
        "report: results/seed-study/report.html"  # --no-figures too: its tables and text
    )
    report = (short_scenario.parent / "results/seed-study/report.md").read_text()
    assert "## Provenance" in report and "<img" not in report and "replay/" not in report
    first = (short_scenario.parent / "results/seed-study/summary.json").stat().st_mtime_ns
    assert main(argv) == 0
    assert (short_scenario.parent / "results/seed-study/summary.json").stat().st_mtime_ns > first
    capsys.readouterr()
    # a folder of someone else's under the default name is never replaced
    other = short_scenario.parent / "elsewhere"
    other.mkdir()
    monkeypatch.chdir(other)
    (other / "results" / "seed-study").mkdir(parents=True)
    (other / "results" / "seed-study" / "notes.txt").write_text("mine\n")
    assert main(argv) == 2
    assert "not a result of scara" in capsys.readouterr().err
    assert (other / "results" / "seed-study" / "notes.txt").read_text() == "mine\n"


def test_quiet_and_verbose_set_the_logging_level(short_scenario: Path, tmp_path, capsys) -> None:
    out = tmp_path / "o"
    base = ["study", "--scenario", str(short_scenario), "--no-figures", "--out", str(out)]
    assert main(base + ["-v"]) == 0
    err = capsys.readouterr().err
    assert "scara: study: scenario" in err  # a debug message
    assert main(base + ["-q", "--overwrite"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert captured.out.strip() == f"report: {out}/report.html"


def test_the_run_stages_show_a_bar_across_runs_on_a_terminal(short_scenario: Path, tmp_path,
                                                               capsys, monkeypatch) -> None:  # fmt: skip
    """On a terminal (stderr taken for one here), a bar across the runs of each stage;
    captured (not a terminal), the same study prints its stage lines and no bar frame."""
    from scara.core import progress

    argv = ["study", "--scenario", str(short_scenario), "--no-figures", "--jobs", "1"]
    monkeypatch.setattr(progress, "on_terminal", lambda: True)
    assert main([*argv, "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert "CLIK:" in err and "control runs:" in err  # tqdm's bars, with the run's name
    assert "/5 [" in err  # the five CLIK runs counted
    monkeypatch.undo()
    assert main([*argv, "--out", str(tmp_path / "p")]) == 0
    err = capsys.readouterr().err
    assert "[1/6] kinematics" in err and "[6/6] report" in err
    assert "\r" not in err and "\x1b" not in err and "/5 [" not in err


@pytest.mark.parametrize(
    "sig, status, line",
    [
        (signal.SIGINT, 130, "scara: interrupted"),
        (signal.SIGTERM, 143, "scara: stopped by SIGTERM"),
    ],
)
def test_a_signal_while_the_command_line_module_loads_is_one_line(sig, status, line) -> None:
    """The console script (scara._entry, named in pyproject.toml) handles the stopping
    signals before it imports scara.cli: here a scara.cli that takes 30 s to load."""
    import subprocess

    import tomllib  # noqa: I001 (the standard library's, like subprocess)

    root = Path(__file__).resolve().parent.parent
    scripts = tomllib.loads((root / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["scara"] == "scara._entry:entry"
    code = (
        "import sys, time, types\n"
        "slow = types.ModuleType('scara.cli')\n"
        "slow.entry = lambda: (print('ready', flush=True), time.sleep(30))\n"
        "sys.modules['scara.cli'] = slow\n"
        "import scara._entry\n"
        "scara._entry.entry()\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=root)  # fmt: skip
    try:
        assert proc.stdout.readline().strip() == "ready"  # scara.cli is loading
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == status and err.splitlines() == [line], (proc.returncode, err)
