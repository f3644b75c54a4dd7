"""Bad input to the identification (IdentifyOptions, identify, run_identify, scara identify):
refused before any work with a one-line ScaraError that names the option and its value.

No case runs an identification: the options are refused by ``checked()`` (or the arguments
by ``identify``/``run_identify``) before the arm is loaded.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scara.errors import InputError, OutputError, ResourceError, ScaraError
from scara.identification import steps
from scara.identification.pipeline import IdentifyOptions, identify, run_identify

BAD_OPTIONS = [
    # validation: a tuple (or list) of distinct known names
    ("validation", None),
    ("validation", 3),
    ("validation", "seed_path"),
    ("validation", ("seed_path", "nope")),
    ("validation", ("seed_path", "seed_path")),
    ("validation", (1,)),
    ("validation", {"seed_path": 1}),
    # whole numbers: ints or NumPy integers (or floats without a fraction), in range
    ("seed", -1),
    ("seed", "x"),
    ("seed", 1.5),
    ("seed", True),
    ("seed", None),
    ("seed", 2**64),
    ("max_iterations", -1),
    ("max_iterations", 0),
    ("max_iterations", "many"),
    ("max_iterations", 2.5),
    ("max_iterations", 10**9),
    ("harmonics", 5.5),
    ("harmonics", np.bool_(True)),
    ("harmonics", "5"),
    ("harmonics", 1e300),
    ("periods", 0),
    ("periods", np.float64(1.5)),
    ("periods", float("inf")),
    ("counts", 0),
    ("counts", -3),
    ("counts", 2.5),
    ("counts", "4096"),
    ("counts", 2**41),
    # booleans: True or False (NumPy's too), nothing else
    ("tracking", "no"),
    ("tracking", 1),
    ("tracking", None),
    ("coulomb", "maybe"),
    ("coulomb", 0),
    ("lenient", "yes"),
    ("lenient", 1.0),
    # floats: finite numbers in range
    ("payload", -1.0),
    ("payload", float("nan")),
    ("payload", 1e4),
    ("payload", "3"),
    ("payload", True),
    ("noise_scale", -0.5),
    ("noise_scale", float("inf")),
    ("noise_scale", None),
    ("noise_scale", 1e6),
    ("base_frequency", 0.0),
    ("base_frequency", -0.1),
    ("base_frequency", float("nan")),
    ("base_frequency", "0.1"),
    ("base_frequency", 100.0),  # beyond the filter's Nyquist limit at dt = 1 ms
    ("dt", 0.0),
    ("dt", -1e-3),
    ("dt", 1e-9),
    ("dt", 0.5),
    ("dt", float("nan")),
    ("dt", "1e-3"),
    # paths and names
    ("urdf", 3),
    ("urdf", ""),
    ("urdf", b"robot.urdf"),
    ("urdf", "bad\x00name.urdf"),
    ("ee_frame", ""),
    ("ee_frame", None),
    ("ee_frame", 7),
]


def _case_id(case: tuple[str, object]) -> str:
    field, value = case
    return f"{field}={' '.join(repr(value).split())[:30]}"


@pytest.mark.parametrize("field, value", BAD_OPTIONS, ids=[_case_id(c) for c in BAD_OPTIONS])
def test_a_bad_option_is_refused_by_checked_naming_it(field, value) -> None:
    with pytest.raises(ScaraError) as info:
        IdentifyOptions(**{field: value}).checked()
    message = str(info.value)
    assert field in message, message
    assert "\n" not in message
    assert type(info.value) is not ScaraError  # a subclass: InputError, ResourceError


def test_a_step_too_small_for_the_experiments_memory_is_a_resource_error() -> None:
    # 600 s at 2 us: 3e8 steps per experiment, far beyond any memory limit (8 GiB at most)
    with pytest.raises(ResourceError, match=r"dt = 2e-06 s"):
        IdentifyOptions(dt=2e-6, periods=60).checked()


def test_every_field_is_checked() -> None:
    """A bad value of each field of IdentifyOptions is among the cases above."""
    fields = {f.name for f in dataclasses.fields(IdentifyOptions)}
    assert fields == {field for field, _ in BAD_OPTIONS}


def test_good_values_of_other_types_are_accepted_in_canonical_types() -> None:
    o = IdentifyOptions(
        urdf=Path("robots/any.urdf"),  # a path: checked() does not read it
        payload=np.float32(2.0),
        noise_scale=np.int64(0),
        counts=np.int32(1024),
        seed=np.int64(7),
        harmonics=5.0,
        periods=np.int16(1),
        dt=np.float64(2e-3),
        coulomb=np.True_,
        validation=["seed_path"],
        tracking=np.False_,
        max_iterations=np.uint8(10),
        lenient=np.bool_(False),
    ).checked()
    assert isinstance(o.urdf, str)
    assert type(o.payload) is float and o.payload == 2.0
    assert type(o.noise_scale) is float
    for name in ("counts", "seed", "harmonics", "periods", "max_iterations"):
        assert type(getattr(o, name)) is int, name
    assert (o.seed, o.harmonics, o.max_iterations) == (7, 5, 10)
    for name in ("coulomb", "tracking", "lenient"):
        assert type(getattr(o, name)) is bool, name
    assert o.validation == ("seed_path",)
    assert IdentifyOptions(validation=(), coulomb=None, counts=None).checked().validation == ()
    assert math.isclose(IdentifyOptions().checked().dt, 1e-3)


@pytest.fixture()
def no_work(monkeypatch):
    """Fail the test if the identification starts (loads the arm or designs an excitation)."""

    def refuse(*args, **kwargs):
        raise AssertionError("the identification started")

    monkeypatch.setattr(steps, "load_robot", refuse)
    monkeypatch.setattr(steps.excitation, "design", refuse)


def test_identify_refuses_the_reported_options_before_any_work(no_work) -> None:
    opts = IdentifyOptions(tracking="no", max_iterations=1, validation=(), harmonics=2,
                           periods=1, base_frequency=0.5, payload=0)  # fmt: skip
    with pytest.raises(InputError, match="tracking must be True or False, got str 'no'"):
        identify(opts)


@pytest.mark.parametrize(
    "call, words",
    [
        (lambda tmp: identify("fast"), "options must be a scara.identification"),
        (lambda tmp: identify(3), "options must be"),
        (lambda tmp: identify({"payload": 1}), "IdentifyOptions(**mapping)"),
        (lambda tmp: identify(IdentifyOptions(), out=3), "out must be a folder path"),
        (lambda tmp: identify(IdentifyOptions(), progress="yes"), "progress must be True"),
        (lambda tmp: run_identify({"payload": 1}, out=tmp / "o"), "options must be"),
        (lambda tmp: run_identify("fast", out=tmp / "o"), "got str 'fast'"),
        (lambda tmp: run_identify(IdentifyOptions(), out=None), "out must be a folder path"),
        (lambda tmp: run_identify(IdentifyOptions(), out=tmp / "o", overwrite="y"), "overwrite"),
        (lambda tmp: run_identify(IdentifyOptions(), out=tmp / "o", figures=1), "figures"),
        (lambda tmp: run_identify(IdentifyOptions(seed=-1), out=tmp / "o"), "seed"),
    ],
)
def test_identify_and_run_identify_refuse_bad_arguments(call, words, tmp_path, no_work) -> None:
    with pytest.raises(InputError) as info:
        call(tmp_path)
    assert words in str(info.value), str(info.value)
    assert not (tmp_path / "o").exists()


def test_identify_into_a_missing_folder_is_refused_before_any_work(tmp_path, no_work) -> None:
    with pytest.raises(OutputError, match="out must be an existing folder"):
        identify(IdentifyOptions(), out=tmp_path / "missing")


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--seed", str(10**20)], "seed must be at most"),
        (["--ee-frame", ""], "ee_frame must be a frame name"),
        (["--periods", "100000"], "periods = 100000"),
    ],
)
def test_cli_refuses_in_one_line_with_status_2(argv, words, tmp_path, capsys, no_work) -> None:
    from scara.cli import main

    out = tmp_path / "out"
    try:
        status = main(["identify", "--out", str(out), "--quiet", *argv])
    except SystemExit as exc:  # the CLI returns its status; accept a raised one too
        status = exc.code
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert status == 2
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("scara: error: ") and words in lines[0], lines[0]
    assert "Traceback" not in captured.err + captured.out
    assert not out.exists()
