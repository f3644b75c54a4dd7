"""The study report's sections on motion control: the dynamic model and the runs' tables
(section 6), a section per controller with its sweeps and figures, the controllers side by
side (section 7) and the links to the replays."""

from __future__ import annotations

from typing import Any
from urllib.parse import quote

import numpy as np

from scara.core.numbers import quantity
from scara.views import chatter
from scara.views.controllers import view_of
from scara.views.report_blocks import Figures, JointUnits, quantity_list, table
from scara.views.text import md_text

#: Units of the gains the report prints by name, per controller, for the controller classes
#: that do not state them (a ``gain_units`` class attribute, read first).
GAIN_UNITS = {"robust": {"kp": "s^-2", "kd": "s^-1", "rho": "rad/s^2 or m/s^2", "p": "-"}}


def dynamic_model(s: dict[str, Any], units: JointUnits, model=None) -> list[str]:
    """Section 6 and 6.1: the dynamic model of the controllers and the plant's friction
    (``model``'s: viscous, Coulomb, static, :func:`scara.views.report_plant.friction_text`),
    then the runs' tables (:func:`control_tables`)."""
    from scara.views.report_plant import friction_text

    dyn, arm = s["dynamics"], units.inertia
    armature, friction = (quantity_list(dyn[key], u) for key, u in
                          (("armature", arm), ("viscous_friction", units.viscous)))  # fmt: skip
    friction = f"viscous friction F_v = {friction}" if model is None else friction_text(model)
    return [
        "## 6. Motion control",
        "### 6.1 Dynamic model",
        f"B(q) from CRBA with the reflected rotor inertias k_r^2 I_m = "
        f"{armature} (joints 1 to {len(arm)}) on its diagonal, C(q, dq) from "
        f"Christoffel symbols; the plant's {friction}; "
        f"g(q) acting on the quill only: {quantity(dyn['g_at_start_model'][2], 'N')} for the "
        f"model, {quantity(dyn['g_at_start_plant'][2], 'N')} for the plant with its payload. Of "
        f"the {dyn['n_parameters']} parameters, {dyn['n_base_parameters']} are identifiable.",
        "",
        "### Control results",
        "",
        *([tuning_sentence(s["control"]), ""] if tuning_sentence(s["control"]) else []),
        *control_tables(s["control"], units.position, units.effort),
    ]


def tuning_sentence(ct: dict[str, dict]) -> str:
    """What closed loop the runs' gains come from (``bandwidth_hz`` and ``damping`` in their
    recorded gains, :mod:`scara.control.tuning`), or "" when none says."""
    tuned = {
        n: (m["gains"]["bandwidth_hz"], m["gains"]["damping"])
        for n, m in ct.items()
        if isinstance(m.get("gains"), dict) and "bandwidth_hz" in m["gains"]
    }
    if not tuned:
        return ""
    loops = sorted(set(tuned.values()))
    what = ("e'' + 2 zeta omega e' + omega^2 e = 0 on every joint or axis, omega = 2 pi "
            "bandwidth, on the arm's own inertia (`scara.control.tuning`)")  # fmt: skip
    if len(tuned) == len(ct) and len(loops) == 1:
        f, z = loops[0]
        return (f"Every run is tuned to the same closed loop, bandwidth {f:g} Hz and damping "
                f"{z:g}: {what}. The comparison compares the laws, not their tunings.")  # fmt: skip
    parts = "; ".join(f"{md_text(n)}: {f:g} Hz, damping {z:g}" for n, (f, z) in tuned.items())
    return f"Gains from a closed loop ({what}): {parts}; the other runs' gains are explicit."


def control_tables(ct: dict[str, dict], pos: list[str], eff: list[str]) -> list[str]:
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
    errors = table(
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
    efforts = table(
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


def controllers(
    s: dict[str, Any], cfg, captions: dict[str, list[tuple[str, str]]], fig: Figures
) -> list[str]:
    """Sections 6.2 on: one per controller, in the order of the study file: its class's
    paragraph (:meth:`scara.control.Controller.report`), the table of each sweep, its figures
    (``captions``: each controller's, [(file name, caption)])."""
    ct = s["control"]
    specs = {r.name: r for r in cfg.runs}
    out: list[str] = []
    for i, (controller, names) in enumerate(cfg.groups().items()):
        cls = specs[names[0]].controller_class()
        out += [f"### 6.{i + 2} {md_text(cls.title)}", ""]
        out += view_of(cls).report({n: ct[n] for n in names}, s)
        said = [t for t in (chatter.sentence(n, ct[n]) for n in names) if t]
        out += [f"**Chatter and saturation.** {' '.join(said)}", ""] if said else []
        for n in names:
            spec = specs[n]
            sweep = s.get(spec.sweep_id) if spec.sweep else None
            if sweep:
                out += sweep_table(cls, controller, n, spec.sweep[0], spec.gains, sweep)
        out += [fig(file, caption) for file, caption in captions.get(controller, [])]
    return out


def sweep_table(cls, controller: str, name: str, key: str, gains: dict, sweep: dict) -> list:
    """The table of a run's sweep of ``key``, the other gains fixed (named above it)."""
    units = getattr(cls, "gain_units", None) or GAIN_UNITS.get(controller, {})
    unit = lambda g: f" {units[g]}" if units.get(g, "-") != "-" else ""  # noqa: E731
    fixed = [g for g in gains if g != key and isinstance(gains[g], float)]
    head = md_text(f"{key} [{units[key]}]" if key in units else key)
    text = ", ".join(f"{md_text(g)} = {gains[g]:g}{md_text(unit(g))}" for g in fixed)
    return [
        f"Run {md_text(name)} again for each {md_text(key)}" + (f", with {text}:" if text else ":"),
        "",
        table(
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


def side_by_side(
    ct: dict[str, dict], fig: Figures, coupling: dict | None = None, seed: dict | None = None
) -> list[str]:
    """Section 7: every run in one table (:func:`comparison_table`), the rotor-coupling
    row and the seed-gains row when the study ran them (:func:`coupling_table`,
    :func:`seed_gains_table`), and its figures."""
    return [
        "## 7. The controllers side by side",
        "",
        "Every run of the study on the same plant, the best value of each column in bold "
        "(the smallest, and any value that reads the same; the boundary-layer fraction "
        "describes the robust law and is not ranked):",
        "",
        comparison_table(ct),
        "",
        *coupling_table(coupling),
        *seed_gains_table(seed),
        fig("comparison_errors.png", "Position error of every controller"),
        fig("comparison_bars.png", "The comparison table's columns as bars"),
    ]


def comparison_table(ct: dict[str, dict]) -> str:
    """The table of :mod:`scara.comparison` (its columns, rows and best values), the numbers
    for people; in bold the best value of each ranked column and every value that reads the
    same (a tie at the precision shown)."""
    from scara.views import comparison

    runs = comparison.rows(ct)
    top = comparison.best(runs)
    keys = [c for c in comparison.COLUMNS if any(r[c[0]] is not None for r in runs.values())]
    shown = {key: quantity(runs[names[0]][key]) for key, names in top.items()}

    def cell(v: float | None, key: str) -> str:
        text = "" if v is None else quantity(v)
        return f"**{text}**" if v is not None and shown.get(key) == text else text

    return table(
        ["run", *(f"{h} [{u}]" for _, h, u, _, _ in keys)],
        [[md_text(n), *(cell(r[key], key) for key, *_ in keys)] for n, r in runs.items()],
        numeric_from=1,
    )


def coupling_table(coupling: dict | None) -> list[str]:
    """What the controllers' model's neglect of the rotors' coupling costs: each run's errors
    on the study's plant (off) and on the same plant with the coupling B_c in its B(q) (on),
    and the change; nothing when the study did not run it (``study.rotor_coupling_row``)."""
    if not coupling or not coupling.get("runs"):
        return []
    Bc = np.asarray(coupling["coupling_matrix"], dtype=float)
    n = Bc.shape[0]
    entries = ", ".join(f"B{i + 1}{j + 1} = {quantity(float(Bc[i, j]))}" for i in range(n)
                        for j in range(i + 1, n) if Bc[i, j] != 0.0)  # fmt: skip

    def change(off: float, on: float) -> str:
        return f"{100.0 * (on - off) / off:+.2g} %" if off else "n/a"

    rows = []
    for name, r in coupling["runs"].items():
        off, on = r["off"], r["on"]
        rows.append([md_text(name)] + [
            x for key in ("rms_position_error_m", "max_position_error_m",
                          "max_orientation_error_rad")
            for x in (quantity(off[key]), quantity(on[key]), change(off[key], on[key]))
        ])  # fmt: skip
    header = ["run", "RMS error, off [m]", "on [m]", "change", "max error, off [m]", "on [m]",
              "change", "max orientation error, off [rad]", "on [rad]", "change"]  # fmt: skip
    return [
        "**The rotors' coupling.** The controllers' model, like Pinocchio's armature, holds "
        "each rotor only as its reflected inertia k_r^2 I_m on the diagonal of B(q). Each run "
        "again on the same plant with the rotors' full inertia B(q) + B_c "
        "(`plant = { rotor_coupling = true }`; B_c constant, off the diagonal "
        f"{entries or 'nothing'} [kg m^2; kg m with the quill]) shows what that neglect costs "
        "each controller:",
        "",
        table(header, rows, numeric_from=1),
        "",
    ]


#: the columns of :func:`seed_gains_table`: each cell "with the seed's gains / common tuning"
SEED_GAINS_HEADER = ["run", "RMS error [m]", "max error [m]", "sign changes [1/s]",
                     "time at limit [-]", "flagged", "seed's gains"]  # fmt: skip


def seed_gains_table(seed: dict | None) -> list[str]:
    """What the tuning moves: each run's errors, largest torque sign changes and time at the
    limit (the joint in brackets) and flags (:func:`scara.views.chatter.flags`) with the seed
    study's gains and with this study's, on the same plant, sensors and path; "-" for a run
    the seed study does not have, the reason for seed gains refused here; nothing when the
    study did not run it (``study.seed_gains_row``)."""
    if not seed or not seed.get("runs"):
        return []

    def largest(values: list[float]) -> str:
        i = int(np.argmax(values))
        return f"{quantity(values[i])} (joint{i + 1})" if values[i] else "0"

    def cells(m: dict[str, Any]) -> list[str]:
        flagged = [f.split(" on ")[0] for f in chatter.flags(m)]
        return [quantity(m["rms_position_error_m"]), quantity(m["max_position_error_m"]),
                largest(m["torque_sign_changes_per_s"]), largest(m["time_at_limit_fraction"]),
                ", ".join(flagged) or "-"]  # fmt: skip

    rows, notes, before, after = [], [], 0, 0
    for name, r in seed["runs"].items():
        common = cells(r["common"])
        after += bool(chatter.flags(r["common"]))
        if r.get("seed") is None:
            note = "no seed run"
            if r.get("refused"):  # the reason under the table, where it can wrap
                notes.append(f"{len(notes) + 1}. {md_text(name)}: {md_text(r['refused'])}")
                note = f"refused (note {len(notes)})"
            rows.append([md_text(name), *(f"- / {c}" for c in common), note])
            continue
        before += bool(chatter.flags(r["seed"]))
        rows.append([md_text(name), *(f"{a} / {b}" for a, b in zip(cells(r["seed"]), common)),
                     ""])  # fmt: skip
    ran = sum(r.get("seed") is not None for r in seed["runs"].values())
    ratios = [r["seed"]["rms_position_error_m"] / r["common"]["rms_position_error_m"]
              for r in seed["runs"].values()
              if r.get("seed") is not None and r["common"]["rms_position_error_m"] > 0]  # fmt: skip
    moved = (f"the RMS error with the seed's gains {min(ratios):.2g} to {max(ratios):.2g} times "
             "the common tuning's, ") if ratios else ""  # fmt: skip
    return [
        "**With the seed's gains / with the common tuning.** Each run that the seed study has "
        "(the same name and controller) ran again with the seed study's gains for it "
        "(`[study] seed_gains_row = true`) on the same plant, sensors and path: only the gains "
        "differ, so every number that moves between the two sides of a cell moves with the "
        f"tuning ({moved}{before} of the {ran} seed-gain runs flagged, {after} of the "
        f"{len(seed['runs'])} runs with the common tuning). Largest over the joints, the joint "
        'in brackets; "-": the seed study has no such run, or the controller\'s own checks '
        "refuse its seed gains on these sensors (not run; the reasons below the table).",
        "",
        table(SEED_GAINS_HEADER, rows, numeric_from=1),
        "",
        *([*notes, ""] if notes else []),
    ]


def replays(ct: dict[str, dict]) -> list[str]:
    """The section "Replays": a link to each run's standalone Meshcat page."""
    return [
        "## Replays",
        "",
        "Standalone Meshcat replays (open in a browser): "
        + ", ".join(f"[{md_text(n)}]({quote(f'replay/{n}.html')})" for n in ct),
        "",
    ]
