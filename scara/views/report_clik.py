"""The study report's section on inverse kinematics (section 5): each CLIK scheme's errors,
a loud warning for a scheme that leaves the joint range, and the conclusion."""

from __future__ import annotations

from typing import Any

from scara.core.numbers import plural, quantity
from scara.views.report_blocks import Figures, table
from scara.views.text import md_text


def clik(ck: dict[str, Any], cfg, pos: list[str], fig: Figures) -> list[str]:
    """Section 5: the schemes' table (``pos``: each joint's position unit), the warnings, the
    conclusion and the figures."""
    out = [
        "## 5. Inverse kinematics (CLIK)",
        "",
        table(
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
                    outside(m, pos),
                ]
                for n, m in ck.items()
            ],
            numeric_from=2,
        ),
        "",
    ]
    out += joint_range_warnings(ck, cfg, pos)
    inv, tp, ps = ck["inverse"], ck["transpose"], ck["pseudoinverse"]
    err = {n: quantity(m["max_position_error_m"], "m") for n, m in ck.items()}
    lag = tp["max_position_error_m"] / inv["max_position_error_m"]
    return out + [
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
        *joint_range_conclusion(ck),
        fig("clik_errors.png", "CLIK position and orientation errors"),
        fig("clik_manipulability.png", "Manipulability: inverse against the pseudoinverse runs"),
    ]


def outside(m: dict[str, Any], units: list[str]) -> str:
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


def joint_range_warnings(ck: dict[str, Any], cfg, units: list[str]) -> list[str]:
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
        noun = "sample" if (total or counts[j]) == 1 else "samples"  # "3 of 60001 samples"
        users = (
            f" {plural(n, 'controller run')} of this study track{'s' * (n == 1)} it." if n else ""
        )
        out += [
            f"> **Warning: the {md_text(name)} scheme leaves the joint range.** Joint {j + 1} "
            "is outside "
            f"its URDF limits on {counts[j]}{share} {noun}, by up to "
            f"{quantity(m['joint_limit_excursion'][j], units[j])}: the arm cannot follow this "
            f"joint reference, whatever its tracking error or manipulability says.{users}",
            "",
        ]
    return out


def joint_range_conclusion(ck: dict[str, Any]) -> list[str]:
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
        f"y, z, phi to {quantity(jr['max_position_error_m'], 'm')} with {plural(out_jr, 'sample')} "
        f"outside the joint limits (against {out_ps}) and a mean manipulability of its task of "
        f"{quantity(jr['mean_manipulability_reduced'], 'm')}"
        + (": a joint reference the arm can follow." if out_jr == 0 else "."),
        "",
    ]
