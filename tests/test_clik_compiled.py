"""The compiled CLIK run (each scheme's ``law``, Pinocchio through the shim) against the same
scheme stepped from Python (``Scheme.step``, Pinocchio's Python bindings): the same numbers,
the same stop at a singularity, a run longer than one chunk."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scara.errors import SingularityError
from scara.trajectory import build, load

from scara import clik

SEED = Path(__file__).resolve().parent.parent / "scenarios" / "seed_path.toml"
RUN_ARRAYS = ("q", "dq", "ddq", "x", "x_ref", "manipulability")


def _stepped(monkeypatch, scheme: str) -> None:
    """Make ``scheme`` run stepped from Python: its class without a compiled law."""
    monkeypatch.setattr(clik.SCHEMES[scheme], "law", None)


def _solve_both(monkeypatch, robot, traj, scheme, **kw):
    compiled = clik.solve(robot, traj, scheme, **kw)
    with monkeypatch.context() as m:
        _stepped(m, scheme)
        stepped = clik.solve(robot, traj, scheme, **kw)
    return compiled, stepped


@pytest.mark.parametrize(
    ("scheme", "gains"),
    [
        ("inverse", {}),
        ("transpose", {}),
        ("pseudoinverse", {}),
        ("pseudoinverse", {"k0": 0.0, "k_range": 1.0}),
        ("pseudoinverse", {"k0": 1.0, "k_range": 0.5}),
        ("second_order", {}),
    ],
)
def test_compiled_scheme_equals_the_scheme_stepped_from_python(
    monkeypatch, robot, scheme, gains
) -> None:
    """The first 25 s of the seed path (25,001 steps, more than one chunk of
    clik.CHUNK): every logged array equal to 1e-12 (absolute, m and rad; they agree to the
    last bit on this machine)."""
    assert 25001 > clik.CHUNK
    traj = load(SEED)
    compiled, stepped = _solve_both(monkeypatch, robot, traj, scheme, duration=25.0, **gains)
    for key in RUN_ARRAYS:
        a, b = getattr(compiled, key), getattr(stepped, key)
        assert a.shape == b.shape and a.shape[0] == 25001, key
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=key)
    mc, ms = compiled.metrics(), stepped.metrics()
    assert mc.keys() == ms.keys()
    for key in mc:
        np.testing.assert_allclose(mc[key], ms[key], rtol=1e-12, atol=1e-15, err_msg=key)


def test_compiled_run_stops_at_the_singularity_as_the_stepped_one(monkeypatch, robot) -> None:
    """A radial line to full stretch (th2 -> 0): both stop with the same SingularityError
    (the same time, configuration and closeness in the message); damped, both run through
    it with the same numbers (to 1e-12)."""
    traj = build({"duration": 2.0, "waypoints": [[0.8, 0.0, 0.2, 0.0], [1.0, 0.0, 0.2, 0.0]]})
    messages = []
    for stepped in (False, True):
        with monkeypatch.context() as m:
            if stepped:
                _stepped(m, "inverse")
            with pytest.raises(
                SingularityError, match=r"inverse CLIK: J_A is singular at t = "
            ) as err:
                clik.solve(robot, traj, "inverse")
        messages.append(str(err.value))
    assert messages[0] == messages[1]
    compiled, stepped = _solve_both(monkeypatch, robot, traj, "inverse", damping=0.05)
    for key in RUN_ARRAYS:
        np.testing.assert_allclose(getattr(compiled, key), getattr(stepped, key), rtol=0,
                                   atol=1e-12, err_msg=key)  # fmt: skip


def test_every_built_in_scheme_has_a_compiled_law() -> None:
    for name, cls in clik.SCHEMES.items():
        assert cls.law is not None, name
