"""The study report: Markdown following the seed report's sections, rendered to HTML.

Every number and every conclusion sentence is computed from the summary of the run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from scara.io import write_text


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _e(v: float) -> str:
    return f"{v:.3g}"


def _fig(name: str, caption: str) -> str:
    return f"![{caption}](figures/{name})\n\n*{caption}*\n"


def _provenance(p: dict[str, Any]) -> list[str]:
    """The section "Provenance": files with their SHA-256, versions, commit, date."""
    git = p.get("git")
    if git is None:
        commit = f"not recorded: {p.get('git_null_reason', 'unknown')}"
    else:
        commit = f"`{git['commit']}`" + (" with uncommitted changes" if git["dirty"] else "")
    files = [("URDF", "urdf"), ("study file", "study_file"), ("trajectory file", "trajectory_file")]
    rows = [["scara", p["scara"], ""]]
    rows += [[label, f"`{p[key]['path']}`", f"`{p[key]['sha256']}`"] for label, key in files]
    rows += [
        [name, p[key], ""]
        for name, key in (
            ("Python", "python"),
            ("Pinocchio", "pinocchio"),
            ("NumPy", "numpy"),
            ("SciPy", "scipy"),
            ("Numba", "numba"),
        )
    ]
    rows += [["git commit", commit, ""], ["date (UTC)", p["date_utc"], ""]]
    return ["## Provenance", "", _table(["what", "path or version", "SHA-256"], rows), ""]


def _outside(m: dict[str, Any]) -> str:
    """``0`` or ``4189 (joint 2, up to 0.205)``: samples outside the joint limits."""
    counts = m.get("joint_limit_samples")
    if counts is None:
        return "not recorded"
    if not any(counts):
        return "0"
    worst = m["joint_limit_excursion"]
    parts = [f"joint {j + 1}: {c} (by up to {worst[j]:.3g})" for j, c in enumerate(counts) if c]
    return "**" + "; ".join(parts) + "**"


def _joint_range_warnings(ck: dict[str, Any], k: dict[str, Any], cfg) -> list[str]:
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
            f"> **Warning: the {name} scheme leaves the joint range.** Joint {j + 1} is outside "
            f"its URDF limits on {counts[j]}{share} samples, by up to "
            f"{m['joint_limit_excursion'][j]:.3g} (rad or m): the arm cannot follow this joint "
            f"reference, whatever its tracking error or manipulability says.{users}",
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
        f"y, z, phi to {_e(jr['max_position_error_m'])} m with {out_jr} samples outside the "
        f"joint limits (against {out_ps}) and a mean manipulability of its task of "
        f"{jr['mean_manipulability_reduced']:.3f}"
        + (": a joint reference the arm can follow." if out_jr == 0 else "."),
        "",
    ]


def build_markdown(
    s: dict[str, Any], cfg, captions: dict[str, list[tuple[str, str]]] | None = None
) -> str:
    k, tr, ck, dyn, ct = s["kinematics"], s["trajectory"], s["clik"], s["dynamics"], s["control"]
    out = [f"# Analysis and control of a SCARA robot: {s['study']['name']} study", ""]
    out += _provenance(s["provenance"])
    out += [
        "## 1. Introduction",
        f"A 4-DOF SCARA (joints R R P R) read from its URDF: a1 = {k['a1']:g} m, a2 = {k['a2']:g} m, "
        f"d0 = {k['d0']:g} m. Control period {s['study']['dt'] * 1e3:g} ms; the plant carries a "
        f"{s['study']['payload_kg']:g} kg payload that the controllers' model does not know.",
        "",
        "## 2. Kinematics",
        "DH table, derived from the loaded model:",
        "",
        _table(
            ["link", "a [m]", "alpha", "d [m]", "theta"],
            [[r["link"], r["a"], r["alpha"], r["d"], r["theta"]] for r in k["dh_table"]],
        ),
        "",
        "Singularities at th2 = 0 and pi, where det J_A = a1 a2 sin th2 vanishes.",
        "",
        "## 3. Manipulability ellipsoids",
        "",
        _table(
            ["th2 [deg]", "w [m^2]", "velocity semi-axes", "force semi-axes"],
            [
                [
                    f"{r['th2_deg']:g}",
                    f"{r['manipulability']:.4f}",
                    ", ".join(_e(a) for a in r["velocity_semi_axes"]),
                    ", ".join(_e(a) for a in r["force_semi_axes"]),
                ]
                for r in k["ellipsoids"]
            ],
        ),
        "",
    ]
    ell = k["ellipsoids"]
    ratio = [max(r["velocity_semi_axes"]) / min(r["velocity_semi_axes"]) for r in ell]
    out += [
        f"**Conclusion.** From th2 = {ell[0]['th2_deg']:g} deg to {ell[-1]['th2_deg']:g} deg the manipulability "
        f"falls from {ell[0]['manipulability']:.3f} to {ell[-1]['manipulability']:.3f} m^2 and the velocity "
        f"ellipse's axis ratio grows from {ratio[0]:.3g} to {ratio[-1]:.3g}: it collapses towards a line as "
        "the links align, while the force ellipse stretches along the same direction (reciprocal semi-axes).",
        "",
    ]
    out += [
        _fig(f"ellipsoids_th2_{r['th2_deg']:g}deg.png", f"Ellipses at th2 = {r['th2_deg']:g} deg")
        for r in ell
    ]
    out += [_fig("manipulability_vs_th2.png", "Manipulability against th2")]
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
                "min abs(sin th2)",
            ],
            [
                [
                    str(tr["waypoints"]),
                    str(tr["segments"]),
                    str(tr["blended_waypoints"]),
                    f"{tr['duration_s']:g}",
                    f"{tr['max_speed_m_s']:.3g}",
                    f"{tr['max_phi_rate_rad_s']:.3g}",
                    f"{tr['min_abs_sin_th2']:.3f}",
                ]
            ],
        ),
        "",
        f"{tr['waypoints']} waypoints, {tr['segments']} segments, via-point blends at waypoints "
        f"{tr['blended_waypoints']}, {tr['duration_s']:g} s in all. Peak speed {tr['max_speed_m_s']:.3g} m/s, "
        f"peak phi rate {tr['max_phi_rate_rad_s']:.3g} rad/s. **Conclusion.** Every sample is reachable within "
        f"the joint limits; the path stays at |sin th2| >= {tr['min_abs_sin_th2']:.3f} from the singularity.",
        "",
        _fig("trajectory_3d.png", "The path with its numbered waypoints"),
        _fig("trajectory_time.png", "Position, velocity and acceleration in operational space"),
        "## 5. Inverse kinematics (CLIK)",
        "",
        _table(
            [
                "scheme",
                "gains",
                "max pos. error [m]",
                "RMS pos. error [m]",
                "max phi error [rad]",
                "mean w (y, z, phi rows)",
                "samples outside the joint limits",
            ],
            [
                [
                    n,
                    ", ".join(f"{a}={b}" for a, b in m["gains"].items()),
                    _e(m["max_position_error_m"]),
                    _e(m["rms_position_error_m"]),
                    _e(m["max_orientation_error_rad"]),
                    f"{m['mean_manipulability_reduced']:.4f}",
                    _outside(m),
                ]
                for n, m in ck.items()
            ],
        ),
        "",
    ]
    out += _joint_range_warnings(ck, k, cfg)
    inv, tp, ps, so = ck["inverse"], ck["transpose"], ck["pseudoinverse"], ck["second_order"]
    out += [
        f"**Conclusion.** The inverse and second-order schemes track to {_e(inv['max_position_error_m'])} m and "
        f"{_e(so['max_position_error_m'])} m. The transpose scheme, without feedforward, lags by up to "
        f"{_e(tp['max_position_error_m'])} m ({tp['max_position_error_m'] / inv['max_position_error_m']:.3g} times the "
        "inverse scheme's error). The pseudoinverse scheme tracks y, z, phi to "
        f"{_e(ps['max_position_error_m'])} m while the relaxed x drifts by {_e(ps.get('max_relaxed_x_deviation_m', 0.0))} m, "
        f"and raises the mean manipulability of its task from {inv['mean_manipulability_reduced']:.3f} to "
        f"{ps['mean_manipulability_reduced']:.3f}"
        + (
            ", but only by leaving the joint range (see the warning above): as a joint "
            "reference it is unusable."
            if any(ps.get("joint_limit_samples") or [])
            else "."
        ),
        "",
        *_joint_range_conclusion(ck),
        _fig("clik_errors.png", "CLIK position and orientation errors"),
        _fig("clik_manipulability.png", "Manipulability: inverse against the pseudoinverse runs"),
        "## 6. Motion control",
        "### 6.1 Dynamic model",
        f"B(q) from CRBA with the reflected rotor inertias k_r^2 I_m = {[round(a, 3) for a in dyn['armature']]} on its "
        f"diagonal, C(q, dq) from Christoffel symbols, F_v = {[round(a, 3) for a in dyn['viscous_friction']]}, g(q) "
        f"acting on the quill only: {dyn['g_at_start_model'][2]:.2f} N for the model, {dyn['g_at_start_plant'][2]:.2f} N "
        f"for the plant with its payload. Of the {dyn['n_parameters']} parameters, {dyn['n_base_parameters']} are "
        "identifiable.",
        "",
        "### Control results",
        "",
        _table(
            [
                "run",
                "max pos. error [m]",
                "RMS pos. error [m]",
                "max phi error [rad]",
                "max joint error [rad, rad, m, rad]",
                "peak torque (limit)",
                "chatter index",
            ],
            [
                [
                    n,
                    _e(m["max_position_error_m"]),
                    _e(m["rms_position_error_m"]),
                    _e(m["max_orientation_error_rad"]),
                    ", ".join(f"{v:.2g}" for v in m.get("max_joint_error", [])),
                    ", ".join(
                        f"{p:.3g} ({lim:g})" for p, lim in zip(m["peak_torque"], m["effort_limit"])
                    ),
                    ", ".join(f"{c:.2g}" for c in m["chatter_index"]),
                ]
                for n, m in ct.items()
            ],
        ),
        "",
    ]
    out += _control_sections(s, cfg, captions or {})
    from scara import deviations
    from scara.robot import load_robot
    from scara.trajectory import load as load_path

    out += deviations.section(load_robot(cfg.urdf), load_path(cfg.path_file), s)
    return "\n".join(out) + "\n"


def _control_sections(
    s: dict[str, Any], cfg, captions: dict[str, list[tuple[str, str]]]
) -> list[str]:
    """One section per controller, in the order of the study file: its class's paragraph
    (:meth:`scara.control.Controller.report`), the table of each sweep, its figures."""
    from scara.study import groups

    ct = s["control"]
    specs = {r.name: r for r in cfg.runs}
    out: list[str] = []
    for i, (controller, names) in enumerate(groups(cfg).items()):
        cls = specs[names[0]].controller_class()
        out += [f"### 6.{i + 2} {cls.title}", ""]
        out += cls.report({n: ct[n] for n in names}, s)
        for n in names:
            spec = specs[n]
            sweep = s.get(f"{spec.controller}_{spec.sweep[0]}_sweep") if spec.sweep else None
            if not sweep:
                continue
            key = spec.sweep[0]
            fixed = [k for k in spec.gains if k != key and isinstance(spec.gains[k], float)]
            out += [
                f"Run {n} again for each {key} (the other gains fixed):",
                "",
                _table(
                    [key, *fixed, "max pos. error [m]", "RMS pos. error [m]"],
                    [
                        [
                            f"{m[key]:g}",
                            *(f"{m[k]:g}" for k in fixed),
                            _e(m["max_position_error_m"]),
                            _e(m["rms_position_error_m"]),
                        ]
                        for m in sweep.values()
                    ],  # fmt: skip
                ),
                "",
            ]
        out += [_fig(file, caption) for file, caption in captions.get(controller, [])]
    from scara import comparison

    out += [
        "## 7. The controllers side by side",
        "",
        "Every run of the study on the same plant, the best value of each column in bold "
        "(smallest; the boundary-layer fraction describes the robust law and is not ranked):",
        "",
        *comparison.markdown(ct),
        "",
        _fig("comparison_errors.png", "Position error of every controller"),
        _fig("comparison_bars.png", "The comparison table's columns as bars"),
    ]
    out += [
        "## Replays",
        "",
        "Standalone Meshcat replays (open in a browser): "
        + ", ".join(f"[{n}](replay/{n}.html)" for n in ct),
        "",
    ]
    return out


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
    body = markdown.markdown(md, extensions=["tables"])
    html = (
        "<!doctype html><html><head><meta charset='utf-8'><title>SCARA study</title><style>"
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.45}"
        "table{border-collapse:collapse;font-size:0.9em}td,th{border:1px solid #ccc;padding:3px 7px}"
        "img{max-width:100%}</style></head><body>" + body + "</body></html>"
    )
    write_text(out / "report.html", html)
