"""A plain-text description of a loaded robot: joints, limits, masses, motors, DH table."""

from __future__ import annotations

import numpy as np

from scara.core.errors import NotScaraError, ScaraError
from scara.model import kinematics as kin
from scara.model.robot import Robot


def dh_table(robot: Robot) -> list[dict[str, str]]:
    """The seed's DH table (rows 0..4: a, alpha, d, theta) derived from the loaded model.

    The axis signs come from the model: ``alpha2 = pi`` when the quill points down, and a
    revolute joint whose axis is reversed against its DH frame's z enters as ``-th<i>``
    (joint 1 about -z: ``theta1 = -th1``). What a table of this form cannot express is
    refused rather than printed wrong.

    Raises:
        NotScaraError: the robot is not an R R P R arm with vertical axes.
        ScaraError: zero offsets of the joint angles, a base off the origin or a flange
            turned at q = 0, which this table has no column for (the message says which).
    """
    geo = kin.geometry(robot)
    off = [f"th{i + 1} = 0 leaves link {i + 1} at {np.degrees(o):.4g} deg"
           for i, o in enumerate(geo.offsets) if abs(o) > 1e-9]  # fmt: skip
    if np.linalg.norm(geo.base_xy) > 1e-9:
        off.append(f"joint 1 stands at {np.round(geo.base_xy, 6).tolist()} m, not at the origin")
    if abs(kin.wrap_angle(geo.phi0)) > 1e-9:
        off.append(f"the flange is turned by {np.degrees(geo.phi0):.4g} deg at q = 0")
    if off:
        raise ScaraError(f"a DH table of the seed's form cannot describe this arm: {off[0]}")
    quill = geo.signs[2]  # +1: frames 3 and 4 keep z up; -1: alpha2 = pi turns them down
    frame_z = (1.0, 1.0, quill, quill)  # the DH frame's z of joints 1..4, along world z

    def theta(i: int) -> str:
        return f"th{i + 1}" if geo.signs[i] * frame_z[i] > 0 else f"-th{i + 1}"

    return [
        {"link": "0", "a": "0", "alpha": "0", "d": f"{geo.d0:g}", "theta": "0"},
        {"link": "1", "a": f"{geo.a1:g}", "alpha": "0", "d": "0", "theta": theta(0)},
        {"link": "2", "a": f"{geo.a2:g}", "alpha": "pi" if quill < 0 else "0", "d": "0",
         "theta": theta(1)},
        {"link": "3", "a": "0", "alpha": "0", "d": "d3", "theta": "0"},
        {"link": "4", "a": "0", "alpha": "0", "d": "0", "theta": theta(3)},
    ]  # fmt: skip


def _table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    line = "  ".join(h.ljust(w) for h, w in zip(header, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(out)


def describe(robot: Robot) -> str:
    """Multi-line report of the robot as Pinocchio sees it (nothing typed in)."""
    m = robot.model
    parts = [f"robot: {m.name}  ({robot.urdf_path})", f"end-effector frame: {robot.ee_frame}", ""]
    rows = []
    for i, name in enumerate(robot.joint_names):
        kind = robot.joint_kind(i)
        unit, conv = ("deg", np.degrees) if kind == "R" else ("m", lambda v: v)
        rows.append(
            [
                name,
                "revolute" if kind == "R" else "prismatic",
                f"[{conv(robot.q_lower[i]):.4g}, {conv(robot.q_upper[i]):.4g}] {unit}",
                f"{robot.velocity_limit[i]:g} {'rad/s' if kind == 'R' else 'm/s'}",
                f"{robot.effort_limit[i]:g} {'N m' if kind == 'R' else 'N'}",
            ]
        )
    parts += ["Joints", _table(["joint", "type", "limits", "velocity", "effort"], rows), ""]
    rows = [[n, f"{v:g}"] for n, v in robot.link_masses.items()]
    parts += ["Link masses (URDF) [kg]", _table(["link", "mass"], rows), ""]
    rows = [
        [m.names[j], f"{m.inertias[j].mass:g}", " ".join(f"{c:.4g}" for c in m.inertias[j].lever)]
        for j in range(1, m.njoints)
    ]
    parts += [
        "Bodies as Pinocchio merges them (fixed links included) ",
        _table(["moved by", "mass [kg]", "centre of mass in joint frame [m]"], rows),
        "",
    ]
    rows = [
        [
            n,
            f"{robot.gear_ratio[i]:.6g}",
            f"{robot.rotor_inertia[i]:.3g}",
            f"{robot.motor_friction[i]:.3g}",
            f"{robot.armature[i]:.4g}",
            f"{robot.viscous_friction[i]:.4g}",
        ]
        for i, n in enumerate(robot.joint_names)
    ]
    parts += [
        "Motors",
        _table(["joint", "k_r", "I_m [kg m^2]", "f_m [N m s/rad]", "k_r^2 I_m", "F_v"], rows),
    ]
    if robot.payload:
        parts += ["", f"payload at {robot.ee_frame}: {robot.payload:g} kg"]
    try:
        dh = dh_table(robot)
    except NotScaraError as exc:
        parts += ["", f"DH table: not a SCARA ({exc})"]
    except ScaraError as exc:  # a SCARA whose geometry the DH table cannot express
        parts += ["", f"DH table: unavailable ({exc})"]
    else:
        rows = [[r["link"], r["a"], r["alpha"], r["d"], r["theta"]] for r in dh]
        parts += [
            "",
            "DH table (from the model)",
            _table(["link", "a [m]", "alpha", "d [m]", "theta"], rows),
        ]
    return "\n".join(parts)
