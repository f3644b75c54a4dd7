"""The front of the study report: its provenance and its key results.

The key results are a line per section with its headline numbers, formatted as the section
formats them, every one from the study's summary.
"""

from __future__ import annotations

from typing import Any

from scara.core.numbers import quantity
from scara.views.report_blocks import table
from scara.views.text import md_code, md_text


def provenance(p: dict[str, Any]) -> list[str]:
    """The section "Provenance": files with their SHA-256, versions, commit, date."""
    git = p.get("git")
    if git is None:
        commit = f"not recorded: {md_text(p.get('git_null_reason', 'unknown'))}"
    else:
        commit = md_code(git["commit"]) + (" with uncommitted changes" if git["dirty"] else "")
    files = [("URDF", "urdf"), ("study file", "study_file"), ("trajectory file", "trajectory_file")]
    rows = [["scara", md_text(p["scara"]), ""]]
    rows += [[label, md_code(p[key]["path"]), md_code(p[key]["sha256"])] for label, key in files]
    rows += [
        [name, md_text(p[key]), ""]
        for name, key in (
            ("Python", "python"),
            ("Pinocchio", "pinocchio"),
            ("NumPy", "numpy"),
            ("SciPy", "scipy"),
            ("Numba", "numba"),
        )
    ]
    rows += [["git commit", commit, ""], ["date (UTC)", md_text(p["date_utc"]), ""]]
    return ["## Provenance", "", table(["what", "path or version", "SHA-256"], rows), ""]


def key_results(s: dict[str, Any], cfg) -> list[str]:
    """The section "Key results": a line per section with its headline numbers, formatted as
    the section formats them (:func:`quantity`), every one from the summary ``s``."""
    from scara.views import chatter, comparison

    k, tr, ck, dyn, ct = s["kinematics"], s["trajectory"], s["clik"], s["dynamics"], s["control"]
    ell, q = k["ellipsoids"], quantity
    ratio = [max(r["velocity_semi_axes"]) / min(r["velocity_semi_axes"]) for r in ell]
    by_err = sorted(ck, key=lambda n: ck[n]["max_position_error_m"])
    lo, hi = ck[by_err[0]]["max_position_error_m"], ck[by_err[-1]]["max_position_error_m"]
    out_of_range = [n for n, m in ck.items() if any(m.get("joint_limit_samples") or [])]
    lines = [
        f"**Kinematics**: the manipulability falls from {q(ell[0]['manipulability'], 'm^2')} at "
        f"th2 = {ell[0]['th2_deg']:g} deg to {q(ell[-1]['manipulability'], 'm^2')} at "
        f"{ell[-1]['th2_deg']:g} deg; the velocity ellipse's axis ratio grows from "
        f"{q(ratio[0])} to {q(ratio[-1])}.",
        f"**Trajectory**: {tr['waypoints']} waypoints, {tr['segments']} segments, "
        f"{tr['duration_s']:g} s; peak speed {q(tr['max_speed_m_s'], 'm/s')}, abs(sin th2) >= "
        f"{q(tr['min_abs_sin_th2'])} along the path.",
        f"**CLIK**: largest position error from {q(lo, 'm')} ({md_text(by_err[0])}) to "
        f"{q(hi, 'm')} ({md_text(by_err[-1])}, {q(hi / lo) if lo > 0 else 'n/a'} times as much); "
        + (f"outside the joint range: {', '.join(map(md_text, out_of_range))}." if out_of_range
           else "every scheme stays within the joint range."),
        f"**Dynamic model**: {dyn['n_base_parameters']} of the {dyn['n_parameters']} "
        f"parameters are identifiable; gravity on the quill "
        f"{q(dyn['g_at_start_model'][2], 'N')} for the model, "
        f"{q(dyn['g_at_start_plant'][2], 'N')} for the plant with its "
        f"{s['study']['payload_kg']:g} kg payload.",
    ]  # fmt: skip
    specs = {r.name: r for r in cfg.runs}
    from scara.views.labels import run_labels

    word = {n: md_text(w) for n, w in run_labels(tuple(cfg.runs))}  # "Robust control, ε = 0.005"
    for names in cfg.groups().values():
        title, runs = specs[names[0]].controller_class().title, {n: ct[n] for n in names}
        best = min(runs, key=lambda n: runs[n]["max_position_error_m"])
        worst = max(runs, key=lambda n: runs[n]["max_position_error_m"])
        m = runs[best]
        if len(runs) == 1:
            text = (f"largest position error {q(m['max_position_error_m'], 'm')} (RMS "
                    f"{q(m['rms_position_error_m'], 'm')})")  # fmt: skip
        else:
            text = (f"largest position error from {q(m['max_position_error_m'], 'm')} "
                    f"({word.get(best, md_text(best))}) to "
                    f"{q(runs[worst]['max_position_error_m'], 'm')} "
                    f"({word.get(worst, md_text(worst))})")  # fmt: skip
        said = [chatter.sentence(word.get(n, md_text(n)), runs[n]) for n in names]
        lines.append(f"**{md_text(title)}**: {text}." + "".join(f" {t}" for t in said if t))
    table = s.get("comparison", {}).get("runs") or comparison.rows(ct)
    top = s.get("comparison", {}).get("best") or comparison.best(table)
    best_of = [
        f"{header} {q(table[top[key][0]][key], unit)} "
        f"({', '.join(word.get(n, md_text(n)) for n in top[key])})"
        for key, header, unit, _, _ in comparison.COLUMNS[:3]
        if top.get(key)
    ]
    lines.append("**Side by side**: smallest " + "; smallest ".join(best_of) + ".")
    lines += _ranking_lines(ct, word)
    return ["## Key results", "", *(f"- {line}" for line in lines), ""]


def _ranking_lines(ct: dict[str, dict], word: dict[str, str]) -> list[str]:
    """The key results' tuning (when the runs' gains come from a closed loop) and ranking
    (:func:`scara.views.chatter.ranking`) lines."""
    from scara.views import chatter
    from scara.views.report_control import tuning_sentence

    out: list[str] = []
    if tuning_sentence(ct):
        out.append(f"**Tuning**: {tuning_sentence(ct)}")
    order = chatter.ranking(ct)
    flagged = [n for n in order if chatter.flags(ct[n])]
    out.append(
        "**Ranking** (by RMS position error; a run that chatters or rides its torque limit "
        "ranks after every run that does neither): "
        + ", ".join(
            f"{i + 1}. {word.get(n, md_text(n))}" + (" (flagged)" if n in flagged else "")
            for i, n in enumerate(order)
        )  # fmt: skip
        + "."
    )
    return out
