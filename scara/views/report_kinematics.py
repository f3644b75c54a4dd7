"""The study report's sections on the arm and its path: kinematics, manipulability
ellipsoids, trajectory planning (sections 2 to 4; the introduction is
:mod:`scara.views.report_plant`'s)."""

from __future__ import annotations

from typing import Any

from scara.core.numbers import quantity
from scara.views.report_blocks import Figures, quantity_list, table
from scara.views.text import md_text


def kinematics(k: dict[str, Any]) -> list[str]:
    """Section 2: the DH table derived from the loaded model (or why there is none) and the
    singularities."""
    if k.get("dh_table"):
        dh = [
            "DH table, derived from the loaded model:",
            "",
            table(
                ["link", "a [m]", "alpha [rad]", "d [m]", "theta [rad]"],
                [
                    [md_text(r[c]) for c in ("link", "a", "alpha", "d", "theta")]
                    for r in k["dh_table"]
                ],
            ),
        ]
    else:
        dh = [f"No DH table: {md_text(k.get('dh_table_unavailable', 'not derived'))}."]
    return [
        "## 2. Kinematics",
        *dh,
        "",
        "Singularities at th2 = 0 and pi, where det J_A = a1 a2 sin th2 vanishes.",
        "",
    ]


def ellipsoids(k: dict[str, Any], fig: Figures) -> list[str]:
    """Section 3: the ellipses' table, its conclusion, a figure per th2 and the
    manipulability against th2."""
    ell = k["ellipsoids"]
    out = [
        "## 3. Manipulability ellipsoids",
        "",
        table(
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
                    quantity_list(r["velocity_semi_axes"]),
                    quantity_list(r["force_semi_axes"]),
                ]
                for r in ell
            ],
            numeric_from=0,
        ),
        "",
    ]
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
    return out + [fig("manipulability_vs_th2.png", "Manipulability against th2")]


def trajectory(tr: dict[str, Any], fig: Figures) -> list[str]:
    """Section 4: the path's table, its conclusion and its figures."""
    speed, rate, sin2 = (quantity(tr[key]) for key in ("max_speed_m_s", "max_phi_rate_rad_s",
                                                       "min_abs_sin_th2"))  # fmt: skip
    return [
        "## 4. Trajectory planning",
        "",
        table(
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
                    ", ".join(map(str, tr["blended_waypoints"])) or "none",
                    f"{tr['duration_s']:g}",
                    speed,
                    rate,
                    sin2,
                ]
            ],
            numeric_from=3,
        ),
        "",
        f"{tr['waypoints']} waypoints, {tr['segments']} segments, "
        + (
            f"via-point blends at waypoints {', '.join(map(str, tr['blended_waypoints']))}"
            if tr.get("blended_waypoints")
            else "no via-point blend"
        )
        + f", {tr['duration_s']:g} s in all. Peak speed {speed} m/s, peak "
        f"phi rate {rate} rad/s. **Conclusion.** Every sample is reachable within the joint "
        f"limits; the path stays at |sin th2| >= {sin2} from the singularity.",
        "",
        fig("trajectory_3d.png", "The path with its numbered waypoints"),
        fig("trajectory_time.png", "Position, velocity and acceleration in operational space"),
    ]
