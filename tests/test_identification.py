"""Identification of the dynamic parameters (scara.identification), against independent truth:
the simulated plant's own parameters, closed-form derivatives checked by finite differences,
and the tracking of computed torque on the true model.

A short excitation (one 10 s period, 60 optimiser iterations) keeps the module under a
minute; ``scara identify`` runs the full one.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scara.errors import InputError
from scara.identification import consistency, estimation, excitation, measurement, validation
from scara.identification.pipeline import IdentifyOptions, _reference, identify

import scara
from scara import dynamics as dyn

DT = 1e-3
CLEAN = measurement.MeasurementOptions(counts=None, velocity_cutoff=None, delay=0).scaled(0.0)


@pytest.fixture(scope="module")
def arm():
    return scara.load_robot()


@pytest.fixture(scope="module")
def basis(arm):
    return dyn.base_parameters(arm)


@pytest.fixture(scope="module")
def design(arm, basis):
    return excitation.design(arm, harmonics=5, base_frequency=0.1, periods=1, seed=0,
                             max_iterations=60, basis=basis)  # fmt: skip


@pytest.fixture(scope="module")
def reference(arm, design):
    return design.excitation.reference(arm, DT)


@pytest.fixture(scope="module")
def seed_reference(arm):
    return _reference(arm, "scenarios/seed_study.toml", DT)[0]


@pytest.fixture(scope="module")
def clean(arm, basis, design, reference):
    log, run = measurement.measure(arm, arm, reference, CLEAN)
    return estimation.estimate(arm, log, design.excitation.bandwidth, basis), log, run


@pytest.fixture(scope="module")
def noisy(arm, basis, design, reference):
    log, run = measurement.measure(arm, arm, reference, measurement.MeasurementOptions(seed=0))
    return estimation.estimate(arm, log, design.excitation.bandwidth, basis), log, run


@pytest.fixture(scope="module")
def noisy_payload(arm, basis, design, reference):
    plant = scara.load_robot(payload=3.0)
    log, _ = measurement.measure(plant, arm, reference, measurement.MeasurementOptions(seed=0),
                                 seed_offset=1)  # fmt: skip
    return estimation.estimate(arm, log, design.excitation.bandwidth, basis)


# --- excitation --------------------------------------------------------------------------


def test_fourier_derivatives_match_finite_differences(design) -> None:
    ex = design.excitation
    t = np.linspace(0.0, ex.period, 2001)
    h = 1e-5
    q, dq, ddq = ex.sample(t)
    qp, dqp, _ = ex.sample(t + h)
    qm, dqm, _ = ex.sample(t - h)
    # central differences: error h^2 |q'''| / 6, below 1e-8 here
    np.testing.assert_allclose((qp - qm) / (2 * h), dq, atol=1e-8)
    np.testing.assert_allclose((dqp - dqm) / (2 * h), ddq, atol=1e-7)


def test_excitation_starts_and_ends_at_rest_and_is_periodic(design) -> None:
    ex = design.excitation
    q, dq, ddq = ex.sample(np.array([0.0, ex.period, ex.duration]))
    np.testing.assert_allclose(dq, 0.0, atol=1e-12)
    np.testing.assert_allclose(ddq, 0.0, atol=1e-12)
    np.testing.assert_allclose(q[1], q[0], atol=1e-12)


def test_optimised_condition_number_is_ten_times_below_the_seed_paths(arm, basis, design,
                                                                      seed_reference) -> None:  # fmt: skip
    r = seed_reference
    seed = excitation.condition_number(arm, r.q[::10], r.dq[::10], r.ddq[::10], basis)
    assert design.condition_optimised < design.condition_initial
    assert design.condition_optimised * 10 <= seed, (design.condition_optimised, seed)


def test_excitation_stays_within_the_urdf_limits_at_1khz(arm, design) -> None:
    used = excitation.limits_used(arm, design.excitation, rate=1000.0)
    for kind, fractions in used.items():
        assert max(fractions) < 1.0, (kind, fractions)
    # and the experiment neither saturated nor left the joint range
    ref = design.excitation.reference(arm, DT)
    assert np.all(ref.q >= arm.q_lower) and np.all(ref.q <= arm.q_upper)


def test_design_refuses_bad_settings(arm) -> None:
    with pytest.raises(InputError, match="harmonics"):
        excitation.design(arm, harmonics=1)
    with pytest.raises(InputError, match="base_frequency"):
        excitation.design(arm, base_frequency=-1.0)
    with pytest.raises(InputError, match="margin"):
        excitation.design(arm, margins={"velocity": 1.5})


# --- estimation --------------------------------------------------------------------------


def test_noise_free_recovery_to_1e_6(arm, basis, clean) -> None:
    """Without noise or quantisation the residual is only integration and filtering: a
    regression on the simulator's exact states recovers the parameters to 1e-14, so RK4 is
    not the limit; the filter is (scara.identification.estimation: about 4e-9 at a cut-off
    of 20 times the bandwidth). The 12 base parameters that are not zero (the flange's
    8e-4 kg m^2 among them, seen only through the reaction on joints 1 and 2) are held to a
    relative error of 1e-6; the three that are zero (first moments off the arm's axes), for
    which a relative error means nothing, to an error in torque units of 1e-6 of the
    torque: |error| times the RMS of their column."""
    est, log, _ = clean
    truth = validation.true_base(arm, basis)
    big = np.abs(truth) > 0  # the zero ones: the arm's first moments off its axes
    rel = np.abs(est.base - truth) / np.where(big, np.abs(truth), 1.0)
    assert big.sum() == 12  # of 15
    assert rel[big].max() < 1e-6, dict(zip(np.array(est.names)[big], rel[big]))
    f = est.filtered
    from scara.identification.regressor import base_regressor, stacked_regressor

    W = base_regressor(stacked_regressor(arm, f.q, f.dq, f.ddq), basis)
    col = np.sqrt(np.mean(W**2, axis=0))
    torque = np.sqrt(np.mean(f.tau**2))
    assert np.max(np.abs(est.base - truth) * col) < 1e-6 * torque


def test_without_the_hold_correction_viscous_friction_is_biased(arm, basis, design, clean,
                                                                monkeypatch) -> None:  # fmt: skip
    """The zero-order hold's half-period delay appears as a negative viscous friction
    -B w^2 h / 2: the correction is what brings the error from 1e-2 to 1e-6."""
    _, log, _ = clean
    monkeypatch.setattr(estimation, "held_torque", lambda x: x)
    est = estimation.estimate(arm, log, design.excitation.bandwidth, basis)
    truth = validation.true_base(arm, basis)
    i = est.names.index("joint4.Fv")
    assert (est.base[i] - truth[i]) / truth[i] < -1e-3


def test_estimator_uses_only_the_models_structure(arm, basis, design, noisy) -> None:
    """A model with other parameter values (same joints) gives the same estimate: only the
    log and the kinematics enter."""
    est, log, _ = noisy
    other = dyn.perturbed(arm, 0.3, seed=4)
    e2 = estimation.estimate(other, log, design.excitation.bandwidth, basis)
    np.testing.assert_allclose(e2.theta, est.theta, rtol=1e-9, atol=1e-12)


def test_default_noise_errors_within_three_standard_deviations(arm, basis, noisy) -> None:
    est, log, _ = noisy
    truth = validation.true_base(arm, basis)
    well = est.well_excited()
    assert well.sum() >= 9  # masses, inertias, armatures and frictions
    z = (est.base - truth) / est.std
    assert np.all(np.abs(z[well]) < 3.0), dict(zip(np.array(est.names)[well], z[well]))
    assert est.outliers < 0.01 * est.rows


def test_log_holds_measurements_not_the_true_state(noisy) -> None:
    _, log, run = noisy
    assert set(vars(log)) == {"t", "q", "tau", "info"}
    assert not np.array_equal(log.q, run.q)  # quantised and noisy
    assert not np.array_equal(log.tau, run.tau)  # current noise
    np.testing.assert_array_equal(log.q, run.q_meas)


def test_log_from_arrays_refuses_bad_logs() -> None:
    t = np.arange(200) * 1e-3
    q = np.zeros((200, 4))
    with pytest.raises(InputError, match="uniform"):
        measurement.MeasurementLog.from_arrays(np.r_[t[:100], t[100:] + 0.5], q, q)
    bad = q.copy()
    bad[3, 1] = np.nan
    with pytest.raises(InputError):
        measurement.MeasurementLog.from_arrays(t, bad, q)
    with pytest.raises(InputError, match="100 samples"):
        measurement.MeasurementLog.from_arrays(t[:50], q[:50], q[:50])


def test_log_round_trips_through_a_file(noisy, tmp_path) -> None:
    _, log, _ = noisy
    path = log.save(tmp_path / "log.npz")
    back = measurement.MeasurementLog.load(path)
    np.testing.assert_array_equal(back.q, log.q)
    np.testing.assert_array_equal(back.tau, log.tau)
    assert back.info == json.loads(json.dumps(log.info))


def test_a_log_that_does_not_excite_is_refused(arm, basis) -> None:
    t = np.arange(4000) * DT
    q = np.tile(0.5 * (arm.q_lower + arm.q_upper), (len(t), 1))
    log = measurement.MeasurementLog.from_arrays(t, q, np.zeros_like(q))
    with pytest.raises(InputError, match="rank-deficient"):
        estimation.estimate(arm, log, 0.5, basis)


def test_coulomb_friction_is_identified_on_the_coulomb_plant() -> None:
    """On scara_coulomb.urdf, noise-free: the Coulomb friction of every joint within 2 %
    (the plant may stick at a reversal, where sign(dq) is not its friction: those slow
    samples are left out)."""
    urdf = scara.data_path("robots/scara/scara_coulomb.urdf")
    arm = scara.load_robot(urdf)
    d = excitation.design(arm, periods=1, max_iterations=40)
    log, _ = measurement.measure(arm, arm, d.excitation.reference(arm, DT), CLEAN)
    est = estimation.estimate(arm, log, d.excitation.bandwidth, coulomb=True)
    np.testing.assert_allclose(est.coulomb_friction, arm.coulomb_friction, rtol=0.02)


@pytest.mark.slow
def test_coulomb_estimates_on_the_sticking_plant_hold_within_their_bars() -> None:
    """With the measurement noise of the defaults (three noise draws), on the plant that
    sticks (scara_coulomb.urdf, F_s = F_c): each joint's Coulomb estimate within 4 of its
    standard deviations of the URDF's value (measured here: at most 2.0)."""
    arm = scara.load_robot(scara.data_path("robots/scara/scara_coulomb.urdf"))
    d = excitation.design(arm, periods=1, max_iterations=40)
    reference = d.excitation.reference(arm, DT)
    for seed in (0, 1, 2):
        log, _ = measurement.measure(arm, arm, reference, measurement.MeasurementOptions(seed=seed))
        est = estimation.estimate(arm, log, d.excitation.bandwidth, coulomb=True)
        std = est.std[est.basis.rank :]
        z = (est.coulomb_friction - arm.coulomb_friction) / std
        assert np.all(np.abs(z) < 4.0), (seed, z)
        assert np.all(std < 0.01 * arm.coulomb_friction), std  # bars that say something


# --- consistency -------------------------------------------------------------------------


def test_reconstruction_is_consistent_and_its_urdf_reproduces_the_estimate(arm, basis, noisy,
                                                                           tmp_path) -> None:  # fmt: skip
    est, _, _ = noisy
    rec = consistency.reconstruct(arm, basis, est.base)
    assert rec.consistent, rec
    assert min(rec.min_eigenvalue) > 0
    path = consistency.write_urdf(arm, rec.pi, tmp_path / "identified.urdf")
    back = scara.load_robot(path)
    np.testing.assert_allclose(basis.reduce(dyn.parameters(back)), est.base, rtol=1e-9,
                               atol=1e-12)  # fmt: skip
    for c in consistency.checks(arm, basis, est.base, est.names):
        assert c.holds, c


def test_a_negative_mass_fails_the_checks_and_has_no_consistent_reconstruction(arm,
                                                                              basis) -> None:  # fmt: skip
    theta = validation.true_base(arm, basis).copy()
    names = estimation.base_names(arm, basis)
    i = names.index("joint3.m + joint4.m")
    theta[i] = -1.0
    failed = [c for c in consistency.checks(arm, basis, theta, names) if not c.holds]
    assert [c.parameter for c in failed] == ["joint3.m + joint4.m"]
    assert not consistency.reconstruct(arm, basis, theta).consistent


def test_pseudo_inertia_of_a_physical_body_is_positive_definite() -> None:
    # a 2 kg point at (0.1, 0.2, 0.3): J = m [[r r^T, r], [r^T, 1]] (rank 1), plus a solid
    # body about its centre whose principal moments keep the strict triangle inequality
    # (0.02 + 0.02 > 0.03: every second moment of its mass positive, so J is definite and not
    # on the edge where rounding decides the sign, as a flat body's 0.01 + 0.02 = 0.03 is)
    I = pin_inertia(2.0, np.array([0.1, 0.2, 0.3]), np.diag([0.02, 0.02, 0.03]))
    assert np.linalg.eigvalsh(consistency.pseudo_inertia(I))[0] > 0
    bad = I.copy()
    bad[9] = -0.5  # Izz < 0
    assert np.linalg.eigvalsh(consistency.pseudo_inertia(bad))[0] < 0


def pin_inertia(m, c, I_c):
    import pinocchio as pin

    return pin.Inertia(m, c, I_c).toDynamicParameters()


# --- payload, validation, pipeline ---------------------------------------------------------


def test_payload_within_two_percent(arm, noisy, noisy_payload) -> None:
    est, _, _ = noisy
    p = validation.identify_payload(arm, est, noisy_payload)
    assert abs(p["estimate"] - 3.0) < 0.02 * 3.0, p
    assert p["observable"] == ["x", "y"]  # the height on the vertical last axis is not
    assert p["com_offset_m"][2] is None
    assert all(abs(v) < 0.01 for v in p["com_offset_m"][:2])  # the point mass is at 0


def test_validation_torque_on_the_seed_path_within_five_percent(arm, noisy,
                                                                seed_reference) -> None:  # fmt: skip
    est, _, _ = noisy
    log, _ = measurement.measure(arm, arm, seed_reference, measurement.MeasurementOptions(seed=5),
                                 name="validation")  # fmt: skip
    v = validation.torque_validation(arm, est, log)
    assert all(v["moves"])
    assert max(v["relative"]) < 0.05, v["relative"]


def test_identify_end_to_end_short(tmp_path) -> None:
    """The pipeline on the short excitation: every key of identification.json's contract,
    and the tracking comparison ordered as it must be (identified close to true, both far
    below the nominal model that does not know the payload)."""
    opts = IdentifyOptions(periods=1, max_iterations=40, validation=("seed_path",))
    r = identify(opts, out=tmp_path)
    s = r.summary
    c = s["condition_number"]
    assert c["optimised"] * 10 <= c["seed_path"]
    assert {"name", "true", "estimate", "rel_std"} <= set(s["base_parameters"][0])
    assert abs(s["payload_kg"]["estimate"] - 3.0) < 0.06
    tr = s["tracking"]
    assert tr["identified"]["rms_position_error_m"] < 1.5 * tr["true"]["rms_position_error_m"]
    assert tr["identified"]["rms_position_error_m"] < 0.1 * tr["nominal"]["rms_position_error_m"]
    assert max(s["validation"]["seed_path"]["relative"]) < 0.05
    assert s["consistency"]["reconstruction"]["consistent"]
    assert (tmp_path / "identified.urdf").exists()
    json.dumps(s, allow_nan=False, default=lambda x: x.tolist())
    assert math.isfinite(s["timing"]["total_s"])


# --- command line --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--payload", "-1"], "--payload: must be >= 0"),
        (["--noise-scale", "nan"], "--noise-scale: must be a finite number"),
        (["--counts", "-3"], "--counts: must be a whole number >= 0"),
        (["--base-frequency", "0"], "--base-frequency: must be > 0"),
        (["--harmonics", "x"], "--harmonics"),
        (["--urdf", "/nonexistent.urdf"], "nonexistent.urdf"),
    ],
)
def test_identify_refuses_bad_input_in_one_line(argv, words, tmp_path, capsys) -> None:
    from scara.cli import main

    status = main(["identify", "--out", str(tmp_path / "out"), "--quiet", *argv])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert len(err.splitlines()) == 1 and words in err, err
    assert not (tmp_path / "out").exists()


def test_identify_harmonics_below_two_is_refused(tmp_path, capsys) -> None:
    from scara.cli import main

    assert main(["identify", "--out", str(tmp_path / "o"), "--quiet", "--harmonics", "1"]) == 2
    assert "harmonics" in capsys.readouterr().err


@pytest.mark.slow
def test_identify_command_writes_its_outputs(tmp_path) -> None:
    """The whole `scara identify` (the full excitation, both paths, figures and report)."""
    from scara.cli import main

    out = tmp_path / "id"
    assert main(["identify", "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "identification.json").read_text())
    assert set(s) >= {"condition_number", "base_parameters", "validation", "payload_kg",
                      "tracking", "provenance"}  # fmt: skip
    assert s["condition_number"]["optimised"] * 10 <= s["condition_number"]["seed_path"]
    assert abs(s["payload_kg"]["estimate"] - 3.0) < 0.06
    for key in ("seed_path", "fast_cycle"):
        v = s["validation"][key]
        assert max(r for r, m in zip(v["relative"], v["moves"]) if m) < 0.05, (key, v)
    back = scara.load_robot(out / "identified.urdf")
    assert back.model.nv == 4
    for name in s["files"]["runs"]:
        assert (out / name).stat().st_size > 0
    from scara.simulation import SimResult

    SimResult.load(out / "runs" / "excitation.npz")  # a run file scara replay reads
    assert (out / "report.html").exists() and (out / "report.md").exists()
    assert s["figures"] and all((out / f).exists() for f in s["figures"])


# --- bad settings, refused up front ---------------------------------------------------------


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"harmonics": 21}, "at most 20"),
        ({"harmonics": 1}, "harmonics"),
        ({"periods": 1000}, "at most 600 s"),
        ({"base_frequency": 5.0}, "Nyquist"),
        ({"counts": 2**41}, r"2\^40"),
    ],
)
def test_options_refused_before_any_work(changes, words) -> None:
    with pytest.raises(InputError, match=words):
        IdentifyOptions(**changes).checked()


def test_a_base_frequency_too_low_for_the_validation_paths_is_refused_before_the_design(
    monkeypatch,
) -> None:
    called = []
    monkeypatch.setattr(excitation, "design", lambda *a, **k: called.append(1))
    with pytest.raises(InputError, match="validation filter"):
        identify(IdentifyOptions(base_frequency=0.01, validation=("fast_cycle",)))
    assert called == []


def test_payload_offset_is_not_reported_for_a_mass_lost_in_noise(arm, noisy) -> None:
    est, _, _ = noisy
    p = validation.identify_payload(arm, est, est)  # no change: no payload
    assert abs(p["estimate"]) < 1e-9
    assert p["com_offset_m"] == [None, None, None]


def test_excitation_reference_of_an_arm_that_is_not_a_scara_has_finite_poses(arm, design) -> None:
    """The reference pose is the end-effector frame's position and yaw for any arm; on the
    SCARA its position is the SCARA's pose."""
    from scara.identification.excitation import _frame_poses
    from scara.simulation import poses

    q = design.excitation.sample(np.linspace(0, 10, 50))[0]
    x = _frame_poses(arm, q)
    assert np.isfinite(x).all()
    np.testing.assert_allclose(x[:, :3], poses(arm, q)[:, :3], atol=1e-12)


def test_the_excitation_search_stops_where_its_condition_number_levels_off(monkeypatch) -> None:
    """The plateau rule: the search stops at the first iteration whose best condition number
    is less than PLATEAU_RTOL (relative) below the best PLATEAU_WINDOW iterations before,
    found here by a plain loop over the same sequence, and says so."""
    from types import SimpleNamespace

    monkeypatch.setattr(excitation, "_feasible", lambda problem, z: z)
    w, rtol = excitation.PLATEAU_WINDOW, excitation.PLATEAU_RTOL
    conds = [100.0 * 0.9**k for k in range(30)] + [4.24 * (1 - 1e-5 * k) for k in range(200)]
    best, stop = [1e3], None
    for i, c in enumerate(conds, start=1):  # the rule, written out
        best.append(min(best[-1], c))
        if len(best) > w and best[-w - 1] - best[-1] <= rtol * best[-w - 1]:
            stop = i
            break
    assert stop is not None and 30 < stop < 60
    problem = SimpleNamespace(cond=1e3)
    candidates = excitation._Candidates(problem, np.zeros(3), 1e3)
    with pytest.raises(excitation._Plateau, match=r"less than 0.1 % over the last 20 iter"):
        for c in conds:
            problem.cond = c
            candidates(np.zeros(3))
    assert candidates.iterations == stop
