"""The adaptive controller's study hooks against the plant's true parameters (issue 14, item 9).

One short run (the seed setting: seed path, 3 kg payload the model does not know, lam = 1,
KD = 1250, gamma = 10) of :data:`RUN_S` = 4 s: the combination m3 + m4 that carries the
payload has a time constant of about 0.65 s, so 4 s is six of them (its error at 0.25 % of
the start); the full 60 s run is not needed.

Checks: the true parameter vector against an independent computation (the URDF's masses plus
the payload, the payload's point mass at the flange placement, and the plant's own applied
torque reproduced by the regressor), the base projection against a finite check (a vector in
the null space of the base map leaves the torque unchanged along the run, a vector outside it
does not), the time constant the module docstring states, the report paragraph's numbers
against ``metrics()``, its claims against the rule, and the figure's layout rules.
"""

from __future__ import annotations

import math
import numbers
import re

import numpy as np
import pytest
from scara.campaign.report import number
from scara.control.adaptive import AdaptiveController
from scara.estimates import (
    CONVERGED_FRACTION,
    base_combinations,
    estimate_study,
    null_space_basis,
    reduce_rows,
    true_parameters,
)
from scara.estimates_report import metric_entries
from scara.robot import GRAVITY
from scara.simulation import simulate
from scara.study import control_metrics

import scara
from scara import clik
from scara import dynamics as dyn

PAYLOAD = 3.0  # [kg] the seed study's
RUN_S = 4.0  # [s] six time constants of m3 + m4
GAINS = {"lam": 1.0, "kd": 1250.0, "gamma": 10.0}  # the seed study's
#: Relative tolerance of the torque checks: Y pi is a sum of products of numbers of order 10
#: to 100 (N m), so rounding stays near 1e-13 of the largest torque; 1e-9 leaves a wide margin
#: and is still far below any physical effect (a 1 g change of m3 gives 1e-4 of it).
TORQUE_RTOL = 1e-9


@pytest.fixture(scope="module")
def model() -> scara.Robot:
    return scara.load_robot()


@pytest.fixture(scope="module")
def run(model):
    traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    ref = clik.solve(model, traj, "second_order", dt=1e-3)
    plant = scara.load_robot(payload=PAYLOAD)
    return simulate(plant, AdaptiveController(model, **GAINS), ref, dt=1e-3, duration=RUN_S)


@pytest.fixture(scope="module")
def study(run, model):
    return estimate_study(run, model)


@pytest.fixture(scope="module")
def metrics(run):
    return AdaptiveController.metrics(run)


@pytest.fixture(scope="module")
def entry(run):
    """The run's entry in a study summary: what the report hook receives."""
    return {
        **control_metrics(run, AdaptiveController),
        "gains": run.gains,
        "controller": "adaptive",
    }


def report(entry: dict, payload: float = PAYLOAD) -> str:
    from scara.views.controllers import view_of

    return "\n".join(
        view_of(AdaptiveController).report({"adaptive": entry}, {"study": {"payload_kg": payload}})
    )


def sampled_regressors(plant, run, every: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Y(q, dq, dq, ddq) at every ``every``-th state of the run: (S, nv, n_par), and the rows."""
    rows = np.arange(0, len(run.t), every)
    Y = np.stack([dyn.regressor(plant, run.q[k], run.dq[k], run.dq[k], run.ddq[k]) for k in rows])
    return Y, rows


# ------------------------------------------------------------------------------------------
# The true parameters
# ------------------------------------------------------------------------------------------


def test_the_run_records_its_plant_and_the_true_vector_is_that_plant(run) -> None:
    assert run.plant["payload"] == PAYLOAD
    np.testing.assert_array_equal(
        true_parameters(run), dyn.parameters(scara.load_robot(run.plant["urdf"], payload=PAYLOAD))
    )


def test_total_mass_is_the_urdf_masses_plus_the_payload(run, model) -> None:
    """Independent of Pinocchio: the masses of the URDF's links (the fixed base excluded, it
    belongs to no joint) plus the payload."""
    pi = true_parameters(run)
    nb = model.model.njoints - 1
    masses = pi[[10 * b for b in range(nb)]]
    root = model.model.frames[model.model.getFrameId("base_link")].name
    urdf_mass = sum(m for name, m in model.link_masses.items() if name != root)
    assert masses.sum() == pytest.approx(urdf_mass + PAYLOAD, rel=1e-12)
    assert masses.sum() == pytest.approx(
        sum(model.model.inertias[j].mass for j in range(1, nb + 1)) + PAYLOAD, rel=1e-12
    )


def test_the_payload_is_a_point_mass_at_the_flange_on_the_last_body(run, model) -> None:
    """pi_plant - pi_model is a point mass m at the flange's position p in its parent joint's
    frame: m on the mass, m p on the first moments, m (|p|^2 I - p p^T) on the rotational
    inertia about the joint frame, on the flange's body only, nothing else."""
    frame = model.model.frames[model.ee_frame_id]
    body = frame.parentJoint - 1
    p = np.asarray(frame.placement.translation)
    I = PAYLOAD * (p @ p * np.eye(3) - np.outer(p, p))
    expected = np.zeros(len(dyn.parameters(model)))
    # Pinocchio's order: m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz
    expected[10 * body : 10 * body + 10] = [PAYLOAD, *(PAYLOAD * p), I[0, 0], I[0, 1], I[1, 1],
                                            I[0, 2], I[1, 2], I[2, 2]]  # fmt: skip
    np.testing.assert_allclose(true_parameters(run) - dyn.parameters(model), expected, atol=1e-12)
    assert body == model.model.njoints - 2  # the last body


def test_the_true_vector_reproduces_the_torque_the_plant_received(run) -> None:
    """The plant integrates ABA(q, dq, tau - F_v dq); the regressor of its motion with the
    true vector gives back tau along the run (no Coulomb friction in this URDF)."""
    plant = scara.load_robot(run.plant["urdf"], payload=PAYLOAD)
    assert not np.any(plant.coulomb_friction)
    Y, rows = sampled_regressors(plant, run)
    tau = np.einsum("sij,j->si", Y, true_parameters(run))
    scale = np.abs(run.tau).max()
    assert np.abs(tau - run.tau[rows]).max() < TORQUE_RTOL * scale


# ------------------------------------------------------------------------------------------
# The base projection
# ------------------------------------------------------------------------------------------


def test_a_null_space_vector_leaves_the_torque_unchanged_along_the_run(run, model) -> None:
    """pi^ and pi^ + N c (N: null_space_basis, c random of the size of the parameters) give the
    same torque Y pi at every sampled state, and the base map sends N c to zero; a unit change
    of m3 alone (not in the null space) changes the torque by about g on the quill."""
    base = dyn.base_parameters(model)
    N = null_space_basis(base)
    rng = np.random.default_rng(14)
    pi_hat = run.logs["pi_hat"]
    v = N @ rng.normal(scale=np.abs(pi_hat[0]).max(), size=N.shape[1])
    assert np.abs(v).max() > 1.0  # not a vacuous check
    assert np.abs(reduce_rows(base, v)).max() < 1e-12 * np.abs(v).max()
    Y, rows = sampled_regressors(model, run)
    tau = np.einsum("sij,sj->si", Y, pi_hat[rows])
    moved = np.einsum("sij,sj->si", Y, pi_hat[rows] + v)
    scale = np.abs(tau).max()
    assert np.abs(moved - tau).max() < TORQUE_RTOL * scale
    m3 = np.zeros_like(v)
    m3[dyn.parameter_names(model).index("joint3.m")] = 1.0
    change = np.einsum("sij,j->si", Y, m3)
    assert np.abs(change[:, 2]).min() > 0.5 * GRAVITY


def test_the_base_parameters_carry_the_whole_torque_along_the_run(run, model) -> None:
    """Y pi = Y[:, independent] pi_b along the run, pi_b = reduce_rows (the same as
    BaseParameters.reduce row by row)."""
    base = dyn.base_parameters(model)
    pi_hat = run.logs["pi_hat"]
    Y, rows = sampled_regressors(model, run)
    pi_b = reduce_rows(base, pi_hat[rows])
    np.testing.assert_allclose(pi_b[-1], base.reduce(pi_hat[rows[-1]]), rtol=1e-13, atol=1e-13)
    full = np.einsum("sij,sj->si", Y, pi_hat[rows])
    reduced = np.einsum("sij,sj->si", Y[:, :, base.independent], pi_b)
    assert np.abs(full - reduced).max() < TORQUE_RTOL * np.abs(full).max()


def test_the_payload_changes_m3_plus_m4_only(study) -> None:
    """Of the 15 base parameters only joint3.m + joint4.m differs from the model: the
    point mass at the flange adds 3 kg to the flange's body, whose mass shares its column of Y
    with the quill's."""
    assert study.base.rank == 15
    i = study.base_names.index("joint3.m + joint4.m")
    assert np.flatnonzero(study.payload).tolist() == [i]
    assert study.base_true[i] == pytest.approx(5.0 + 1.0 + PAYLOAD)
    assert study.base_error[0, i] == pytest.approx(-PAYLOAD)
    assert np.flatnonzero(np.abs(study.base_error[0]) > 1e-12).tolist() == [i]


def test_base_combination_names_state_their_coefficients(model) -> None:
    base = dyn.base_parameters(model)
    names = base_combinations(base, dyn.parameter_names(model))
    assert "joint3.m + joint4.m" in names
    assert "joint1.armature + 0.25 joint2.m + joint1.Izz" in names


# ------------------------------------------------------------------------------------------
# The time constant and the drift
# ------------------------------------------------------------------------------------------


def test_m3_plus_m4_time_constant_is_kd_over_twice_gamma_g_squared(study, run) -> None:
    """The docstring's claim: tau = (KD + F_v3) / (2 gamma g^2) = 0.650 s (both masses adapt:
    the factor 2), not KD / (gamma g^2) = 1.3 s. Predicted along this 4 s run (the quill's
    accelerations add to g^2) 0.649 s, within 0.5 % of it; measured (error within 1/e of its
    start from then on) 0.648 s, within 1 %."""
    i = study.base_names.index("joint3.m + joint4.m")
    fv3 = study.pi_true[-2]  # joint3.Fv
    formula = (GAINS["kd"] + fv3) / (2.0 * GAINS["gamma"] * GRAVITY**2)
    assert formula == pytest.approx(0.650, abs=5e-4)
    assert study.tau_predicted[i] == pytest.approx(formula, rel=5e-3)
    assert study.tau_measured[i] == pytest.approx(0.648, abs=2e-3)
    assert study.tau_measured[i] == pytest.approx(formula, rel=0.01)
    e = np.abs(study.base_error[:, i])
    assert e[-1] < CONVERGED_FRACTION * e[0] and study.converged()[i]


def test_the_non_identifiable_split_is_the_gains_least_norm_split(study, run) -> None:
    """m3 and m4 each take half of the payload (equal columns, equal gains): their final
    errors are +1.5 and -1.5 kg, as free_change_predicted says from the base change alone."""
    names = study.names
    m3, m4 = names.index("joint3.m"), names.index("joint4.m")
    half = 0.5 * PAYLOAD * (1.0 - np.exp(-RUN_S / 0.64))  # the sum's error is ~0.2 % left
    assert study.error[-1, m3] == pytest.approx(half, rel=0.01)
    assert study.error[-1, m4] == pytest.approx(-PAYLOAD + half, rel=0.01)
    np.testing.assert_allclose(
        study.free_change(), study.free_change_predicted(), atol=1e-9 * PAYLOAD
    )


# ------------------------------------------------------------------------------------------
# metrics() and report()
# ------------------------------------------------------------------------------------------


def test_metrics_are_flat_finite_numbers(metrics) -> None:
    assert metrics
    for key, value in metrics.items():
        assert isinstance(value, numbers.Real) and not isinstance(value, bool), (key, value)
        assert math.isfinite(value), (key, value)
    assert metrics["pi_base_parameters"] == 15 and metrics["pi_parameters"] == 48
    assert metrics["pi_base_converged"] == 1 and metrics["pi_base_started_wrong"] == 1
    assert metrics["pi_base_started_right"] == 14 and metrics["pi_base_payload"] == 1


def test_metrics_without_a_recorded_plant_are_empty_and_the_report_says_so(run, entry) -> None:
    import copy

    bare = copy.copy(run)
    bare.plant = {}
    assert AdaptiveController.metrics(bare) == {}
    plain = {k: v for k, v in entry.items() if not k.startswith("pi")}
    text = report(plain)
    assert "does not record its plant" in text and "carries the payload" not in text


def _allowed(entry: dict) -> set[str]:
    """Every way the report formats a number of the entry."""
    out = set()
    for value in entry.values():
        for v in value if isinstance(value, list) else [value]:
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                continue
            v = float(v)
            for x in (v, abs(v), 100.0 * v, 100.0 * abs(v)):
                out |= {f"{x:.3g}", f"{x:.4g}", f"{x:g}", f"{x:.3f}"}
                mantissa, _, power = number(x).partition(" × ")  # 2.09 × 10⁵
                out |= {mantissa, "10"} if power else {mantissa}
    for fields in metric_entries(entry, "pi_base").values():  # the table's derived columns
        if "converged" in fields:
            out.add(number(abs(fields["final_error"] / fields["initial_error"])).split(" × ")[0])
        out.add(f"{fields['true'] + fields['initial_error']:.4g}")  # the initial estimate
    return out


def test_every_number_in_the_paragraph_comes_from_the_metrics(entry, model) -> None:
    """Strip the parameter and base names (which hold digits), then every number left in the
    report is one of the entry's numbers (metrics() plus the common ones) as formatted, or the
    fixed '1/e' and 'ln 10' of the rule."""
    text = report(entry)
    names = sorted(
        base_combinations(dyn.base_parameters(model), dyn.parameter_names(model))
        + dyn.parameter_names(model),
        key=len,
        reverse=True,
    )
    for name in names:
        text = text.replace(name, "<name>")
    for fixed in ("1/e", "ln 10", "K_pi^-1", "pi^", "m^2"):
        text = text.replace(fixed, "<fixed>")
    allowed = _allowed(entry) | {str(PAYLOAD), f"{PAYLOAD:g}"}
    found = re.findall(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e[+-]\d+)?(?![\w.]*\w)", text)
    stray = [x for x in found if x not in allowed and x.lstrip("-") not in allowed]
    assert stray == [], stray


def test_the_table_holds_each_base_parameters_numbers(entry) -> None:
    text = report(entry)
    base = metric_entries(entry, "pi_base")
    assert len(base) == entry["pi_base_parameters"]
    for (name, unit), v in base.items():
        row = next(line for line in text.splitlines() if line.startswith(f"| {name} [{unit}] |"))
        assert f"{v['initial_error']:.4g}" in row and number(v["final_error"]) in row
        status = "started right" if "converged" not in v else (
            "converged" if v["converged"] else "not converged")  # fmt: skip
        assert status in row


def test_the_payload_claim_follows_the_numbers(entry) -> None:
    """'which carries the payload, converged' only while the metrics say so; with the payload
    combination's final error set above the rule, the conclusion says it did not converge.
    The payload named is the run's plant's, not the study's default."""
    key = "pi_base:joint3.m + joint4.m:kg:"
    assert entry[key + "converged"] == 1 and entry[key + "payload"] == 1
    text = report(entry)
    assert "which carries the payload, converged" in text
    assert "take up" not in text
    assert f"{entry[key + 'tau_measured_s']:.3f} s" in text
    bad = dict(entry)
    bad[key + "final_error"] = 0.5 * entry[key + "initial_error"]
    bad[key + "converged"] = 0
    bad["pi_base_converged"] = 0
    bad["pi_base_not_converged"] = 1
    text = report(bad)
    assert "which carries the payload, converged" not in text
    assert "joint3.m + joint4.m, which carries the payload, did not converge" in text
    assert "(not converged)" in text
    # the payload is the run's plant's (a run may override the study's payload_kg)
    assert entry["pi_payload_kg"] == PAYLOAD
    assert "carries a 3 kg payload" in report(entry, payload=0.0)


def test_without_payload_nothing_started_wrong_and_nothing_is_claimed(model, run) -> None:
    """Plant = model (1 s): every base parameter starts right, the report says so and makes no
    payload claim."""
    traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    ref = clik.solve(model, traj, "second_order", dt=1e-3, duration=1.0)
    exact = simulate(model, AdaptiveController(model, **GAINS), ref, dt=1e-3)
    entry = {**control_metrics(exact, AdaptiveController), "gains": exact.gains}
    assert entry["pi_base_started_wrong"] == 0 and entry["pi_payload_kg"] == 0.0
    text = report(entry)
    assert "The plant carries no payload." in text
    assert "All 15 base parameters started at their true values." in text
    assert "payload" not in text.split("**Conclusion.**")[1]


# ------------------------------------------------------------------------------------------
# The figure
# ------------------------------------------------------------------------------------------


def test_the_figure_shows_estimates_against_true_values(run, model, study) -> None:
    """Panels with units; per panel one solid estimate and one dashed true line of the same
    colour per parameter, no colour twice; legends outside the axes; the title says what is
    shown; the masses panel holds m3 and m4, the base panel m3 + m4."""
    from matplotlib.colors import to_hex

    from scara import plots

    fig = plots.parameter_estimate_figure(run, dyn.parameter_names(model), model=model)
    fig.canvas.draw()
    axes = fig.axes
    titles = [ax.get_title(loc="left") for ax in axes]
    assert titles[0] == "masses m [kg]" and "[kg]" in titles[1] and "base parameters" in titles[1]
    assert "Shown: 2 of the 48 parameters and 1 of the 15" in fig._suptitle.get_text()
    for ax in axes:
        solid = [
            ln for ln in ax.get_lines() if ln.get_linestyle() == "-" and len(ln.get_xdata()) > 2
        ]
        dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() not in ("-", "None")]
        colors = [to_hex(ln.get_color()) for ln in solid]
        assert len(set(colors)) == len(colors)
        assert sorted(colors) == sorted(to_hex(ln.get_color()) for ln in dashed)
        legend = ax.get_legend().get_window_extent()
        assert legend.x0 >= ax.get_window_extent().x1  # outside the data
    solid = [ln for ln in axes[0].get_lines() if ln.get_linestyle() == "-"]
    assert len(solid) == 2
    labels = [t.get_text() for t in axes[0].get_legend().get_texts()]
    assert labels == ["joint3.m, true 5", "joint4.m, true 4"]


def test_every_panel_is_shown_over_as_many_figures_as_it_takes(run, model, monkeypatch) -> None:
    """With one panel per figure, the figures together hold every panel of the single
    figure, each once and in order, and each title says which panels it holds."""
    from scara.views.plots import estimates

    names = dyn.parameter_names(model)
    whole = estimates.parameter_estimate_figures(run, names, model=model)
    assert len(whole) == 1
    titles = [ax.get_title(loc="left") for ax in whole[0].axes]
    monkeypatch.setattr(estimates, "MAX_PANELS", 1)
    parts = estimates.parameter_estimate_figures(run, names, model=model)
    assert [ax.get_title(loc="left") for fig in parts for ax in fig.axes] == titles
    for k, fig in enumerate(parts, 1):
        assert f"(panels {k} to {k} of {len(titles)}, figure {k} of {len(parts)})" in (
            fig._suptitle.get_text()
        )
