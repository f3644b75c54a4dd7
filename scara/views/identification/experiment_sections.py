"""The report's sections on how the identification ran: the excitation (its design, its
condition numbers, the limits it uses), the measurement (the closed loop and the sensors) and
the estimation (the filters, the least squares, the base parameters' estimates).
"""

from __future__ import annotations

from scara.core.numbers import number
from scara.motion.identification import excitation
from scara.motion.identification.estimation import WELL_EXCITED
from scara.views.campaign_report import _table
from scara.views.identification.words import (
    BASE_FIGURE,
    EXCITATION_FIGURE,
    FigureRef,
    _joint_header,
    _normalised_error,
    _percent,
    _share,
    in_std,
    parameter_unit,
    to_std,
    torque_unit,
)
from scara.views.text import md_code, md_text


def _excitation_section(result, fig: FigureRef) -> list[str]:
    s, model = result.summary, result.model
    e = s["excitation"]
    ex = e["excitation"]
    nv = model.model.nv
    period = 1.0 / ex["base_frequency_hz"]
    cn = s["condition_number"]
    m = e.get("margins", excitation.DEFAULT_MARGINS)
    out = [
        "## Excitation",
        "",
        f"Each joint follows a finite Fourier series of {ex['harmonics']} harmonics of "
        f"{number(ex['base_frequency_hz'])} Hz (period {number(period)} s, bandwidth "
        f"{number(ex['harmonics'] * ex['base_frequency_hz'])} Hz), run for "
        f"{number(ex['duration_s'])} s ({number(ex['duration_s'] / period)} periods), starting "
        "and ending at rest. Its coefficients minimise the condition number of the base "
        "regressor within the design limits: "
        f"{_share(m['position'])} of each joint range (about its middle), "
        f"{_share(m['velocity'])} of the velocity limits and {_share(m['effort'])} of the "
        "effort limits (the model's torque, without payload). The optimiser (SLSQP) ran "
        f"{e['iterations']} iterations in {number(e['seconds'])} s and "
        + ("converged" if e["converged"] else "**did not converge**")
        + f" ({md_text(e['message'])}).",
        "",
    ]
    rows = []
    if cn.get("seed_path") is not None:
        rows.append(["the seed study's path (100 Hz samples)", number(cn["seed_path"])])
    rows += [
        ["the unoptimised start", number(cn["initial"])],
        ["the optimised excitation", number(cn["optimised"])],
    ]
    out += [_table(["trajectory", "condition number"], rows, numeric_from=1), ""]
    lim = e["limits_used"]
    words = {"position": "joint range", "velocity": "velocity limit", "effort": "effort limit"}
    table = [
        [f"{md_text(words.get(k, k))} (design limit {_share(m[k])})" if k in m
         else md_text(words.get(k, k)),
         *(_percent(v) if v < 1.0 else f"**{_percent(v)}**" for v in lim[k])]
        for k in lim
    ]  # fmt: skip
    grid = excitation.SAMPLES_PER_PERIOD_OF_TOP_HARMONIC * ex["harmonics"]
    out += [
        "Fraction of each URDF limit the optimised excitation uses, on one period sampled at "
        f"1 kHz (the design checks its limits on {grid} samples per period, so a design limit "
        "can be passed slightly between them; a URDF limit passed is in bold):",
        "",
        _table(["limit", *_joint_header(model, nv)], table, numeric_from=1),
        "",
    ]
    out += fig(
        EXCITATION_FIGURE,
        f"The excitation over one period ({number(period)} s): joint positions, velocities and "
        "the model's torque, the optimised trajectory (solid) against the unoptimised start "
        "(dashed), with the URDF limits (solid black) and the design limits (dotted).",
    )
    return out


def _measurement_section(result) -> list[str]:
    s, model = result.summary, result.model
    m = s["measurement"]
    o = s.get("options", {})
    dt = float(o.get("dt", 1e-3))
    nv = model.model.nv
    noise = [f"{number(m['torque_noise'] * model.effort_limit[j])} {torque_unit(model, j)}"
             for j in range(nv)]  # fmt: skip
    counts = m.get("counts")
    gains = ", ".join(f"{md_text(k)} = {v:g}" for k, v in m.get("gains", {}).items())
    rows = [
        ["encoder counts per motor revolution", "none (no quantisation)" if counts is None
         else str(counts)],
        ["position noise (white, std)", f"{number(m['position_noise'])} rad or m"],
        ["torque noise (white, std)", f"{_share(m['torque_noise'])} of the effort limit: "
         + ", ".join(noise)],
        ["velocity filter cut-off", "none" if m.get("velocity_cutoff") is None
         else f"{number(m['velocity_cutoff'])} Hz"],
        ["delay", f"{m['delay']} control period{'s' * (m['delay'] != 1)} "
         f"({number(m['delay'] * dt * 1e3)} ms)"],
        ["control period", f"{number(dt * 1e3)} ms"],
        ["noise seed", str(m["seed"])],
    ]  # fmt: skip
    for key, steps in m.get("saturated_steps", {}).items():
        what = "with the payload" if key.endswith("payload") else "without payload"
        rows.append([f"steps with the torque command saturated, {what} (per joint)",
                     ", ".join(str(k) for k in steps)])  # fmt: skip
    payload = o.get("payload", 0)
    second = (
        f" A second experiment repeats the excitation with an unknown {number(payload)} kg "
        "payload on the plant."
        if payload
        else ""
    )
    return [
        "## Measurement",
        "",
        "The excitation runs on the simulated plant in closed loop (computed torque on the "
        f"nominal model, {gains}), with the sensor model between them. The log keeps what a "
        "real controller has: the measured joint positions and the torque from the motor "
        "currents." + second,
        "",
        _table(["sensor setting", "value"], rows),
        "",
    ]


def _estimation_section(result, fig: FigureRef) -> list[str]:
    s, model = result.summary, result.model
    e = s["estimation"]
    nv = model.model.nv
    dt = float(s.get("options", {}).get("dt", 1e-3))
    units = [torque_unit(model, j) for j in range(nv)]
    out = [
        "## Estimation",
        "",
        f"Positions and torque through a zero-phase Butterworth low-pass filter at "
        f"{number(e['cutoff_hz'])} Hz, velocities and accelerations by central differences, "
        f"every {e['decimation']}th sample kept ({number(e['decimation'] * dt * 1e3)} ms "
        f"apart): {e['rows']} equations used, {e['outliers']} dropped as outliers"
        + (
            f", {e['slow_equations']} left out as too slow for the Coulomb model"
            if e.get("slow_equations")
            else ""
        )
        + ". Weighted "
        f"least squares (condition number of the weighted regressor {number(e['condition_number'])}); "
        + ("Coulomb friction identified." if e.get("coulomb") else "no Coulomb friction term."),
        "",
        _table(
            ["", *_joint_header(model, nv)],
            [
                ["residual std σ", *(f"{number(v)} {u}" for v, u in zip(e["sigma"], units))],
                ["residual RMS", *(f"{number(v)} {u}" for v, u in zip(e["residual_rms"], units))],
            ],
            numeric_from=1,
        ),
        "",
        "Each base parameter is the combination of standard parameters it is (its unit: the "
        "leading term's). Estimate and true value are shown to the digit of the standard "
        f"deviation; poorly excited (relative standard deviation ≥ {_share(WELL_EXCITED)}) "
        "in bold.",
        "",
    ]
    table = []
    for r in s["base_parameters"]:
        name = md_code(r["name"])
        if not r["well_excited"]:
            name = f"**{name}** (poorly excited)"
        z = _normalised_error(r)
        table.append([
            name, parameter_unit(r["name"], model),
            to_std(r["true"], r["std"], r["estimate"]), to_std(r["estimate"], r["std"]),
            number(r["std"]), _percent(r["rel_std"]), in_std(z),
        ])  # fmt: skip
    header = ["base parameter", "unit", "true", "estimate", "std", "relative std",
              "(estimate − true) / std"]  # fmt: skip
    out += [_table(header, table, numeric_from=2), ""]
    out += fig(
        BASE_FIGURE,
        "The base parameters: left, each estimate's error in its standard deviations, "
        "(estimate − true) / std, with the ±1 and ±3 bands; right, its relative standard "
        f"deviation on a log scale, poorly excited at {_share(WELL_EXCITED)} and above "
        "(open squares, italic names).",
    )
    return out
