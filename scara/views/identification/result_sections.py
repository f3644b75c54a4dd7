"""The report's sections on what the identification found: the physical consistency of the
estimate, the payload, the torque validation on other paths, the tracking by computed torque
on the nominal, identified and true models, and the provenance.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scara.core.numbers import number
from scara.views.campaign_report import _table
from scara.views.identification.words import (
    TRACKING_FIGURE,
    TRACKING_RUNS,
    FigureRef,
    _joint_header,
    _mm,
    _percent,
    _yes,
    in_std,
    path_label,
    payload_text,
    torque_unit,
    validation_figure,
)
from scara.views.text import md_code, md_text


def _failed_within_noise(checks: list[dict[str, Any]], std: dict[str, float]) -> str:
    """A sentence on the failed checks whose estimate is within 3 std of the bound."""
    near = [md_code(ck["parameter"]) for ck in checks if not ck["holds"]
            and std.get(ck["parameter"], 0.0) > 0
            and abs(ck["value"]) < 3.0 * std[ck["parameter"]]]  # fmt: skip
    if not near:
        return ""
    return (
        f" The estimate of {', '.join(near)} is within 3 standard deviations of the bound: "
        "the data do not tell its sign."
    )


def _consistency_section(result) -> list[str]:
    c = result.summary["consistency"]
    r = c["reconstruction"]
    std = {row["name"]: row["std"] for row in result.summary["base_parameters"]}

    def ratio(ck: dict[str, Any]) -> str:
        sd = std.get(ck["parameter"], 0.0)
        return in_std(ck["value"] / sd) if sd > 0 else "n/a"

    rows = [[md_text(ck["check"]), md_code(ck["parameter"]), number(ck["value"]), ratio(ck),
             _yes(ck["holds"])] for ck in c["checks"]]  # fmt: skip
    eig = ", ".join(number(v) for v in r["min_pseudo_inertia_eigenvalue"])
    verdict = (
        "A physically consistent full parameter set (every link's pseudo-inertia positive "
        "definite, armatures and friction non-negative) reproduces the identified base "
        "parameters"
        if r["consistent"]
        else "**No physically consistent full parameter set reproducing the identified base "
        "parameters was found**"
    )
    return [
        "## Physical consistency",
        "",
        "The sign checks the base combinations determine: "
        + ("all hold." if c["all_checks_hold"] else "**some fail**.")
        + _failed_within_noise(c["checks"], std),
        "",
        _table(
            ["check", "base parameter", "estimate", "estimate / std", "holds"], rows, numeric_from=2
        ),  # fmt: skip
        "",
        (
            f"{verdict}: the parameters closest to the nominal URDF's, written as "
            "[identified.urdf](identified.urdf)."
            if r["consistent"]
            else f"{verdict} (the closest found is not physical: no identified.urdf is written, "
            "and the tracking comparison has no identified model)."
        )
        + " Largest relative base residual "
        f"{number(r['base_residual'])}; smallest eigenvalue of each link's pseudo-inertia "
        f"{eig}; optimiser: {md_text(r['message'])}.",
        "",
    ]


def _payload_section(result) -> list[str]:
    p = result.summary.get("payload_kg")
    if not p:
        return ["## Payload", "", "No payload experiment (payload 0).", ""]
    axes = "xyz"
    offsets = [f"{a}: {_mm(v)}" for a, v in zip(axes, p.get("com_offset_m") or []) if v is not None]
    hidden = [a for a in axes if a not in p.get("observable", [])]
    err = p["estimate"] - p["true"]
    out = [
        "## Payload",
        "",
        f"From the change of the base parameters between the experiments without and with the "
        f"payload: {payload_text(p)} (true {number(p['true'])} kg; error {number(err)} kg, "
        f"{number(err / p['std']) if p['std'] > 0 else 'n/a'} std).",
    ]
    if offsets:
        out.append(
            "Offset of its centre of mass from the end-effector frame: " + ", ".join(offsets)
            + (f" ({', '.join(hidden)}: not observable from the base parameters)" if hidden
               else "") + "."
        )  # fmt: skip
    return out + [""]


def _validation_section(result, fig: FigureRef) -> list[str]:
    s, model = result.summary, result.model
    val = s.get("validation") or {}
    out = ["## Validation", ""]
    if not val:
        return out + ["No validation path.", ""]
    out += [
        "The torque the identified model predicts along other paths, logged like the "
        "excitation (same sensors, its own noise) and filtered like it, against the measured "
        "torque.",
        "",
    ]
    for key, v in val.items():
        span = ""
        if key in result.validations:
            t = np.asarray(result.validations[key]["t"])
            span = f" ({number(float(t[-1] - t[0]))} s)"
        label = path_label(key)
        out += [f"### {md_text(label[0].upper() + label[1:])}{span}", ""]
        rows, joints = [], _joint_header(model, len(v["relative"]))
        for j in range(len(v["relative"])):
            u = torque_unit(model, j)
            rows.append([
                joints[j], f"{number(v['rms_torque_error'][j])} {u}",
                f"{number(v['rms_torque'][j])} {u}", _percent(v["relative"][j]),
                "yes" if v["moves"][j] else "no",
            ])  # fmt: skip
        header = ["joint", "RMS error", "RMS torque", "relative", "moves"]
        out += [_table(header, rows, numeric_from=1), ""]
        out += fig(
            validation_figure(key),
            f"Joint torque along {label}: measured (filtered like the excitation's) and "
            "predicted by the identified model, and their difference below, per joint; the "
            "RMS error in each panel's title.",
        )
    return out


def _tracking_section(result, fig: FigureRef) -> list[str]:
    tr = result.summary.get("tracking")
    if not tr:
        return []
    gains = ", ".join(f"{md_text(k)} = {v:g}" for k, v in (tr.get("gains") or {}).items())
    rows = [
        [label, _mm(tr[key]["rms_position_error_m"]), _mm(tr[key]["max_position_error_m"]),
         f"{number(1e3 * tr[key]['max_orientation_error_rad'])} mrad"]
        for key, label in TRACKING_RUNS
        if key in tr
    ]  # fmt: skip
    header = ["model", "RMS position error", "max position error", "max orientation error"]
    out = [
        "## Tracking",
        "",
        "Computed torque along the seed study's path on the plant carrying the payload, with "
        f"the seed study's gains ({gains}), on three models: the nominal one, the identified "
        "one (identified.urdf with the identified payload) and the plant's own.",
        "",
        _table(header, rows, numeric_from=1),
        "",
    ]
    out += fig(
        TRACKING_FIGURE,
        "Position error norm of computed torque along the seed study's path on the plant with "
        "the payload, with the nominal, identified and true models (log scale).",
    )
    return out


def _provenance_section(summary: dict[str, Any]) -> list[str]:
    p = summary.get("provenance")
    if not p:
        return []
    from scara.views.report_overview import provenance  # the study report's section

    try:
        return provenance(p)
    except (KeyError, TypeError):  # a provenance of another shape: its fields as they are
        rows = [[md_text(k), md_code(v)] for k, v in p.items()]
        return ["## Provenance", "", _table(["what", "value"], rows), ""]
