"""The figures: one style and palette, one ellipse scale, log limits from the data, runs named
in words, a run's colour kept across figures, effort limits as lines, combined waypoint labels,
and the scenario scripts writing the study's file names."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.colors import to_hex
from scara.campaign import figures as campaign_figures
from scara.identification import report as identification_report
from scara.simulation import SimResult

import scara
from scara import comparison, plots
from scara import data as scara_data

ROOT = Path(__file__).resolve().parents[1]
TH2_DEG = (90.0, 45.0, 20.0, 5.0)


@pytest.fixture(scope="module")
def study_runs(short_study) -> dict[str, SimResult]:
    """The short study's controller runs, in the study's order."""
    from scara.study_config import load_study

    out, _, _ = short_study
    cfg = load_study(scara.data_path("scenarios/seed_study.toml"))
    return {r.name: SimResult.load(out / "control" / f"{r.name}.npz") for r in cfg.runs}


def _texts(fig) -> list[str]:
    """Every text of a figure: titles, labels, legends, annotations."""
    return [t.get_text() for t in fig.findobj(matplotlib.text.Text) if t.get_text()]


def _line_colours(fig, label: str) -> set[str]:
    return {
        to_hex(ln.get_color())
        for ax in fig.axes
        for ln in ax.get_lines()
        if ln.get_label() == label
    }


# ------------------------------------------------------------------------------------------
# style and palette


def test_style_sheet_is_package_data_and_holds_the_one_palette() -> None:
    sheet = scara.data_path(plots.STYLE_SHEET)
    assert sheet.is_file() and sheet.parent == Path(scara_data.__file__).parent
    colours = plots.palette()
    assert len(colours) == len(set(colours)) == 10
    assert "#F0E442" not in colours  # Okabe and Ito's yellow: too pale on white
    assert colours[:3] == ["#0072B2", "#D55E00", "#009E73"]
    assert plots.style_params()["savefig.dpi"] == 120


def test_figures_are_drawn_in_the_style_without_changing_the_users_rcparams(robot) -> None:
    before = dict(matplotlib.rcParams)
    rows = [
        {"sample": i, "run": "a", "status": "ok", "rms_position_error_m": 0.01 * (i + 1)}
        for i in range(5)
    ]
    made = [
        plots.manipulability_figure(robot),
        campaign_figures.metric_figure(rows, [("a", "run A")], "rms_position_error_m")[0],
    ]
    for fig in made:
        ax = fig.axes[0]
        assert not ax.spines["top"].get_visible()  # the sheet's, not Matplotlib's default
        assert ax.title.get_fontsize() == pytest.approx(10.5)
    assert dict(matplotlib.rcParams) == before
    for func in (
        identification_report.excitation_figure,
        identification_report.torque_validation_figure,
        identification_report.base_parameter_figure,
        identification_report.tracking_figure,
    ):
        assert func.__wrapped__  # drawn inside plots.styled


def test_a_run_keeps_its_colour_by_its_place_in_the_study() -> None:
    names = ["a", "b", "c", "d"]
    with plots.run_order(["x", "y"], names):
        assert plots.run_colours(["d", "b"]) == {"d": plots.palette()[3], "b": plots.palette()[1]}
        assert plots.run_colours(["x"]) == {"x": plots.palette()[0]}
        # names of no group (a sweep's values): by their place in the figure
        assert plots.run_colours(["p = 1", "p = 5"]) == dict(
            zip(["p = 1", "p = 5"], plots.palette())
        )
    assert plots.run_colours(["d", "b"]) == {"d": plots.palette()[0], "b": plots.palette()[1]}


def test_the_same_run_has_the_same_colour_in_every_figure(study_runs) -> None:
    names = list(study_runs)
    labels = plots.legend_labels(study_runs)
    with plots.run_order(names):
        osc = plots.control_error_figure(
            {n: study_runs[n] for n in names if n.startswith("operational")}, "osc"
        )
        every = comparison.error_figure(study_runs)
    for n in ("operational_space_integral", "operational_space_plain"):
        colour = to_hex(plots.palette()[names.index(n)])  # 5th and 6th of the study
        assert _line_colours(osc, labels[n]) == {colour}
        (title,) = [t for t in every.findobj(matplotlib.text.Text) if t.get_text() == labels[n]]
        assert to_hex(title.get_color()) == colour


# ------------------------------------------------------------------------------------------
# ellipses


def test_ellipse_figures_share_one_scale_and_fit_the_arm_and_the_ellipses(
    robot, monkeypatch
) -> None:
    drawn = []
    # save_ellipsoid_figures saves through the name in its own module
    monkeypatch.setattr(plots.kinematics, "save", lambda fig, path: drawn.append(fig) or path)
    plots.save_ellipsoid_figures(robot, TH2_DEG, Path("unused"))
    assert len(drawn) == 4
    mid = 0.5 * (robot.q_lower[2] + robot.q_upper[2])
    qs = [np.array([0.0, np.radians(th2), mid, 0.0]) for th2 in TH2_DEG]
    scale = plots.ellipse_scale(robot, qs)
    radii: dict[str, list[float]] = {"velocity": [], "force": []}
    ratios: dict[str, list[float]] = {"velocity": [], "force": []}
    for fig, q in zip(drawn, qs):
        ells = {"velocity": scara.kinematics.velocity_ellipsoid(robot, q),
                "force": scara.kinematics.force_ellipsoid(robot, q)}  # fmt: skip
        for ax, kind in zip(fig.axes, ("velocity", "force")):
            (outline,) = [ln for ln in ax.get_lines() if ln.get_gid() == f"{kind}-ellipse"]
            xy = np.column_stack([outline.get_xdata(), outline.get_ydata()])
            radii[kind].append(np.linalg.norm(xy - ells[kind].center, axis=1).max())
            ratios[kind].append(radii[kind][-1] / ells[kind].semi_axes.max())
        # both panels have the same limits, fitted to the arm and both ellipses
        data = np.vstack([np.column_stack([ln.get_xdata(), ln.get_ydata()])
                          for ax in fig.axes for ln in ax.get_lines()])  # fmt: skip
        for ax in fig.axes:
            for k, (lo, hi) in enumerate((ax.get_xlim(), ax.get_ylim())):
                assert lo < data[:, k].min() and data[:, k].max() < hi  # nothing clipped
                assert np.ptp(data[:, k]) >= 0.6 * (hi - lo)  # no empty half
        assert f"1 m/s per rad/s as {scale.velocity:.3g} m" in fig.get_suptitle()
        assert "one scale for th2 = 90, 45, 20, 5 deg" in fig.get_suptitle()
        for kind, common in (("velocity", scale.velocity), ("force", scale.force)):
            longest = ells[kind].semi_axes.max()
            if longest * common >= plots.kinematics.VISIBLE:  # the common scale shows it
                assert ratios[kind][-1] == pytest.approx(common, rel=1e-3), kind
            else:  # its own scale, stated: its longest semi-axis drawn 0.4 m long
                assert radii[kind][-1] == pytest.approx(0.4, rel=1e-3), kind
                own = 0.4 / longest
                assert (
                    f"the {kind} ellipse on its own scale, 1 N per N m as {own:.3g} m"
                    if kind == "force"
                    else f"the {kind} ellipse on its own scale"
                ) in fig.get_suptitle()
    for kind in ratios:  # every ellipse seen: none drawn under 0.1 m, the longest 0.4 m
        assert min(radii[kind]) >= plots.kinematics.VISIBLE - 1e-9, kind
        assert max(radii[kind]) == pytest.approx(0.4, rel=1e-3)
    force = ratios["force"]  # the force ellipses at 90 and 45 deg were a smudge before
    assert force[0] != pytest.approx(scale.force, rel=1e-3)


# ------------------------------------------------------------------------------------------
# errors on a log axis, labels


def test_log_error_plots_take_their_lower_limit_from_the_data(study_runs) -> None:
    figs = [plots.control_error_figure(study_runs, "all"), comparison.error_figure(study_runs)]
    for fig in figs:
        for ax in fig.axes:
            if ax.get_visible() and ax.get_yscale() == "log":
                bottom, top = ax.get_ylim()
                assert 1e-12 < bottom < top
                late = [ln.get_ydata()[ln.get_xdata() > 0.1] for ln in ax.get_lines()]
                values = np.concatenate(late)
                values = values[np.isfinite(values) & (values > 0)]
                assert np.mean(values >= bottom) > 0.98  # the data is not cut off


def test_log_lower_limit_skips_the_zero_start_and_floors_round_off() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    e = np.where(t < 0.05, 0.0, 1e-3 * (1.0 + t))
    assert plots.log_lower_limit([(t, e)]) == pytest.approx(0.5 * np.percentile(e[t >= 0.1], 1))
    assert plots.log_lower_limit([(t, 1e-16 * np.ones_like(t))]) == 1e-12
    assert plots.log_lower_limit([(t, np.zeros_like(t))]) is None


def test_runs_are_labelled_in_words_and_symbols_never_by_identifier(study_runs, robot) -> None:
    labels = plots.legend_labels(study_runs)
    assert labels["robust_eps_0.005"] == "Robust control, ε = 0.005"
    assert labels["operational_space_integral"].endswith("k_i = 1000")
    assert labels["adaptive"] == "Adaptive control (Slotine-Li)"
    assert len(set(labels.values())) == len(labels)
    assert plots.clik_label("pseudoinverse_joint_range") == "pseudoinverse, joint range"
    assert plots.clik_label("second_order") == "second order"
    from scara.study import groups
    from scara.study_config import load_study

    from scara.views.controllers import view_of

    cfg = load_study(scara.data_path("scenarios/seed_study.toml"))
    figs = [comparison.error_figure(study_runs), comparison.bar_figure(
        {n: {**r.metrics(), "controller": r.controller, "gains": r.gains}
         for n, r in study_runs.items()})]  # fmt: skip
    for controller, names in groups(cfg).items():
        cls = next(s for s in cfg.runs if s.controller == controller).controller_class()
        runs = {n: study_runs[n] for n in names}
        figs += [fig for _, _, fig in view_of(cls).figures(runs, robot, controller)]
    for fig in figs:
        for text in _texts(fig):
            assert not any(n in text for n in study_runs if "_" in n), text


# ------------------------------------------------------------------------------------------
# several runs: the first and the differences, effort limits


def test_torques_show_the_first_run_and_the_others_differences(study_runs) -> None:
    a, b = study_runs["robust_eps_0.005"], study_runs["robust_eps_0.01"]
    fig = plots.torque_figure({"a": a, "b": b}, "two runs")
    axes = np.array(fig.axes[:12]).reshape(4, 3)
    for j in range(4):
        (first,) = axes[j, 0].get_lines()  # the seed's limits are far: not in this panel
        np.testing.assert_array_equal(first.get_ydata(), a.tau[:, j])
        (diff,) = axes[j, 1].get_lines()
        np.testing.assert_allclose(diff.get_ydata(), b.tau[:, j] - a.tau[:, j], atol=1e-12)
        # every limit a line: each run's share of it, and the limit at 1
        share_b, share_a, limit = axes[j, 2].get_lines()  # the first run drawn last
        assert limit.get_label() == "effort limit" and float(limit.get_ydata()[0]) == 1.0
        np.testing.assert_allclose(share_a.get_ydata(), np.abs(a.tau[:, j]) / a.effort_limit[j])
        np.testing.assert_allclose(share_b.get_ydata(), np.abs(b.tau[:, j]) / b.effort_limit[j])
        assert axes[j, 2].get_ylim()[1] >= 1.0


def test_an_effort_limit_within_reach_is_drawn_as_lines(study_runs) -> None:
    run = study_runs["computed_torque"]
    peak = np.abs(run.tau).max(axis=0)
    near = dataclasses.replace(run, effort_limit=1.2 * peak)
    fig = plots.torque_figure({"ct": near}, "one run")
    for j, ax in enumerate(np.array(fig.axes).reshape(4, 2)[:, 0]):
        levels = sorted(float(ln.get_ydata()[0]) for ln in ax.get_lines()
                        if ln.get_label() == "effort limit")  # fmt: skip
        assert levels == pytest.approx([-1.2 * peak[j], 1.2 * peak[j]])


# ------------------------------------------------------------------------------------------
# waypoints


def test_coinciding_waypoints_share_one_label() -> None:
    traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
    labels = plots.waypoint_labels(traj.waypoints, traj.blended)
    texts = [lb.text for lb in labels]
    assert "1, 24" in texts and "2, 25" in texts
    assert "24" not in texts and "25" not in texts
    assert "21" in texts and "22" in texts  # 2 cm apart: two labels
    assert sum(len(t.split(", ")) for t in texts) == len(traj.waypoints)
    assert [lb.text for lb in labels if lb.blended] == [str(k + 1) for k in traj.blended]
    fig = plots.trajectory_3d_figure(traj, dt=0.1)
    assert "1, 24" in _texts(fig)


def test_waypoints_within_the_tolerance_merge_and_others_do_not() -> None:
    w = np.array([[0.0, 0.0, 0.0, 0.0], [0.0005, 0.0, 0.0, 1.0], [0.01, 0.0, 0.0, 0.0]])
    assert [lb.text for lb in plots.waypoint_labels(w, tol=1e-3)] == ["1, 2", "3"]
    assert [lb.text for lb in plots.waypoint_labels(w, tol=1e-4)] == ["1", "2", "3"]


# ------------------------------------------------------------------------------------------
# the scenario scripts


def test_scenario_scripts_write_the_studys_file_names(short_study) -> None:
    """The scripts name their figures as the study does: the kinematics, path and CLIK ones
    literally, the control ones through their class's figures hook and the study's prefix."""
    from scara.control import AdaptiveController, OperationalSpaceController, RobustController

    from scara.views.controllers import view_of

    out, _, _ = short_study
    made = {p.name for p in (out / "figures").glob("*.png")}
    scripts = sorted((ROOT / "scenarios").glob("0*.py"))
    assert len(scripts) == 6
    for script in scripts:
        text = script.read_text()
        names = set(re.findall(r"[\w.]+\.png", text))
        assert names <= made, (script.name, names - made)
        if "Controller" in text:
            assert ".figures(" in text and "view_of(" in text and not names, script.name
    for cls in (RobustController, AdaptiveController, OperationalSpaceController):
        view = view_of(cls)
        assert {f"{view.prefix}_{kind}.png" for kind in view.figure_kinds} <= made, cls.name
