"""What the study's runs actually had, in words, for the report's introduction and its model
section: the arm and its path, the payload, the friction (viscous, Coulomb, static), the
plant's limits (saturation, torque rate limit, hard stops), the sensors (encoder counts,
noise, velocity filter, delay), the control period and any disturbance. Every word comes from
the study's configuration and the URDF the runs used, never from the seed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from scara.core.numbers import quantity
from scara.views.report_blocks import joint_units, quantity_list, table
from scara.views.text import md_code, md_text


def run_conditions(run, model, dt: float) -> dict[str, str]:
    """The conditions of one run (a study entry: ``run.payload``, ``run.plant_options()``,
    ``run.sensor_options()``, ``run.substeps``, ``run.disturbance``) in words, by topic."""
    units = joint_units(model)
    p = run.plant_options().describe()
    limits = quantity_list(list(model.effort_limit), units.effort)
    rate = p["torque_rate_limit"]
    stops = (
        f"hard stops at the joint limits (spring-damper, {p['stop_frequency']:g} rad/s, "
        f"damping ratio {p['stop_damping_ratio']:g})"
        if p["hard_stops"]
        else "no hard stops (the joints may pass their limits)"
    )
    plant = [
        f"torques saturated at the URDF effort limits {limits}"
        if p["saturation"]
        else "no torque saturation",
        "no torque rate limit" if rate is None else f"a torque rate limit of {rate:g} N m/s",
        stops,
    ]
    if p.get("rotor_coupling"):
        plant.append("the rotors' inertial coupling in B(q) (`rotor_coupling`)")
    disturbance = (
        "no disturbance"
        if run.disturbance is None
        else f"a constant disturbance {quantity_list(list(run.disturbance), units.effort)}"
    )
    return {
        "payload": f"{run.payload:g} kg" if run.payload else "none",
        "plant": "; ".join(plant),
        "sensors": sensors_text(run.sensor_options(), model, dt * run.substeps),
        "period": f"{dt * run.substeps * 1e3:g} ms",
        "disturbance": disturbance,
    }


def sensors_text(opts, model, period: float) -> str:
    """What the controller measured, in words (the encoders' joint resolution, the noise,
    the velocity and the delay), or that it read the true state."""
    d = opts.describe()
    if not opts.active:
        return "the true joint positions and velocities (no sensor model)"
    units = joint_units(model)
    parts = []
    if d["counts"] is not None:
        res = [2.0 * math.pi / (int(d["counts"]) * abs(float(k))) for k in model.gear_ratio]
        parts.append(
            f"through encoders of {int(d['counts'])} counts per motor revolution (a joint resolution "
            f"of {quantity_list(res, units.position)})"
        )
    else:
        parts.append("exact positions (no quantisation)")
    if d["noise_std"]:
        noise = np.atleast_1d(np.asarray(d["noise_std"], dtype=float))
        text = (
            quantity(float(noise[0]), "rad or m")
            if noise.size == 1
            else quantity_list(list(noise), units.position)
        )
        parts.append(f"white noise of standard deviation {text} (seed {d['seed']})")
    if d["velocity_cutoff"] is not None:
        parts.append(
            f"the velocity from the difference of the measured positions through a first-order "
            f"filter at {d['velocity_cutoff']:g} Hz"
        )
    else:
        parts.append("the true velocity")
    if d["delay"]:
        n = int(d["delay"])
        parts.append(
            f"a delay of {n} control period{'s' * (n != 1)} ({n * period * 1e3:g} ms) between "
            "measurement and torque"
        )
    return ", ".join(parts)


def friction_text(model) -> str:
    """The plant's friction: viscous (which the controllers' model compensates), Coulomb
    (from the URDF's ``<dynamics friction>``, which it does not), and static (none modelled)."""
    units = joint_units(model)
    viscous = quantity_list(list(model.viscous_friction), units.viscous)
    coulomb = np.asarray(model.coulomb_friction, dtype=float)
    text = f"viscous friction F_v = {viscous}, in the controllers' model too"
    if np.any(coulomb != 0):
        text += (
            f"; Coulomb friction F_c = {quantity_list(list(coulomb), units.effort)} (the URDF's "
            "`<dynamics friction>`), on the plant only: the controllers do not compensate it"
        )
        static = np.asarray(getattr(model, "static_friction", coulomb), dtype=float)
        if np.any(static > coulomb):
            text += (
                f"; static friction F_s = {quantity_list(list(static), units.effort)}: a joint at "
                "rest sticks until its load exceeds F_s"
            )
        else:
            text += "; a joint at rest sticks until its load exceeds F_c (static level F_s = F_c)"
        return text
    return text + "; no Coulomb or static friction"


def introduction(s: dict[str, Any], cfg, model) -> list[str]:
    """Section 1: the arm (its URDF), the path, and what the runs had (:func:`run_conditions`):
    one sentence when every run had the same, else a table with a row per run."""
    k, tr = s["kinematics"], s["trajectory"]
    path = cfg.path_file
    arcs = sum(type(p).__name__ == "Arc" for p in cfg.path_trajectory().primitives)
    blends = tr.get("blended_waypoints") or []
    out = [
        "## 1. Introduction",
        f"A 4-DOF SCARA (joints R R P R) read from its URDF {md_code(model.urdf_path.name)}: "
        f"a1 = {k['a1']:g} m, a2 = {k['a2']:g} m, d0 = {k['d0']:g} m. The path "
        f"{md_code(path.name)}: {tr['waypoints']} waypoints, {tr['segments']} segments "
        f"({arcs} circular arc{'s' * (arcs != 1)}, {len(blends)} via-point blend"
        f"{'s' * (len(blends) != 1)}), {tr['duration_s']:g} s, peak speed "
        f"{quantity(tr['max_speed_m_s'], 'm/s')}. The plant has {friction_text(model)}.",
        "",
    ]
    conds = {r.name: run_conditions(r, model, cfg.dt) for r in cfg.runs}
    first = next(iter(conds.values()), None)
    if first is None:
        return out
    if all(c == first for c in conds.values()):
        payload = (
            f"a {first['payload']} payload that the controllers' model does not know"
            if first["payload"] != "none"
            else "no payload"
        )
        out += [
            f"Every run has the same plant: {payload}; {first['plant']}; {first['disturbance']}. "
            f"The controllers act every {first['period']} and measure {first['sensors']}.",
            "",
        ]
        return out
    header = ["run", "payload", "plant", "control period", "measured", "disturbance"]
    rows = [
        [md_text(n), c["payload"], c["plant"], c["period"], c["sensors"], c["disturbance"]]
        for n, c in conds.items()
    ]
    return out + ["What each run had (the payload unknown to the controllers' model):", "",
                  table(header, rows), ""]  # fmt: skip
