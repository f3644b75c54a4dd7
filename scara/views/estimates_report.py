"""The report's words on an adaptive run's parameter estimates, from their metrics.

:func:`estimate_paragraph` turns the flat metrics of :meth:`scara.estimates.EstimateStudy.metrics`
(as the study's summary keeps them) into Markdown: the base parameters' table, what converged
and what only drifted; every number in it is one of those metrics.
"""

from __future__ import annotations

import numpy as np

from scara.core.numbers import number
from scara.views.text import md_text

#: [-] a base parameter that started right and ends further off than this, relative to its
#: true value, is flagged in the table ("moved off")
MOVED_OFF = 0.1


def metric_entries(m: dict, prefix: str) -> dict[tuple[str, str], dict[str, float]]:
    """The per-name entries of :meth:`EstimateStudy.metrics` with ``prefix`` (``pi_base``,
    ``pi``, ``pi_free``, ``pi_free_rest``): (name, unit) -> {field: value}, in order."""
    out: dict[tuple[str, str], dict[str, float]] = {}
    for key, value in m.items():
        head, sep, rest = key.partition(":")
        if not sep or head != prefix:
            continue
        name, unit, field = rest.rsplit(":", 2)
        out.setdefault((name, unit), {})[field] = value
    return out


def _as_text(entries: dict[tuple[str, str], dict]) -> dict[tuple[str, str], dict]:
    """:func:`metric_entries` with each (name, unit) as Markdown text (:func:`md_text`): the
    names come from the URDF's joints, text a user wrote."""
    return {(md_text(name), md_text(unit)): v for (name, unit), v in entries.items()}


def _n(x: float, unit: str = "") -> str:
    """A number for the report, 3 significant digits (:func:`scara.campaign.report.number`:
    ``0.000259``, ``-2.13 × 10⁻⁸``), with its unit."""
    return number(x) + (f" {unit}" if unit else "")


def _q(x: float, unit: str = "") -> str:
    """A number for the report, 4 significant digits (3, as :func:`_n`, where that would take
    an exponent), with its unit."""
    text = f"{x:.4g}"
    return (_n(x) if "e" in text else text) + (f" {unit}" if unit else "")


def _s(x: float) -> str:
    """A time [s] for the report: three decimals below 10 s, else 3 significant digits."""
    return f"{x:.3f}" if abs(x) < 10.0 else _n(x)


def _pct(x: float) -> str:
    """A measured fraction in per cent, 3 significant digits."""
    return f"{_n(100.0 * x)} %"


def _rule_pct(x: float) -> str:
    """A set fraction (a rule's threshold) in per cent, as it was set: ``10 %``."""
    return f"{100.0 * x:g} %"


def _join(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def estimate_paragraph(m: dict, payload: float, who: str) -> tuple[list[str], str]:
    """The report's lines on the estimates of one run (from its metrics), and the clause the
    conclusion may add (only if the numbers support it)."""
    if "pi_base_parameters" not in m:
        return (
            [
                f"**Parameter estimates{who}.** The run does not record its plant: its estimates "
                "are not compared with true parameters.",
                "",
            ],
            "",
        )
    base, full, free, rest = (_as_text(metric_entries(m, prefix))
                              for prefix in ("pi_base", "pi", "pi_free", "pi_free_rest"))  # fmt: skip
    wrong = [(k, v) for k, v in base.items() if "converged" in v]
    right = [(k, v) for k, v in base.items() if "converged" not in v]
    loaded = [(k, v) for k, v in base.items() if v["payload"]]
    out = _path_lines(m, payload, who) + _base_table(base) + _rule_lines(m)
    text = _started_wrong_text(m, wrong)
    if payload:
        text += _payload_text(loaded)
    if right:
        text += _started_right_text(m, right, any_wrong=bool(wrong))
    out += [text, "", _free_coordinates_text(m, full, free, rest, who), ""]
    out += physical_lines(m, who)
    return out, _conclusion_clause(loaded, payload)


def physical_lines(m: dict, who: str) -> list[str]:
    """Whether the estimates stayed physically consistent (:mod:`scara.model.physical`): a
    table of the bodies whose pseudo-inertia lost its positive definiteness, flagged, or one
    sentence that none did."""
    bodies = _as_text(metric_entries(m, "pi_body"))
    motors = _as_text(metric_entries(m, "pi_motor"))
    if not bodies:
        return []
    left = [(k, v) for k, v in bodies.items() if v["inconsistent_fraction"] > 0]
    neg = [name for (name, _), v in motors.items() if v["negative"]]
    projected = (
        " (projected after every update: the run's option `project`)"
        if m.get("pi_projected")
        else ""
    )
    if not left and not neg:
        return [
            f"**Physical consistency{who}.** The estimates stay physically consistent "
            f"throughout{projected}: every body's pseudo-inertia positive semidefinite, "
            "armatures and viscous friction >= 0.",
            "",
        ]
    out = [
        f"**Physical consistency{who}: NOT physical.** The estimates leave the set of "
        "physically consistent parameters (a body's pseudo-inertia "
        "[[tr(I)/2 1 - I, h], [h^T, m]] must be positive semidefinite: positive mass, a "
        "positive definite inertia about the centre of mass):",
        "",
        "| body | smallest eigenvalue at the end [kg m^2] | time not physical [-] | flag |",
        "|---|--:|--:|---|",
    ]
    for (name, _), v in left:
        flag = "**not physical at the end**" if v["min_eigenvalue"] < 0 else "recovered"
        out.append(f"| {name} | {_n(v['min_eigenvalue'])} | {_n(v['inconsistent_fraction'])} "
                   f"| {flag} |")  # fmt: skip
    if neg:
        out += ["", f"A negative armature or viscous friction at the end: {_join(neg)}."]
    return out + [""]


def _path_lines(m: dict, payload: float, who: str) -> list[str]:
    """The opening paragraph: the payload, the base parameters, the path's rank and
    condition, and what the table below shows."""
    n_base = m["pi_base_parameters"]
    k = m["pi_base_path_identifiable"]
    ident = f"all {n_base} are" if k == n_base else f"{k} of the {n_base} are"
    cond = (
        f", condition number {_n(m['pi_path_condition'])} with its columns scaled"
        if "pi_path_condition" in m
        else ""
    )
    plant = (
        f"The plant carries a {payload:g} kg payload that the model does not know. "
        if payload
        else "The plant carries no payload. "
    )
    return [
        f"**Parameter estimates{who}.** {plant}The torque depends on the {m['pi_parameters']} "
        f"parameters only through {n_base} base parameters (combinations of them, "
        "`scara.dynamics.base_parameters`); along this run the regressor of the plant's "
        f"motion has rank {m['pi_path_rank']} of {n_base}{cond}, over {m['pi_path_samples']} "
        f"sampled states: {ident} identifiable along the path. Estimate errors pi^ - pi "
        "(pi: the plant's true parameters), projected onto the base parameters:",
        "",
    ]


def _base_table(base: dict[tuple[str, str], dict]) -> list[str]:
    """The base parameters' table: true value, initial and final error, their ratio, the own
    time constant and the status of each."""
    out = [
        "| base parameter | true [row's unit] | initial error [row's unit] | final error "
        "[row's unit] | final / initial [-] | own time constant [s] | status |",
        "|---|--:|--:|--:|--:|--:|---|",
    ]
    for (name, unit), v in base.items():
        rel0 = (
            f" ({_pct(v['initial_relative_error'])})"
            if v.get("initial_relative_error", 0.0) != 0.0
            else ""
        )
        rel1 = f" ({_pct(v['final_relative_error'])})" if "final_relative_error" in v else ""
        ratio = _n(abs(v["final_error"] / v["initial_error"])) if "converged" in v else "-"
        tau = _s(v["tau_predicted_s"]) if "tau_predicted_s" in v else "not excited"
        out.append(
            f"| {name} [{unit}] | {_q(v['true'])} | {_q(v['initial_error'])}{rel0} | "
            f"{_n(v['final_error'])}{rel1} | {ratio} | {tau} | {_status(v)} |"
        )
    return out


def _status(v: dict) -> str:
    """A base parameter's status in the table: started right, converged or not, and whether
    it carries the payload."""
    if "converged" not in v:
        status = "started right"
        off = v.get("final_relative_error")
        if off is not None and abs(off) > MOVED_OFF:
            status += f", **moved off by {_pct(off)}**"
    else:
        status = "converged" if v["converged"] else "not converged"
    if v["payload"]:
        status += ", carries the payload"
    return status


def _rule_lines(m: dict) -> list[str]:
    """The convergence rule under the table, and how many base parameters would meet it
    within the run at these gains."""
    return [
        "",
        f"Rule: a base parameter that started wrong has converged when its final error is at "
        f"most {_rule_pct(m['pi_converged_fraction'])} of its initial error. The own time "
        "constant is that of its error if it alone were wrong, averaged along the run (see "
        f"`scara/control/adaptive.py`): at these gains, {m['pi_base_fast']} of the "
        f"{m['pi_base_parameters']} would meet the rule within the {m['pi_duration_s']:g} s "
        "run (time constant x ln 10 within the run).",
        "",
    ]


def _started_wrong_text(m: dict, wrong: list) -> str:
    """What started wrong and what converged, with each one's errors and time constants."""
    n_base = m["pi_base_parameters"]
    if not wrong:
        return f"All {n_base} base parameters started at their true values."
    parts = []
    for (name, unit), v in wrong:
        done = "converged" if v["converged"] else "not converged"
        meas = (
            f"; its error stayed within 1/e of its start from t = {_s(v['tau_measured_s'])} s on"
            if "tau_measured_s" in v
            else "; its error did not stay within 1/e of its start"
        )
        pred = (
            f" (own time constant {_s(v['tau_predicted_s'])} s)" if "tau_predicted_s" in v else ""
        )
        parts.append(
            f"{name}: error {_q(v['initial_error'], unit)} at the start, "
            f"{_n(v['final_error'], unit)} at the end ({done}){meas}{pred}"
        )
    return (
        f"{m['pi_base_started_wrong']} of the {n_base} started wrong, and "
        f"{m['pi_base_converged']} converged. " + "; ".join(parts) + "."
    )


def _payload_text(loaded: list) -> str:
    """The base parameters the payload changes, in the initial estimate and in the plant."""
    if not loaded:
        return " The payload changes none of the base parameters."
    return (
        f" The payload changes {len(loaded)} base parameter"
        f"{'s' if len(loaded) > 1 else ''}: "
        + _join(
            [
                f"{n} ({_q(v['true'] + v['initial_error'], u)} in the initial "
                f"estimate, {_q(v['true'], u)} in the plant)"
                for (n, u), v in loaded
            ]
        )  # fmt: skip
        + "."
    )


def _started_right_text(m: dict, right: list, any_wrong: bool) -> str:
    """What started right: the ones furthest off at the end, and their own time constants
    against the run's duration."""
    text = (
        f" The other {len(right)} started right"
        if any_wrong
        else f" All {len(right)} started right"
    )
    text += _furthest_off(right) + "."
    slow = [v["tau_predicted_s"] for _, v in right if "tau_predicted_s" in v]
    if slow:
        text += (
            f" Their own time constants along this path are {_n(min(slow), 's')} to "
            f"{_n(max(slow), 's')} against the {m['pi_duration_s']:g} s run"
            + (
                ": had they started wrong, they would not have converged within it."
                if min(slow) * np.log(10.0) > m["pi_duration_s"]
                else "."
            )
        )
    return text


def _furthest_off(right: list) -> str:
    """The clauses on the base parameters that started right and ended furthest off: relative
    to their true value, and for those whose true value is zero, absolutely."""
    text = ""
    drift = sorted(
        [(abs(v["final_relative_error"]), n, u, v) for (n, u), v in right
         if "final_relative_error" in v], key=lambda x: x[0], reverse=True,
    )  # fmt: skip
    if drift:
        worst, name, unit, v = drift[0]
        text += (
            f"; at the end the one furthest off, relative to its true value, is {name}: "
            f"{_n(v['final_error'], unit)} against {_q(v['true'], unit)} ({_pct(worst)})"
        )
        if len(drift) > 1:
            text += f", the next {drift[1][1]} ({_pct(drift[1][0])})"
    zero = [(abs(v["final_error"]), n, u) for (n, u), v in right
            if "final_relative_error" not in v]  # fmt: skip
    if zero:
        e, name, unit = max(zero)
        text += f"; those whose true value is zero ended within {_n(e, unit)} of it ({name})"
    return text


def _free_coordinates_text(m: dict, full: dict, free: dict, rest: dict, who: str) -> str:
    """The non-identifiable coordinates: what they are, the entries of pi shown, the dependent
    coordinates that moved and the largest change among the others."""
    n_free = m["pi_free_parameters"]
    text = (
        f"**Non-identifiable coordinates{who}.** Beyond the {m['pi_base_parameters']} base "
        f"parameters, pi has {n_free} coordinates the torque does not depend on (the dependent "
        "entries of the base: changing one with the base parameters fixed leaves Y pi "
        "unchanged). No run can measure them; the law moves them only as its gains split each "
        "base change: pi^ moves along K_pi^-1 Y^T, which with K_pi^-1 = gamma I is the change "
        "of least norm that realises the base change."
    )
    ends = [f"{n} ends at {_q(v['final'], u)} against the true {_q(v['true'], u)}"
            for (n, u), v in full.items()]  # fmt: skip
    if ends:
        text += (
            f" Of the {m['pi_parameters']} parameters, {m['pi_shown']} are off their true value "
            f"or their start by more than {_rule_pct(m['pi_shown_fraction'])} of their group's "
            "scale at some time: " + _join(ends) + "."
        )
    if free:
        text += (
            f" {m['pi_free_moved']} of the {n_free} dependent coordinates moved that much: "
            + _join([f"{n} (error {_q(v['initial_error'], u)} at the start, "
                     f"{_q(v['final_error'], u)} at the end; the least-norm split predicts "
                     f"{_q(v['predicted_final_error'], u)})" for (n, u), v in free.items()])
            + "."
        )  # fmt: skip
    else:
        text += f" None of the {n_free} dependent coordinates moved that much."
    for (n, u), v in rest.items():
        text += f" The others changed by at most {_n(v['change'], u)} ({n})."
    return text


def _conclusion_clause(loaded: list, payload: float) -> str:
    """The clause the conclusion adds: whether the base parameter that carries the payload
    converged (only with a payload that changes one that started wrong)."""
    loaded_wrong = [(n, v) for (n, _), v in loaded if "converged" in v]
    failed = [n for n, v in loaded_wrong if not v["converged"]]
    if payload and failed:
        return (
            f", although the estimate of {_join(failed)}, which carries the payload, did not "
            "converge"
        )
    if payload and loaded_wrong:
        what = _join([n for n, _ in loaded_wrong])
        return f", as the estimate of {what}, which carries the payload, converged"
    return ""
