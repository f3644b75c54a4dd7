"""The study report: Markdown following the seed report's sections, rendered to HTML.

Every number and every conclusion sentence is computed from the summary of the run. The
report opens with its contents (a link to each section), the provenance and the key results
(the headline numbers of each section); its figures are numbered ("Figure 3.", the caption
once, under the image), every table column holding a quantity states its unit, and numbers
are written for people (:func:`quantity`: ``2.09 × 10⁵``, ``below 10⁻¹² m``).
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any
from urllib.parse import quote

from scara.core.io import write_text
from scara.core.numbers import ROUND_OFF, SUPERSCRIPT, number, quantity  # noqa: F401
from scara.views.controllers import view_of
from scara.views.text import html_page, md_code, md_text

#: Units of the gains the report prints by name, per controller, for the controller classes
#: that do not state them (a ``gain_units`` class attribute, read first).
GAIN_UNITS = {"robust": {"kp": "s^-2", "kd": "s^-1", "rho": "rad/s^2 or m/s^2", "p": "-"}}
_CSS = (
    "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
    "line-height:1.5;color:#222}h2{border-bottom:1px solid #ddd;padding-bottom:.2em;"
    "margin-top:2em}table{border-collapse:collapse;font-size:.88em;margin:1em 0}"
    "td,th{border:1px solid #ccc;padding:3px 7px;vertical-align:top}th{background:#f0f2f5}"
    "tr:nth-child(even) td{background:#fafafa}figure{margin:1.8em auto;text-align:center}"
    "figure img{max-width:min(100%,960px);height:auto}figcaption{max-width:900px;"
    "margin:.5em auto 0;font-size:.92em;color:#333}nav.toc{background:#f6f8fa;"
    "border:1px solid #ddd;border-radius:4px;padding:.4em 1.2em;margin:1em 0;columns:2}"
    "nav.toc ul{margin:.2em 0;padding-left:1.2em}nav.toc li{break-inside:avoid}"
    "nav.toc p{margin:.3em 0}blockquote{border-left:4px solid #d55e00;margin:1em 0;"
    "padding:.1em 1em;background:#fff6f0}code{font-size:.9em}"
    'td[style*="right"]{white-space:nowrap}'
)


def _table(header: list[str], rows: list[list[str]], numeric_from: int | None = None) -> str:
    """A Markdown table; the columns from ``numeric_from`` on are right-aligned."""
    n = len(header) if numeric_from is None else numeric_from
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * n + "--:|" * (len(header) - n)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def _list(values: list[float], units: list[str] | None = None) -> str:
    """``0.00823, 1.82 × 10⁻⁶`` or, with units, ``10.0 kg m^2, 1.97 kg``."""
    units = units or [""] * len(values)
    return ", ".join(quantity(v, u) for v, u in zip(values, units))


class _Figures:
    """The report's figures, numbered in the order they are placed: the image (alt text
    "Figure 3") and under it, once, its caption "Figure 3. ..."."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, name: str, caption: str) -> str:
        self.count += 1
        n, text = self.count, html.escape(" ".join(caption.split()), quote=False)
        text += "" if text.endswith((".", "?", "!")) else "."
        return (
            f'\n<figure id="figure-{n}">\n<img src="figures/{html.escape(quote(name))}" '
            f'alt="Figure {n}">\n<figcaption><b>Figure {n}.</b> {text}</figcaption>\n'
            "</figure>\n"
        )


def _contents(lines: list[str]) -> list[str]:
    """The linked contents: every ``##`` section, its ``###`` subsections nested, with the
    anchors Python-Markdown's ``toc`` extension gives the headings (in :func:`write_report`):
    the headings alone, rendered by it in document order, get the same ones."""
    import markdown

    heads = []
    for line in lines:
        level = len(line) - len(line.lstrip("#"))
        if 1 <= level <= 3 and line[level:].startswith(" "):
            heads.append((level, line[level:].strip()))
    toc = markdown.Markdown(extensions=["toc"])
    toc.convert("\n\n".join("#" * level + " " + text for level, text in heads))
    anchors, todo = [], list(toc.toc_tokens)
    while todo:
        token = todo.pop(0)
        anchors.append(token["id"])
        todo[:0] = token["children"]
    out = ['<nav class="toc" markdown="1">', "", "**Contents**", ""]
    for (level, text), anchor in zip(heads, anchors):
        if level > 1:
            out.append("    " * (level - 2) + f"- [{text}](#{anchor})")
    return out + ["", "</nav>", ""]


def _provenance(p: dict[str, Any]) -> list[str]:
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
    return ["## Provenance", "", _table(["what", "path or version", "SHA-256"], rows), ""]


def _outside(m: dict[str, Any], units: list[str]) -> str:
    """``0`` or ``joint 2: 4189 (by up to 0.205 rad)``: samples outside the joint limits."""
    counts = m.get("joint_limit_samples")
    if counts is None:
        return "not recorded"
    if not any(counts):
        return "0"
    worst = m["joint_limit_excursion"]
    parts = [
        f"joint {j + 1}: {c} (by up to {quantity(worst[j], units[j])})"
        for j, c in enumerate(counts)
        if c
    ]
    return "**" + "; ".join(parts) + "**"


def _joint_range_warnings(ck: dict[str, Any], cfg, units: list[str]) -> list[str]:
    """A loud paragraph for each CLIK result that leaves the joint range, naming the runs
    that track it as their joint reference."""
    out = []
    for name, m in ck.items():
        counts = m.get("joint_limit_samples") or []
        if not any(counts):
            continue
        n = sum(1 for r in cfg.runs if r.reference == name)
        total = round(m.get("n_samples", 0)) or None
        j = max(range(len(counts)), key=lambda i: counts[i])
        share = f" of {total}" if total else ""
        users = f" {n} controller run(s) of this study track it." if n else ""
        out += [
            f"> **Warning: the {md_text(name)} scheme leaves the joint range.** Joint {j + 1} "
            "is outside "
            f"its URDF limits on {counts[j]}{share} samples, by up to "
            f"{quantity(m['joint_limit_excursion'][j], units[j])}: the arm cannot follow this "
            f"joint reference, whatever its tracking error or manipulability says.{users}",
            "",
        ]
    return out


def _joint_range_conclusion(ck: dict[str, Any]) -> list[str]:
    """The pseudoinverse run whose null space keeps the joints in range, against the seed's."""
    jr, ps = ck.get("pseudoinverse_joint_range"), ck.get("pseudoinverse")
    if jr is None or ps is None:
        return []
    out_ps = sum(ps.get("joint_limit_samples") or [0])
    out_jr = sum(jr.get("joint_limit_samples") or [0])
    g = jr.get("gains", {})
    return [
        f"With the joint-range objective in its null space instead (Siciliano eq. 3.58, "
        f"k_range = {g.get('k_range', 0):g}, k0 = {g.get('k0', 0):g}), the same scheme tracks "
        f"y, z, phi to {quantity(jr['max_position_error_m'], 'm')} with {out_jr} samples "
        f"outside the joint limits (against {out_ps}) and a mean manipulability of its task of "
        f"{quantity(jr['mean_manipulability_reduced'], 'm')}"
        + (": a joint reference the arm can follow." if out_jr == 0 else "."),
        "",
    ]


def _joint_units(model) -> tuple[list[str], list[str], list[str], list[str]]:
    """Per joint, from its kind (R or P): position, effort, viscous friction and reflected
    inertia units (``rad, N m, N m s/rad, kg m^2`` or ``m, N, N s/m, kg``)."""
    kinds = [str(c) for c in model.joint_kind_array()]
    pick = lambda r, p: [r if c == "R" else p for c in kinds]  # noqa: E731
    return pick("rad", "m"), pick("N m", "N"), pick("N m s/rad", "N s/m"), pick("kg m^2", "kg")


def build_markdown(
    s: dict[str, Any], cfg, captions: dict[str, list[tuple[str, str]]] | None = None
) -> str:
    """The report's Markdown from the study's summary ``s`` and its configuration ``cfg``;
    ``captions``: each controller's figures, [(file name, caption)]."""
    from scara.model.robot import load_robot
    from scara.motion.trajectory import load as load_path
    from scara.views import deviations

    k, tr, ck, dyn, ct = s["kinematics"], s["trajectory"], s["clik"], s["dynamics"], s["control"]
    model = load_robot(cfg.urdf)
    pos, eff, fv, arm = _joint_units(model)
    fig = _Figures()
    out = _provenance(s["provenance"]) + _key_results(s, cfg)
    out += [
        "## 1. Introduction",
        f"A 4-DOF SCARA (joints R R P R) read from its URDF: a1 = {k['a1']:g} m, a2 = {k['a2']:g} m, "
        f"d0 = {k['d0']:g} m. Control period {s['study']['dt'] * 1e3:g} ms; the plant carries a "
        f"{s['study']['payload_kg']:g} kg payload that the controllers' model does not know.",
        "",
        "## 2. Kinematics",
        *(
            [
                "DH table, derived from the loaded model:",
                "",
                _table(
                    ["link", "a [m]", "alpha [rad]", "d [m]", "theta [rad]"],
                    [
                        [md_text(r[c]) for c in ("link", "a", "alpha", "d", "theta")]
                        for r in k["dh_table"]
                    ],
                ),
            ]
            if k.get("dh_table")
            else [f"No DH table: {md_text(k.get('dh_table_unavailable', 'not derived'))}."]
        ),
        "",
        "Singularities at th2 = 0 and pi, where det J_A = a1 a2 sin th2 vanishes.",
        "",
        "## 3. Manipulability ellipsoids",
        "",
        _table(
            [
                "th2 [deg]",
                "w [m^2]",
                "velocity semi-axes [m/s per rad/s]",
                "force semi-axes [N per N m]",
            ],
            [
                [
                    f"{r['th2_deg']:g}",
                    quantity(r["manipulability"]),
                    _list(r["velocity_semi_axes"]),
                    _list(r["force_semi_axes"]),
                ]
                for r in k["ellipsoids"]
            ],
            numeric_from=0,
        ),
        "",
    ]
    ell = k["ellipsoids"]
    ratio = [max(r["velocity_semi_axes"]) / min(r["velocity_semi_axes"]) for r in ell]
    out += [
        f"**Conclusion.** From th2 = {ell[0]['th2_deg']:g} deg to {ell[-1]['th2_deg']:g} deg the "
        f"manipulability falls from {quantity(ell[0]['manipulability'])} to "
        f"{quantity(ell[-1]['manipulability'], 'm^2')} and the velocity ellipse's axis ratio grows "
        f"from {quantity(ratio[0])} to {quantity(ratio[-1])}: it collapses towards a line as the "
        "links align, while the force ellipse stretches along the same direction (reciprocal "
        "semi-axes).",
        "",
    ]
    out += [
        fig(f"ellipsoids_th2_{r['th2_deg']:g}deg.png", f"Ellipses at th2 = {r['th2_deg']:g} deg")
        for r in ell
    ]
    out += [fig("manipulability_vs_th2.png", "Manipulability against th2")]
    speed, rate, sin2 = (quantity(tr[key]) for key in ("max_speed_m_s", "max_phi_rate_rad_s",
                                                       "min_abs_sin_th2"))  # fmt: skip
    out += [
        "## 4. Trajectory planning",
        "",
        _table(
            [
                "waypoints",
                "segments",
                "blended waypoints",
                "duration [s]",
                "peak speed [m/s]",
                "peak phi rate [rad/s]",
                "min abs(sin th2) [-]",
            ],
            [
                [
                    str(tr["waypoints"]),
                    str(tr["segments"]),
                    str(tr["blended_waypoints"]),
                    f"{tr['duration_s']:g}",
                    speed,
                    rate,
                    sin2,
                ]
            ],
            numeric_from=3,
        ),
        "",
        f"{tr['waypoints']} waypoints, {tr['segments']} segments, via-point blends at waypoints "
        f"{tr['blended_waypoints']}, {tr['duration_s']:g} s in all. Peak speed {speed} m/s, peak "
        f"phi rate {rate} rad/s. **Conclusion.** Every sample is reachable within the joint "
        f"limits; the path stays at |sin th2| >= {sin2} from the singularity.",
        "",
        fig("trajectory_3d.png", "The path with its numbered waypoints"),
        fig("trajectory_time.png", "Position, velocity and acceleration in operational space"),
        "## 5. Inverse kinematics (CLIK)",
        "",
        _table(
            [
                "scheme",
                "gains",
                "max pos. error [m]",
                "RMS pos. error [m]",
                "max phi error [rad]",
                "mean w (y, z, phi rows) [m]",
                "samples outside the joint limits",
            ],
            [
                [
                    md_text(n),
                    ", ".join(f"{md_text(a)} = {b:g}" for a, b in m["gains"].items()),
                    quantity(m["max_position_error_m"]),
                    quantity(m["rms_position_error_m"]),
                    quantity(m["max_orientation_error_rad"]),
                    quantity(m["mean_manipulability_reduced"]),
                    _outside(m, pos),
                ]
                for n, m in ck.items()
            ],
            numeric_from=2,
        ),
        "",
    ]
    out += _joint_range_warnings(ck, cfg, pos)
    inv, tp, ps = ck["inverse"], ck["transpose"], ck["pseudoinverse"]
    err = {n: quantity(m["max_position_error_m"], "m") for n, m in ck.items()}
    lag = tp["max_position_error_m"] / inv["max_position_error_m"]
    out += [
        f"**Conclusion.** The inverse and second-order schemes track to {err['inverse']} and "
        f"{err['second_order']}. The transpose scheme, without feedforward, lags by up to "
        f"{err['transpose']} ({quantity(lag)} times the inverse scheme's error). The "
        f"pseudoinverse scheme tracks y, z, phi to {err['pseudoinverse']} while the relaxed x "
        f"drifts by {quantity(ps.get('max_relaxed_x_deviation_m', 0.0), 'm')}, and raises the "
        f"mean manipulability of its task from {quantity(inv['mean_manipulability_reduced'])} "
        f"to {quantity(ps['mean_manipulability_reduced'], 'm')}"
        + (
            ", but only by leaving the joint range (see the warning above): as a joint "
            "reference it is unusable."
            if any(ps.get("joint_limit_samples") or [])
            else "."
        ),
        "",
        *_joint_range_conclusion(ck),
        fig("clik_errors.png", "CLIK position and orientation errors"),
        fig("clik_manipulability.png", "Manipulability: inverse against the pseudoinverse runs"),
        "## 6. Motion control",
        "### 6.1 Dynamic model",
        f"B(q) from CRBA with the reflected rotor inertias k_r^2 I_m = "
        f"{_list(dyn['armature'], arm)} (joints 1 to {len(arm)}) on its diagonal, C(q, dq) from "
        f"Christoffel symbols, viscous friction F_v = {_list(dyn['viscous_friction'], fv)}, "
        f"g(q) acting on the quill only: {quantity(dyn['g_at_start_model'][2], 'N')} for the "
        f"model, {quantity(dyn['g_at_start_plant'][2], 'N')} for the plant with its payload. Of "
        f"the {dyn['n_parameters']} parameters, {dyn['n_base_parameters']} are identifiable.",
        "",
        "### Control results",
        "",
        *_control_tables(ct, pos, eff),
    ]
    out += _control_sections(s, cfg, captions or {}, fig)
    out += deviations.section(model, load_path(cfg.path_file), s)
    title = [f"# Analysis and control of a SCARA robot: {md_text(s['study']['name'])} study", ""]
    return "\n".join(title + _contents(title + out) + out) + "\n"


def _control_tables(ct: dict[str, dict], pos: list[str], eff: list[str]) -> list[str]:
    """The runs' tracking errors (operational space, then per joint) and their efforts (peak
    torque, chatter index per joint); the effort limits under the table when the runs share
    them, else beside each peak."""
    j = range(1, len(pos) + 1)
    limits = {tuple(m["effort_limit"]) for m in ct.values()}
    shared = len(limits) == 1
    peak = lambda m: [  # noqa: E731
        quantity(p) if shared else f"{quantity(p)} ({lim:g})"
        for p, lim in zip(m["peak_torque"], m["effort_limit"])
    ]
    errors = _table(
        ["run", "max pos. error [m]", "RMS pos. error [m]", "max phi error [rad]"]
        + [f"max error, joint {i} [{u}]" for i, u in zip(j, pos)],
        [
            [md_text(n), quantity(m["max_position_error_m"]), quantity(m["rms_position_error_m"]),
             quantity(m["max_orientation_error_rad"]),
             *(quantity(e) for e in m.get("max_joint_error", []))]
            for n, m in ct.items()
        ],
        numeric_from=1,
    )  # fmt: skip
    efforts = _table(
        ["run"]
        + [f"peak torque, joint {i} [{u}]" for i, u in zip(j, eff)]
        + [f"chatter index, joint {i} [{u}]" for i, u in zip(j, eff)],
        [[md_text(n), *peak(m), *(quantity(c) for c in m["chatter_index"])] for n, m in ct.items()],
        numeric_from=1,
    )
    limit = (
        "Effort limits: " + ", ".join(f"{v:g} {u}" for v, u in zip(next(iter(limits)), eff)) + "."
        if shared
        else "In brackets: the run's effort limit."
    )
    return [
        "Tracking errors:", "", errors, "", "Efforts:", "", efforts, "",
        f"{limit} Chatter index: the mean absolute second difference of the joint's torque "
        "from one step to the next.",
        "",
    ]  # fmt: skip


def _key_results(s: dict[str, Any], cfg) -> list[str]:
    """The section "Key results": a line per section with its headline numbers, formatted as
    the section formats them (:func:`quantity`), every one from the summary ``s``."""
    from scara.views import comparison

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
        lines.append(f"**{md_text(title)}**: {text}.")
    table = s.get("comparison", {}).get("runs") or comparison.rows(ct)
    top = s.get("comparison", {}).get("best") or comparison.best(table)
    best_of = [
        f"{header} {q(table[top[key][0]][key], unit)} "
        f"({', '.join(word.get(n, md_text(n)) for n in top[key])})"
        for key, header, unit, _, _ in comparison.COLUMNS[:3]
        if top.get(key)
    ]
    lines.append("**Side by side**: smallest " + "; smallest ".join(best_of) + ".")
    return ["## Key results", "", *(f"- {line}" for line in lines), ""]


def _sweep_table(cls, controller: str, name: str, key: str, gains: dict, sweep: dict) -> list:
    """The table of a run's sweep of ``key``, the other gains fixed (named above it)."""
    units = getattr(cls, "gain_units", None) or GAIN_UNITS.get(controller, {})
    unit = lambda g: f" {units[g]}" if units.get(g, "-") != "-" else ""  # noqa: E731
    fixed = [g for g in gains if g != key and isinstance(gains[g], float)]
    head = md_text(f"{key} [{units[key]}]" if key in units else key)
    text = ", ".join(f"{md_text(g)} = {gains[g]:g}{md_text(unit(g))}" for g in fixed)
    return [
        f"Run {md_text(name)} again for each {md_text(key)}" + (f", with {text}:" if text else ":"),
        "",
        _table(
            [head, "max pos. error [m]", "RMS pos. error [m]"],
            [
                [
                    f"{m[key]:g}",
                    quantity(m["max_position_error_m"]),
                    quantity(m["rms_position_error_m"]),
                ]
                for m in sweep.values()
            ],
            numeric_from=0,
        ),
        "",
    ]


def _control_sections(
    s: dict[str, Any], cfg, captions: dict[str, list[tuple[str, str]]], fig: _Figures
) -> list[str]:
    """One section per controller, in the order of the study file: its class's paragraph
    (:meth:`scara.control.Controller.report`), the table of each sweep, its figures; then the
    controllers side by side and the replays."""
    ct = s["control"]
    specs = {r.name: r for r in cfg.runs}
    out: list[str] = []
    for i, (controller, names) in enumerate(cfg.groups().items()):
        cls = specs[names[0]].controller_class()
        out += [f"### 6.{i + 2} {md_text(cls.title)}", ""]
        out += view_of(cls).report({n: ct[n] for n in names}, s)
        for n in names:
            spec = specs[n]
            sweep = s.get(spec.sweep_id) if spec.sweep else None
            if sweep:
                out += _sweep_table(cls, controller, n, spec.sweep[0], spec.gains, sweep)
        out += [fig(file, caption) for file, caption in captions.get(controller, [])]
    out += [
        "## 7. The controllers side by side",
        "",
        "Every run of the study on the same plant, the best value of each column in bold "
        "(the smallest, and any value that reads the same; the boundary-layer fraction "
        "describes the robust law and is not ranked):",
        "",
        _comparison_table(ct),
        "",
        fig("comparison_errors.png", "Position error of every controller"),
        fig("comparison_bars.png", "The comparison table's columns as bars"),
        "## Replays",
        "",
        "Standalone Meshcat replays (open in a browser): "
        + ", ".join(f"[{md_text(n)}]({quote(f'replay/{n}.html')})" for n in ct),
        "",
    ]
    return out


def _comparison_table(ct: dict[str, dict]) -> str:
    """The table of :mod:`scara.comparison` (its columns, rows and best values), the numbers
    for people; in bold the best value of each ranked column and every value that reads the
    same (a tie at the precision shown)."""
    from scara.views import comparison

    table = comparison.rows(ct)
    top = comparison.best(table)
    keys = [c for c in comparison.COLUMNS if any(r[c[0]] is not None for r in table.values())]
    shown = {key: quantity(table[names[0]][key]) for key, names in top.items()}

    def cell(v: float | None, key: str) -> str:
        text = "" if v is None else quantity(v)
        return f"**{text}**" if v is not None and shown.get(key) == text else text

    return _table(
        ["run", *(f"{h} [{u}]" for _, h, u, _, _ in keys)],
        [[md_text(n), *(cell(r[key], key) for key, *_ in keys)] for n, r in table.items()],
        numeric_from=1,
    )


def write_report(
    summary: dict[str, Any],
    out: Path,
    cfg,
    captions: dict[str, list[tuple[str, str]]] | None = None,
) -> None:
    """Write ``report.md`` and its rendering ``report.html`` under ``out``; ``captions``:
    each controller's figures, [(file name, caption)]."""
    import markdown

    md = build_markdown(summary, cfg, captions)
    write_text(out / "report.md", md)
    body = markdown.markdown(md, extensions=["tables", "toc", "md_in_html"])
    body = body.replace(" × ", "\u00a0×\u00a0")  # 2.09 × 10⁵ never breaks across lines
    title = f"SCARA study: {summary['study']['name']}"
    write_text(out / "report.html", html_page(title, body, _CSS))
