"""Fault injection on the campaign (scara.campaign): every bad input is a one-line ScaraError
that names the key or argument and the value, raised before any Dask cluster starts.

Each case mutates the campaign of tests/test_campaign.py (a file, an argument of
:func:`load_campaign` / :func:`run_campaign`, a table or sample of
:mod:`scara.campaign.uncertainty`) and asserts the exception type, that it is a
:class:`~scara.errors.ScaraError` and no bare builtin error, and that the message names the
key; the command-line cases assert exit status 2, exactly one line on stderr and no
traceback. No case runs a campaign: a check that fails after a cluster started would fail the
test (:func:`no_cluster`), and the one that used to hang runs in a subprocess with a timeout.
"""

from __future__ import annotations

import errno
import re
import subprocess
import sys
import time

import numpy as np
import pytest
from scara.campaign import runner
from scara.campaign.runner import check_run_arguments, check_scheduler, load_campaign, run_campaign
from scara.campaign.uncertainty import (
    PAYLOAD_MAX,
    Q0_OFFSET_MAX,
    SCALE_MAX,
    Dist,
    Uncertainty,
    perturbed_plant,
)
from scara.errors import InputError, ScaraError, ScenarioError

import scara
from scara.cli import main
from tests.test_campaign import CAMPAIGN, _files

HEAD = '[campaign]\nstudy = "study.toml"\nsamples = 2\n'


def _campaign(tmp_path, text: str):
    return _files(tmp_path, text)


def _one_line(exc: BaseException) -> str:
    text = str(exc)
    assert isinstance(exc, ScaraError), type(exc)
    assert "\n" not in text and text.strip(), text
    return text


@pytest.fixture()
def no_cluster(monkeypatch):
    """Any Dask cluster the campaign would start fails the test instead."""

    def refuse(*args, **kwargs):
        raise AssertionError("a Dask cluster was started for a bad input")

    monkeypatch.setattr(runner, "_Cluster", refuse)


@pytest.fixture()
def cfg(tmp_path):
    return load_campaign(_campaign(tmp_path, CAMPAIGN), samples=1)


def _cli_one_line(argv: list[str], capfd) -> str:
    """``scara <argv>``: exit status 2 and one line on stderr (returned), no traceback."""
    rc = main(argv)
    out, err = capfd.readouterr()
    assert rc == 2, f"exit status {rc}, stderr {err!r}"
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and err.startswith("scara: error: "), err
    return err


# --- 1. distribution parameters: finite, plausible magnitudes ----------------------------------


@pytest.mark.parametrize(
    "table, pattern",
    [
        (
            {"q0_offset": {"dist": "uniform", "low": -1.7e308, "high": 1.7e308}},
            r"uncertainty\.q0_offset\.low: must be within \+-1000 rad or m, got -1\.7e\+308",
        ),
        (
            {"q0_offset": {"dist": "uniform", "low": -1.0, "high": 2e3}},
            r"uncertainty\.q0_offset\.high: .*got 2000\.0",
        ),
        (
            {"q0_offset": {"dist": "normal", "mean": 0.0, "std": 1e308}},
            r"uncertainty\.q0_offset\.std: must be at most 1000 rad or m, got 1e\+308",
        ),
        (
            {"q0_offset": {"dist": "normal", "mean": 0.0, "std": 200.0}},
            r"uncertainty\.q0_offset: a normal of mean 0\.0 and std 200\.0 reaches 1200",
        ),
        (
            {"q0_offset": {"dist": "truncnormal", "mean": 0, "std": 1e-300, "low": 1, "high": 2}},
            r"uncertainty\.q0_offset: \[low, high\] = \[1\.0, 2\.0\] is too narrow .*1e-300",
        ),
        (
            {"mass_scale": {"dist": "truncnormal", "mean": 1, "std": 1e-12, "low": 1.1, "high": 2}},
            r"uncertainty\.mass_scale: \[low, high\] = \[1\.1, 2\.0\] .*more than 1e\+09 std",
        ),
        (
            {"payload": {"dist": "uniform", "low": 0.0, "high": 1e300}},
            r"uncertainty\.payload\.high: must be at most 1e\+09 kg, got 1e\+300",
        ),
        (
            {"viscous_scale": {"dist": "uniform", "low": 0.5, "high": 1e300}},
            r"uncertainty\.viscous_scale\.high: must be at most 1000, got 1e\+300",
        ),
        (
            {"mass_scale": {"dist": "truncnormal", "mean": 1e300, "std": 1, "low": 1, "high": 2}},
            r"uncertainty\.mass_scale\.mean: must be within \+-1000, got 1e\+300",
        ),
        ({"payload": 10**400}, r"uncertainty\.payload: must be a finite number, got 1000"),
        ({"payload": {"dist": [1]}}, r"uncertainty\.payload: dist must be one of .* got \[1\]"),
    ],
)
def test_distributions_beyond_plausible_magnitudes_are_refused(table, pattern) -> None:
    with pytest.raises(ScenarioError) as info:
        Uncertainty.from_dict(table)
    assert re.search(pattern, _one_line(info.value)), str(info.value)


def test_the_widest_accepted_distributions_draw_finite_values() -> None:
    """At the bounds every draw is finite (no OverflowError of NumPy's uniform)."""
    u = Uncertainty.from_dict(
        {
            "q0_offset": {"dist": "uniform", "low": -Q0_OFFSET_MAX, "high": Q0_OFFSET_MAX},
            "payload": {"dist": "uniform", "low": 0.0, "high": PAYLOAD_MAX},
            "mass_scale": {
                "dist": "truncnormal",
                "mean": 1.0,
                "std": 100.0,
                "low": 1e-3,
                "high": SCALE_MAX,
            },  # fmt: skip
            "viscous_scale": {
                "dist": "truncnormal",
                "mean": 1.0,
                "std": 1.0,
                "low": 2.0,
                "high": 3.0,
            },  # fmt: skip
        }
    )
    for i in range(20):
        d = u.draw(0, i)
        assert all(np.isfinite(v) for v in d.values()), d
        assert abs(d["q0_offset_1"]) <= Q0_OFFSET_MAX and 2.0 <= d["viscous_scale"] <= 3.0


def test_cli_huge_uniform_offsets_are_one_line_exit_2(tmp_path, capfd) -> None:
    text = HEAD + '[uncertainty]\nq0_offset = { dist = "uniform", low = -1.7e308, high = 1.7e308 }'
    config = _campaign(tmp_path, text)
    argv = ["campaign", str(config), "--samples", "1", "--workers", "1", "--quiet"]
    err = _cli_one_line([*argv, "--out", str(tmp_path / "out")], capfd)
    assert "uncertainty.q0_offset.low" in err and "-1.7e+308" in err, err
    assert not (tmp_path / "out").exists()


# --- 2. scheduler addresses: Dask's remote protocols only, any Client error wrapped -----------


@pytest.mark.parametrize(
    "address, pattern",
    [
        ("foo://127.0.0.1:8786", r"--scheduler 'foo://127.0.0.1:8786': protocol 'foo'"),
        ("inproc://127.0.0.1:8786", r"--scheduler 'inproc://127.0.0.1:8786': protocol 'inproc'"),
        (8786, r"--scheduler must be .*\(a str\).*got int 8786"),
        ("tcp://a b:8786", r"--scheduler must be .*got str 'tcp://a b:8786'"),
        ("tcp://127.0.0.1:\uff18\uff17", r"--scheduler must be .*PROTOCOL://HOST:PORT"),
    ],
)
def test_a_scheduler_of_an_unknown_protocol_is_refused(address, pattern) -> None:
    with pytest.raises(InputError) as info:
        check_scheduler(address)
    assert re.search(pattern, _one_line(info.value)), str(info.value)


def test_the_accepted_protocols_are_dasks_remote_ones() -> None:
    from distributed.comm.registry import backends

    known = runner.schemes()
    assert "tcp" in known and "inproc" not in known
    assert set(known) <= set(backends) | {"ucxx"}
    for scheme in known:
        check_scheduler(f"{scheme}://127.0.0.1:8786")


def test_run_campaign_refuses_an_unknown_protocol_before_any_cluster(
    cfg, tmp_path, no_cluster
) -> None:
    with pytest.raises(InputError, match=r"--scheduler 'foo://127.0.0.1:8786'") as info:
        run_campaign(cfg, tmp_path / "out", scheduler="foo://127.0.0.1:8786", report=False)
    _one_line(info.value)
    assert not (tmp_path / "out").exists() and not (tmp_path / ".scara-partial.out").exists()


@pytest.mark.parametrize("address", ["foo://127.0.0.1:8786", "inproc://127.0.0.1:8786"])
def test_cli_unknown_scheduler_protocols_are_one_line_exit_2(tmp_path, capfd, address) -> None:
    config = _campaign(tmp_path, CAMPAIGN)
    argv = ["campaign", str(config), "--samples", "1", "--scheduler", address, "--quiet"]
    err = _cli_one_line([*argv, "--out", str(tmp_path / "out")], capfd)
    assert f"--scheduler {address!r}" in err, err


def test_any_error_of_the_dask_client_is_a_one_line_scara_error(cfg, tmp_path, monkeypatch) -> None:
    """distributed.Client raising something else than OSError (a ValueError of an address it
    cannot parse, a TypeError of a TLS scheduler without a security configuration)."""
    import distributed

    def broken(*args, **kwargs):
        raise ValueError("not enough values to unpack\n(expected 2, got 1)")

    monkeypatch.setattr(distributed, "Client", broken)
    monkeypatch.setattr(runner, "_write_references", lambda cfg, folder: None)
    address = "tcp://127.0.0.1:8786"
    with pytest.raises(ScaraError) as info:
        run_campaign(cfg, tmp_path / "out", scheduler=address, report=False)
    text = _one_line(info.value)
    assert f"--scheduler {address}" in text and "ValueError: not enough values" in text, text
    assert not (tmp_path / "out").exists()


# --- 3. argument types --------------------------------------------------------------------------


def test_load_campaign_refuses_what_is_not_a_path() -> None:
    for bad in (None, 3, b"c.toml"):
        with pytest.raises(InputError, match=r"^path must be a campaign file path") as info:
            load_campaign(bad)
        _one_line(info.value)


def test_run_campaign_on_a_path_says_to_load_it_first(tmp_path, no_cluster) -> None:
    config = _campaign(tmp_path, CAMPAIGN)
    with pytest.raises(InputError) as info:
        run_campaign(str(config), tmp_path / "out")
    text = _one_line(info.value)
    assert text.startswith("cfg must be a campaign loaded by")
    assert f"run_campaign(load_campaign({str(config)!r}), out)" in text
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        ({"workers": "2"}, r"^workers must be a whole number in \[1, \d+\].*got str '2'"),
        ({"workers": 2.0}, r"^workers must be a whole number .*got float 2\.0"),
        ({"workers": True}, r"^workers must be a whole number .*got bool True"),
        ({"batch_rows": "5"}, r"^batch_rows must be a whole number in \[1, .*got str '5'"),
        ({"report": "no"}, r"^report must be True or False, got str 'no'"),
        ({"overwrite": 1}, r"^overwrite must be True or False, got int 1"),
        ({"progress": None}, r"^progress must be True or False, got NoneType None"),
        ({"out": None}, r"^out must be a folder path .*got NoneType None"),
    ],
)
def test_run_campaign_refuses_arguments_of_the_wrong_type(
    cfg, tmp_path, no_cluster, kwargs, pattern
) -> None:
    args = {"out": tmp_path / "out", **kwargs}
    with pytest.raises(InputError) as info:
        run_campaign(cfg, **args)
    assert re.search(pattern, _one_line(info.value)), str(info.value)
    assert not (tmp_path / "out").exists()


def test_perturbed_plant_refuses_what_is_not_a_sample(robot) -> None:
    with pytest.raises(InputError, match=r"^sample must be a mapping .*got list \[\('mass_scale'"):
        perturbed_plant(robot, [("mass_scale", 1.0)])
    with pytest.raises(InputError, match=r"^sample key 'payload' is not a sampled parameter"):
        perturbed_plant(robot, {"payload": 1.0})  # a typo of payload_kg, no longer ignored
    with pytest.raises(InputError, match=r"^sample key 3 is not"):
        perturbed_plant(robot, {3: 1.0})
    with pytest.raises(InputError, match=r"^sample 'mass_scale': must be a number, got '1'"):
        perturbed_plant(robot, {"mass_scale": "1"})
    with pytest.raises(InputError, match=r"^sample 'mass_scale_': no link ''; links: base_link"):
        perturbed_plant(robot, {"mass_scale_": 2.0})


def test_dist_and_uncertainty_refuse_unknown_arguments() -> None:
    with pytest.raises(
        InputError, match=r"^sign must be one of 'any', 'nonneg', 'pos', got 'positive'"
    ):
        Dist.parse(1.0, "x", sign="positive")
    with pytest.raises(InputError, match=r"^sign must be one of .*got \['pos'\]"):
        Dist.parse(1.0, "x", sign=["pos"])
    with pytest.raises(InputError, match=r"^bound must be a finite number > 0, got nan"):
        Dist.parse(1.0, "x", bound=float("nan"))
    with pytest.raises(InputError, match=r"^where must be a key name"):
        Dist.parse(1.0, None)
    with pytest.raises(InputError, match=r"^n_joints must be an integer, got str '4'"):
        Uncertainty.from_dict({}, n_joints="4")
    with pytest.raises(InputError, match=r"^n_joints must be at most 256"):
        Uncertainty.from_dict({}, n_joints=10**9)


# --- 4. workers and batch sizes: >= 1, before any cluster starts --------------------------------


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        ({"workers": -1}, r"^workers must be a whole number in \[1, \d+\].*got int -1"),
        ({"workers": 0}, r"^workers must be a whole number .*got int 0"),
        ({"workers": 10**6}, r"^workers must be a whole number .*got int 1000000"),
        ({"batch_rows": -5}, r"^batch_rows must be a whole number in \[1, .*got int -5"),
        ({"batch_rows": 0}, r"^batch_rows must be a whole number .*got int 0"),
    ],
)
def test_run_campaign_refuses_workers_and_batches_below_one(
    cfg, tmp_path, no_cluster, kwargs, pattern
) -> None:
    start = time.monotonic()
    with pytest.raises(InputError) as info:
        run_campaign(cfg, tmp_path / "out", report=False, **kwargs)
    assert re.search(pattern, _one_line(info.value)), str(info.value)
    assert time.monotonic() - start < 5.0
    assert not (tmp_path / "out").exists() and not (tmp_path / ".scara-partial.out").exists()


def test_negative_workers_no_longer_hang(tmp_path) -> None:
    """The case that never returned, in a process of its own with a timeout."""
    config = _campaign(tmp_path, CAMPAIGN)
    code = (
        "import sys\n"
        "from scara.campaign.runner import load_campaign, run_campaign\n"
        "from scara.errors import InputError\n"
        "try:\n"
        f"    run_campaign(load_campaign({str(config)!r}, samples=1), {str(tmp_path / 'out')!r},"
        " workers=-1, report=False)\n"
        "except InputError as exc:\n"
        "    print(exc, file=sys.stderr)\n"
        "    sys.exit(2)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("workers must be a whole number") and "-1" in done.stderr
    assert not (tmp_path / "out").exists()


def test_cli_too_many_workers_is_one_line_exit_2(tmp_path, capfd, no_cluster) -> None:
    config = _campaign(tmp_path, CAMPAIGN)
    argv = ["campaign", str(config), "--samples", "1", "--workers", "100000", "--quiet"]
    err = _cli_one_line([*argv, "--out", str(tmp_path / "out")], capfd)
    assert "workers must be a whole number" in err and "100000" in err, err


# --- 5. per-link mass scales of links the arm does not have --------------------------------------


def test_an_unknown_link_is_refused_when_the_campaign_loads(tmp_path) -> None:
    config = _campaign(tmp_path, HEAD + "[uncertainty]\nmass_scale = { link1 = 1.1, link99 = 1.1 }")
    with pytest.raises(ScenarioError) as info:
        load_campaign(config)
    text = _one_line(info.value)
    assert "uncertainty.mass_scale.link99: no link 'link99'" in text, text
    assert "links: base_link, link1, motor2, link2" in text and str(config) in text


def test_cli_unknown_link_is_one_line_exit_2(tmp_path, capfd) -> None:
    config = _campaign(tmp_path, HEAD + "[uncertainty]\nmass_scale = { link99 = 1.1 }")
    argv = ["campaign", str(config), "--samples", "1", "--workers", "1", "--quiet"]
    err = _cli_one_line([*argv, "--out", str(tmp_path / "out")], capfd)
    assert "uncertainty.mass_scale.link99" in err and "'link99'" in err, err


def test_check_robot_names_the_link(robot) -> None:
    u = Uncertainty.from_dict({"mass_scale": {"motor3": 1.1, "nope": 0.9}})
    with pytest.raises(ScenarioError, match=r"^uncertainty\.mass_scale\.nope: no link 'nope'"):
        u.check_robot(robot)
    Uncertainty.from_dict({"mass_scale": {"motor3": 1.1}}).check_robot(robot)


# --- 6. fixed values beyond plausible bounds --------------------------------------------------


@pytest.mark.parametrize(
    "line, pattern",
    [
        ("payload = 1e300", r"uncertainty\.payload: must be at most 1e\+09 kg, got 1e\+300"),
        ("mass_scale = 1e300", r"uncertainty\.mass_scale: must be at most 1000, got 1e\+300"),
        ("q0_offset = 1e300", r"uncertainty\.q0_offset: must be within \+-1000 rad or m, got 1e"),
        ("coulomb_scale = 5e3", r"uncertainty\.coulomb_scale: must be at most 1000, got 5000\.0"),
        ("mass_scale = { link1 = 1e300 }", r"uncertainty\.mass_scale\.link1: must be at most 1000"),
        (
            'payload = { dist = "uniform", low = 0.0, high = 1e9 }',  # + the study's 3 kg
            r"uncertainty\.payload: up to 1e\+09 kg on top of a payload of 3 kg .* beyond 1e\+09",
        ),
    ],
)
def test_implausible_fixed_values_are_refused_when_the_campaign_loads(
    tmp_path, line, pattern
) -> None:
    config = _campaign(tmp_path, HEAD + "[uncertainty]\n" + line)
    with pytest.raises(ScenarioError) as info:
        load_campaign(config)
    assert re.search(pattern, _one_line(info.value)), str(info.value)


def test_cli_implausible_payload_is_one_line_exit_2(tmp_path, capfd) -> None:
    config = _campaign(tmp_path, HEAD + "[uncertainty]\npayload = 1e300")
    argv = ["campaign", str(config), "--samples", "1", "--workers", "1", "--quiet"]
    err = _cli_one_line([*argv, "--out", str(tmp_path / "out")], capfd)
    assert "uncertainty.payload" in err and "1e+300" in err, err


def test_the_payload_bound_is_load_robots(robot) -> None:
    from scara.robot import MAX_MAGNITUDE

    assert PAYLOAD_MAX is MAX_MAGNITUDE
    with pytest.raises(InputError, match="payload"):
        scara.load_robot(payload=PAYLOAD_MAX * 2)
    assert perturbed_plant(robot, {"payload_kg": PAYLOAD_MAX}).payload == PAYLOAD_MAX


@pytest.mark.parametrize(
    "sample, pattern",
    [
        ({"payload_kg": 1e300}, r"^sample 'payload_kg': must be at most 1e\+09 kg, got 1e\+300"),
        ({"mass_scale": 1e300}, r"^sample 'mass_scale': must be at most 1000, got 1e\+300"),
        ({"mass_scale_link1": 5e3}, r"^sample 'mass_scale_link1': must be at most 1000"),
        ({"viscous_scale": 10**400}, r"^sample 'viscous_scale': must be finite and > 0, got 1000"),
        ({"q0_offset_1": 1e300}, r"^sample 'q0_offset_1': must be within \+-1000 \(rad or m\)"),
        ({"noise_seed": float("nan")}, r"^sample 'noise_seed': must be a finite number, got nan"),
    ],
)
def test_perturbed_plant_refuses_implausible_values(robot, sample, pattern) -> None:
    with pytest.raises(InputError) as info:
        perturbed_plant(robot, sample)
    assert re.search(pattern, _one_line(info.value)), str(info.value)


def test_perturbed_plant_refuses_a_total_payload_beyond_the_bound() -> None:
    loaded = scara.load_robot(payload=PAYLOAD_MAX)
    with pytest.raises(InputError, match=r"^sample 'payload_kg' = 1 kg with the robot's payload"):
        perturbed_plant(loaded, {"payload_kg": 1.0})


# --- 7. a run listed twice --------------------------------------------------------------------


def test_a_run_listed_twice_is_refused(tmp_path, capfd) -> None:
    config = _campaign(tmp_path, HEAD + 'runs = ["ct", "pd", "ct"]')
    with pytest.raises(ScenarioError) as info:
        load_campaign(config)
    text = _one_line(info.value)
    assert "campaign.runs: run 'ct' is listed twice (at 0 and 2)" in text, text
    err = _cli_one_line(["campaign", str(config), "--quiet", "--out", str(tmp_path / "o")], capfd)
    assert "campaign.runs: run 'ct' is listed twice" in err


# --- 8. the file's samples and seed are checked whatever the arguments override -------------


@pytest.mark.parametrize(
    "line, pattern",
    [
        ("samples = 0", r"campaign\.samples must be a whole number in \[1, 1000000\], got 0"),
        ('samples = "10"', r"campaign\.samples must be a whole number .*got '10'"),
        ("samples = 2.5", r"campaign\.samples must be a whole number .*got 2\.5"),
        ("seed = -1", r"campaign\.seed must be a whole number in \[0, 1000000\], got -1"),
        ('seed = "3"', r"campaign\.seed must be a whole number .*got '3'"),
    ],
)
def test_the_files_samples_and_seed_are_checked_when_overridden(tmp_path, line, pattern) -> None:
    config = _campaign(tmp_path, f'[campaign]\nstudy = "study.toml"\n{line}\n')
    with pytest.raises(ScenarioError) as info:
        load_campaign(config, samples=1, seed=0)
    assert re.search(pattern, _one_line(info.value)), str(info.value)


def test_cli_bad_file_samples_with_samples_given_is_one_line_exit_2(tmp_path, capfd) -> None:
    config = _campaign(tmp_path, '[campaign]\nstudy = "study.toml"\nsamples = 0\n')
    argv = ["campaign", str(config), "--samples", "1", "--workers", "1", "--quiet"]
    err = _cli_one_line([*argv, "--out", str(tmp_path / "out")], capfd)
    assert "campaign.samples" in err and "got 0" in err, err


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        ({"samples": 0}, r"^samples must be a whole number in \[1, 1000000\], got int 0"),
        ({"samples": "10"}, r"^samples must be a whole number .*got str '10'"),
        ({"seed": -1}, r"^seed must be a whole number in \[0, 1000000\], got int -1"),
        ({"seed": 2.0}, r"^seed must be a whole number .*got float 2\.0"),
        ({"seed": np.bool_(True)}, r"^seed must be a whole number"),
    ],
)
def test_bad_overrides_are_input_errors(tmp_path, kwargs, pattern) -> None:
    config = _campaign(tmp_path, CAMPAIGN)
    with pytest.raises(InputError) as info:
        load_campaign(config, **kwargs)
    assert re.search(pattern, _one_line(info.value)), str(info.value)


# --- 9. NumPy integers and floats where whole numbers and floats are expected -----------------


def test_numpy_integers_and_floats_are_accepted(tmp_path, robot) -> None:
    config = _campaign(tmp_path, CAMPAIGN)
    cfg = load_campaign(config, samples=np.int32(2), seed=np.int64(3))
    assert (cfg.samples, cfg.seed) == (2, 3) and type(cfg.seed) is int and type(cfg.samples) is int
    assert cfg == load_campaign(config, samples=2, seed=3)
    u = cfg.uncertainty
    assert u.draw(np.int64(3), np.uint8(1)) == u.draw(3, 1)
    assert Dist.parse(np.float32(1.5), "x", "pos") == Dist.parse(1.5, "x", "pos")
    spec = {"dist": "uniform", "low": np.float64(0.9), "high": np.int64(1)}
    assert Uncertainty.from_dict({"mass_scale": spec}, n_joints=np.int64(4)).n_joints == 4
    a = perturbed_plant(robot, {"mass_scale": np.float64(1.1), "payload_kg": np.int64(1)})
    b = perturbed_plant(robot, {"mass_scale": 1.1, "payload_kg": 1.0})
    assert [i.mass for i in a.model.inertias] == [i.mass for i in b.model.inertias]
    check_run_arguments(cfg, tmp_path / "out", workers=np.int64(1), batch_rows=np.int32(2),
                        overwrite=np.bool_(False), report=True)  # fmt: skip


def test_a_scheduler_that_never_answers_is_a_one_line_error_not_a_hang(
    tmp_path, monkeypatch
) -> None:
    """A server that takes the connection and stays silent: the start is bounded
    (START_TIMEOUT, 2 s here), and the campaign ends with one line instead of hanging."""
    import socket
    import threading
    import time

    import scara.campaign.runner as runner
    from scara.campaign import cluster

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(4)
    held: list[socket.socket] = []
    threading.Thread(target=lambda: held.append(server.accept()[0]), daemon=True).start()
    port = server.getsockname()[1]
    monkeypatch.setattr(cluster, "START_TIMEOUT", 2.0)
    from scara import data

    cfg = runner.load_campaign(data.path("scenarios/campaign.toml"), samples=1)
    t0 = time.perf_counter()
    try:
        with pytest.raises(ScaraError, match=r"took the connection but did not answer within 2 s"):
            runner.run_campaign(cfg, tmp_path / "out", scheduler=f"tcp://127.0.0.1:{port}",
                                report=False, progress=False)  # fmt: skip
    finally:
        server.close()
        for c in held:
            c.close()
    # bounded by the 2 s wait, not by the default START_TIMEOUT (120 s) nor a hang: about 4 s
    # on a quiet machine, up to 52 s measured on two cores loaded by a test run and a campaign
    assert time.perf_counter() - t0 < 0.75 * 120.0


# --- 10. a scheduler without workers, a full disk, a deleted current folder -------------------


def _cli_line(argv: list[str], capfd) -> str:
    """:func:`_cli_one_line` of ``scara campaign <argv> --quiet``, also without Dask's log."""
    err = _cli_one_line(["campaign", *argv, "--quiet"], capfd)
    assert "Compute Failed" not in err and "distributed." not in err, err
    return err


@pytest.fixture()
def in_process_cluster(monkeypatch):
    """A Dask cluster in this process on 127.0.0.1 (one worker thread: the patches of a test
    reach it), closed at the end; the runs its worker keeps start and end empty."""
    from distributed import LocalCluster
    from scara.campaign import worst

    monkeypatch.setattr(worst, "_WORST", {})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      host="127.0.0.1", dashboard_address=None) as cluster:  # fmt: skip
        yield cluster.scheduler_address


def test_a_scheduler_without_workers_is_one_line_naming_it_and_the_timeout(
    tmp_path, capfd, monkeypatch
) -> None:
    """A real scheduler on 127.0.0.1 that no worker ever joins (in this process), and
    SCARA_START_TIMEOUT=2: exit status 2 and one line naming the address and the 2 s, soon
    after them, instead of a wait without end."""
    from distributed import LocalCluster

    monkeypatch.setenv("SCARA_START_TIMEOUT", "2")
    config = _campaign(tmp_path, CAMPAIGN)
    with LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1",
                      dashboard_address=None) as cluster:  # fmt: skip
        address = cluster.scheduler_address
        t0 = time.monotonic()
        err = _cli_line([str(config), "--samples", "1", "--scheduler", address,
                         "--out", str(tmp_path / "out")], capfd)  # fmt: skip
        took = time.monotonic() - t0
    assert f"the Dask scheduler {address} has no workers: none joined within 2 s" in err, err
    assert "SCARA_START_TIMEOUT" in err and took < 30, (took, err)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("value", ["abc", "0", "-3", "nan", "inf", "1e9"])
def test_a_start_timeout_that_is_not_seconds_is_refused_before_any_cluster(
    cfg, tmp_path, monkeypatch, no_cluster, value
) -> None:
    monkeypatch.setenv("SCARA_START_TIMEOUT", value)
    with pytest.raises(InputError, match=r"^SCARA_START_TIMEOUT must be a number of seconds in"):
        run_campaign(cfg, tmp_path / "out", report=False)
    assert not (tmp_path / ".scara-partial.out").exists()


def _disk_full(*args, **kwargs):
    """pyarrow's OSError on a full disk: errno 28, no file name."""
    raise OSError(28, "Error writing bytes to file. Detail: [errno 28] No space left on device")


def test_a_full_disk_while_rows_are_written_is_one_line_naming_the_batch_file(
    tmp_path, capfd, monkeypatch, in_process_cluster
) -> None:
    """The first batch of rows cannot be written (pyarrow's write patched to fail as on a
    full disk): one line naming that file and the cause, and that the rows are kept."""
    import pyarrow.parquet as pq

    monkeypatch.setattr(pq, "write_table", _disk_full)
    config = _campaign(tmp_path, CAMPAIGN)
    err = _cli_line([str(config), "--samples", "1", "--scheduler", in_process_cluster,
                     "--out", str(tmp_path / "out")], capfd)  # fmt: skip
    batches = tmp_path / ".scara-partial.out" / "batches"
    expected = rf"scara: error: cannot write {re.escape(str(batches))}/batch-000001-\d+\.parquet: "
    assert re.match(
        expected + "no space left on device; the rows computed so far are kept: free some space",
        err,
    )
    assert not (tmp_path / "out").exists()


def test_a_full_disk_where_the_workers_write_their_worst_runs_is_one_line_and_resumes(
    tmp_path, capfd, monkeypatch, in_process_cluster
) -> None:
    """The worker's save of its worst runs fails as on a full disk (SimResult.save patched
    in the in-process worker): one line naming the file, no Dask log of the failed task;
    every row is kept, and once there is room again the same campaign resumes from them
    (no cluster: nothing is left to compute) and completes."""
    from scara.simulation import SimResult

    full = [True]
    save = SimResult.save

    def save_or_full(self, path):
        if full[0]:
            raise OSError(errno.ENOSPC, "No space left on device")
        return save(self, path)

    monkeypatch.setattr(SimResult, "save", save_or_full)
    config = _campaign(tmp_path, CAMPAIGN)
    err = _cli_line([str(config), "--samples", "1", "--scheduler", in_process_cluster,
                     "--out", str(tmp_path / "out")], capfd)  # fmt: skip
    worst = tmp_path / ".scara-partial.out" / "worst"
    expected = rf"scara: error: cannot write {re.escape(str(worst))}/(ct|pd)\.npz: "
    assert re.match(expected + "no space left on device; the rows computed so far are kept: free "
                    "some space and run the same command again", err), err  # fmt: skip
    full[0] = False
    monkeypatch.setattr(runner, "_Cluster", None)  # a cluster would fail: none is needed
    rows = run_campaign(load_campaign(config, samples=1), tmp_path / "out", report=False)
    assert len(rows) == 2 and (tmp_path / "out" / "worst" / "pd.npz").is_file()


def test_a_full_disk_at_the_final_table_names_the_output_folder(
    tmp_path, capfd, monkeypatch, no_cluster
) -> None:
    """A campaign whose rows are all done (resumed: no cluster) and whose runs.parquet
    cannot be written: one line naming --out and the cause; the rows stay for a resume."""
    import pyarrow.parquet as pq

    from tests.test_campaign_resume import _interrupted

    config = _campaign(tmp_path, CAMPAIGN)
    folder = _interrupted(load_campaign(config, samples=1), tmp_path / "out")
    write = pq.write_table

    def full_at_the_table(table, where, *args, **kwargs):
        if ".runs.parquet." in str(where):
            _disk_full()
        return write(table, where, *args, **kwargs)

    monkeypatch.setattr(pq, "write_table", full_at_the_table)
    err = _cli_line([str(config), "--samples", "1", "--out", str(tmp_path / "out")], capfd)
    assert f"cannot write the output folder {tmp_path / 'out'}" in err, err
    assert "no space left on device" in err.lower(), err
    assert not (tmp_path / "out").exists() and list((folder / "batches").iterdir())


def test_the_cause_of_a_failed_write_is_in_words() -> None:
    from scara.campaign.store import write_cause

    assert write_cause(OSError("Detail: [errno 28] No space left on device")) == (
        "no space left on device"
    )  # pyarrow's, without an errno
    assert write_cause(OSError(errno.EDQUOT, "Disk quota exceeded")) == "disk quota exceeded"
    assert "no longer exists" in write_cause(FileNotFoundError(errno.ENOENT, "No such file"))


def test_a_deleted_current_folder_is_one_line_naming_it_before_any_cluster(
    tmp_path, capfd, monkeypatch, no_cluster
) -> None:
    """The current folder deleted under the campaign: an absolute --out, but the local
    workers would start in the current folder (multiprocessing's spawn needs it): one line
    naming the folder; a campaign file given relative to it: one line naming that file."""
    config = _campaign(tmp_path, CAMPAIGN)
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    out = str(tmp_path / "out")
    err = _cli_line([str(config), "--samples", "1", "--out", out], capfd)
    assert f"cannot start the local Dask cluster: the current folder {gone} no longer " in err
    err = _cli_line(["camp.toml", "--samples", "1", "--out", out], capfd)
    assert f"cannot read the campaign file camp.toml: the current folder {gone} no " in err
    assert not (tmp_path / "out").exists()
