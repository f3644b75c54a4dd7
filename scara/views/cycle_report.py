"""The report of ``scara cycle``: :func:`write_report` writes ``report.md`` and its rendering
``report.html`` (atomically), every number from the cycle's summary, with the figures of
:mod:`scara.views.cycle_figures` (:func:`write_figures`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any
from urllib.parse import quote

from scara.core.io import write_text
from scara.core.numbers import number
from scara.views.campaign_report import _table
from scara.views.cycle_figures import FIGURES, sizing_file, write_figures  # noqa: F401
from scara.views.identification.result_sections import _provenance_section
from scara.views.text import _CSS, html_page, md_text

CAPTIONS = {
    "path": "The cycle in the vertical plane of the move, go and back, coloured by the tool's "
    "speed, and the speed over the cycle.",
    "phase": "Phase plane: the path speed s' against the path position s, with the velocity "
    "limit curve, the torque limit curve (the largest s' at which some s'' keeps every torque "
    "within its limit) and the time-optimal profile, which touches one or the other.",
    "torques": "Each joint's torque over the cycle (RNEA with friction along the timing) "
    "against its effort limit (dashed).",
    "controllers": "Each controller's worst position error against the cycle's slowdown, "
    "dotted at 0.1 mm and 1 mm.",
}


def _ms(v: float | None) -> str:
    return "n/a" if v is None else f"{number(v * 1e3)} ms"


def _seconds(v: float | None) -> str:
    return "n/a" if v is None else f"{number(v)} s"


def _pct(v: float) -> str:
    return f"{number(100.0 * v)} %"


def key_results(s: dict[str, Any]) -> list[str]:
    out = ["## Key results", "", f"- **Cycle time: {number(s['cycle_time_s'])} s** with "
           f"{number(s['payload_kg'])} kg."]  # fmt: skip
    limits: dict[str, float] = {}
    for seg in s["segments"]:
        if seg["limit"]:
            key = f"{seg['joint']} {seg['limit']}"
            limits[key] = limits.get(key, 0.0) + seg["duration_s"] * seg["active_fraction"]
    if limits:
        ranked = sorted(limits.items(), key=lambda kv: -kv[1])
        parts = [f"{md_text(k)} {number(v / s['cycle_time_s'] * 100)} %" for k, v in ranked]
        out.append(
            "- **What limits it** (share of the cycle at the limit): " + ", ".join(parts) + "."
        )
    sweep = s.get("gear_sweep")
    if sweep and sweep.get("first_to_change"):
        f = sweep["first_to_change"]
        if f["gain_s"] > 0:
            out.append(f"- **Change first: {md_text(f['joint'])}'s gear reduction**, to "
                       f"{number(f['factor'])} times the URDF's: the cycle drops to "
                       f"{number(f['cycle_time_s'])} s ({_ms(f['gain_s'])} faster).")  # fmt: skip
        else:
            out.append("- **Drive sizing**: no reduction in the sweep makes the cycle faster.")
    ctl = s.get("controllers")
    if ctl:
        for thr, label in (("0.0001", "0.1 mm"), ("0.001", "1 mm")):
            first = ctl["first_to"].get(thr)
            if first is None:
                slowest = number(max(ctl["slowdowns"]))
                out.append(f"- **{label}**: no controller keeps its worst position error within "
                           f"{label}, even at {slowest} times the optimal cycle time.")  # fmt: skip
            else:
                out.append(f"- **{label}** first reached by {md_text(first['run'])} at "
                           f"{number(first['slowdown'])} times the optimal cycle time (worst "
                           f"error {number(first['max_position_error_m'] * 1e3)} mm).")  # fmt: skip
    return out + [""]


def _segments(s: dict[str, Any]) -> list[str]:
    rows = [[md_text(r["segment"]), _ms(r["duration_s"]),
             md_text(f"{r['joint']} {r['limit']}") if r["limit"] else "none",
             _pct(r["active_fraction"])] for r in s["segments"]]  # fmt: skip
    return ["## Segments", "", "The constraint at its limit (>= 99 %) for the longest time on "
            "each segment:", "", _table(["segment", "time", "limit", "share at the limit"], rows,
                                        numeric_from=3), ""]  # fmt: skip


def _joints(s: dict[str, Any]) -> list[str]:
    rows = [[md_text(r["joint"]), _pct(r["peak_torque_fraction"]), number(r["rms_torque"]),
             _pct(r["rms_torque_fraction"]), _pct(r["peak_speed_fraction"])]
            for r in s["joints"]]  # fmt: skip
    head = ["joint", "peak torque / limit", "RMS torque [N m or N]", "RMS / limit",
            "peak speed / limit"]  # fmt: skip
    return ["## Joints", "", "Recomputed along the timing with RNEA and friction at 1 kHz; the "
            "RMS torque over the cycle is the motor's thermal load.", "",
            _table(head, rows, numeric_from=1), ""]  # fmt: skip


def _sizing(s: dict[str, Any]) -> list[str]:
    sweep = s.get("gear_sweep")
    if not sweep:
        return []
    rows = []
    for r in sweep["joints"]:
        times = [t for t in r["cycle_time_s"] if t is not None]
        rows.append([md_text(r["joint"]), number(r["gear_ratio"]), number(r["inertia_ratio"]),
                     f"{number(min(times))}-{number(max(times))} s" if times else "n/a",
                     "n/a" if r["best_factor"] is None else f"{number(r['best_factor'])} x",
                     _seconds(r["best_cycle_time_s"])])  # fmt: skip
    n = len(sweep["joints"][0]["factors"]) if sweep["joints"] else 0
    return ["## Drive sizing", "", f"Each joint's gear reduction from 0.5 to 2 times the URDF's "
            f"({n} points), its motor held: the effort limit grows with the reduction, the "
            "velocity limit falls, the reflected rotor inertia grows with its square. Inertia "
            "ratio: the load inertia seen at the motor over the rotor inertia, its largest "
            "value over the cycle.", "",
            _table(["joint", "k_r", "inertia ratio", "cycle time over the sweep",
                    "best reduction", "best cycle time"], rows, numeric_from=1), ""]  # fmt: skip


def _controllers(s: dict[str, Any]) -> list[str]:
    ctl = s.get("controllers")
    if not ctl:
        return []
    head = ["run"] + [f"{number(f)} x: worst error, saturated" for f in ctl["slowdowns"]]
    rows = [[md_text(name)] + [f"{number(r['max_position_error_m'] * 1e3)} mm, "
                               f"{_ms(r['saturated_time_s'])}" for r in per]
            for name, per in ctl["runs"].items()]  # fmt: skip
    return ["## Controllers on the cycle", "", "Every run of the study file (by default the "
            "demanding scenario's: every registered controller with its gains, saturation at the "
            "effort limits, hard stops, encoders with noise, a filtered velocity, one period of "
            "delay) on the arm with the payload, which the controllers' model knows too; at the "
            "optimal timing and slowed. Joint-space controllers track the timing's exact joint "
            "path, operational-space ones its trajectory. Worst position error of the tool, and "
            "the time any joint's torque was saturated.", "",
            _table(head, rows, numeric_from=1), ""]  # fmt: skip


def build_markdown(result: Any, folder: Path) -> str:
    s = result.summary
    arm = Path(s["urdf"]).name
    cyc = s.get("cycle")
    out = [f"# Cycle time and drive sizing: {md_text(arm)}", ""]
    if cyc:
        where = "the default place" if cyc["at_default"] else "the place asked for"
        out += [f"The standard cycle: {number(cyc['stroke_m'] * 1e3)} mm up, "
                f"{number(cyc['travel_m'] * 1e3)} mm across, {number(cyc['stroke_m'] * 1e3)} mm "
                f"down and back, corners rounded with {number(cyc['corner_radius_m'] * 1e3)} mm, "
                f"centred at ({number(cyc['at_m'][0])}, {number(cyc['at_m'][1])}) m, pick and "
                f"place at z = {number(cyc['z_m'])} m ({where}). The timing is time-optimal "
                "(TOPP-RA) within the URDF's effort and velocity limits, the torque from the full "
                "model (link and rotor inertia, payload, gravity, viscous and Coulomb friction; "
                "viscous friction bounded by a tangent and a chord of the square root, so the "
                "bound is sound).", ""]  # fmt: skip
    out += key_results(s) + _segments(s) + _joints(s) + _sizing(s) + _controllers(s)
    listed = s.get("figures") or []
    if listed:
        out += ["## Figures", ""]
        k = 0
        named = [(file, CAPTIONS[key]) for key, file in FIGURES.items()]
        for j, row in enumerate((s.get("gear_sweep") or {}).get("joints", [])):
            named.append((sizing_file(j), f"Cycle time against {md_text(row['joint'])}'s gear "
                          "reduction, its motor held (peak torque, top speed, rotor inertia); "
                          "the star marks the shortest."))  # fmt: skip
        for file, caption in named:
            if file in listed and (Path(folder) / file).is_file():
                k += 1
                out += [f"![Figure {k}]({quote(file)})", "", f"**Figure {k}.** {caption}", ""]
    timing = s.get("timing") or {}
    words = {
        "solve_s": "loading and the timing",
        "sizing_s": "gear sweeps",
        "controllers_s": "controllers",
    }
    rows = [[words.get(k, md_text(k)), f"{number(v)} s"] for k, v in timing.items()]
    if rows:
        out += ["## Computing time", "", _table(["stage", "time"], rows, numeric_from=1), ""]
    out += _provenance_section(s)
    return "\n".join(out)


def write_report(result: Any, folder: Path) -> None:
    """Write ``folder/report.md`` and ``folder/report.html`` (atomically)."""
    import markdown

    folder = Path(folder)
    md = build_markdown(result, folder)
    body = markdown.markdown(md, extensions=["tables"])
    page = html_page(f"SCARA cycle: {Path(result.summary['urdf']).name}", body, _CSS)
    write_text(folder / "report.md", md)
    write_text(folder / "report.html", page)
