"""Deviations from the seed report: where the toolkit departs from it, why, and the numbers.

:data:`SEED` and :data:`SEED_DATA` quote the seed (the one place its words and numbers are
typed in); :data:`TEXT` words each row, with fields :func:`values` computes from the model,
the path and the study's summary. :func:`section` is the report's section; the README's
section lists the same rows by key (tests/test_deviations.py checks that they agree).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from scara.model import dynamics, kinematics
from scara.model.robot import GRAVITY, Robot
from scara.model.rotors import coupling_matrix

#: What the seed says, per deviation (its section in brackets).
SEED = {
    "det_ja": "det J_A = a1 a2 (2.4)",
    "manipulability": "w = sqrt(2 a1^2 c1^2 + 2 a1 a2 c1 c12 + 2 a2^2 c12^2) = sin^2 th2 (5.3)",
    "arc": "P5 = circon(p(6), [0.46, 0.6, 0.4], -pi/20) (4)",
    "segments": "P1..P20: P3 = viapoints(p3, p4, p5), then P4 = retta(p4, p5); "
    "P13 ends at p16, P14 starts at p17 (4)",
    "via_times": "0.3 s from v1 to v2, 0.5 s from the initial via point to the final one; "
    "viapoints(..., 0.6), (..., 0.8), (..., 0.5) in its code (4)",
    "time_split": "s(t) per segment by spline() with null end slopes, 60 s in all (4)",
    "parameters": "pi = [m_l1 I_l1 I_m1 F_m1 m_l2 I_l2 I_m2 F_m2 m_l3 I_m3 F_m3 I_l4 I_m4 F_m4] (6.3)",
    "lyapunov_h": "H = [[0, I], [0, 0]] (6.2)",
    "rotor_coupling": "B(q) with the rotors' terms J_O^(mi)T R I_mi R^T J_O^(mi) (6.1)",
    "robust_p": "no P (nor Q) for z = D^T Q xi (6.2)",
    "adaptive_kpi": "no K_pi for d(pi^)/dt = K_pi^-1 Y^T sigma (6.3)",
    "clik_k0": "no k0 for q0dot = k0 (dw/dq)^T (5.3)",
    "opspace_gains": "'The following parameters have been chosen', then none (6.4)",
}
#: The seed's numbers: P1..P20 as waypoint numbers (a via point lists three), its arc, its
#: parameter count, its robust KP [1/s^2] and KD [1/s].
SEED_DATA: dict[str, Any] = {
    "segments": ((1, 2), (2, 3), (3, 4, 5), (4, 5), (6, 7), (7, 8), (8, 9), (9, 10), (10, 11),
                 (11, 12, 13), (13, 14), (14, 15), (15, 16), (17, 18), (18, 19), (19, 20),
                 (20, 21, 22), (22, 23), (23, 24), (24, 25)),
    "arc_center": (0.46, 0.6, 0.4),  # [m]
    "arc_angle": -math.pi / 20,  # [rad]
    "n_parameters": 14,  # the entries of its pi
    "via_s": 0.3,  # [s] "from v1 to v2"
    "kp": 50.0,
    "kd": 150.0,
}  # fmt: skip
#: key: (topic, what the toolkit does, why, the number); {fields} come from :func:`values`.
TEXT = {
    "det_ja": ("Jacobian determinant",
        "det J_A = a1 a2 sin th2 (`kinematics.jacobian_determinant`)",
        "the seed drops sin th2: its det never vanishes, yet it puts singularities at th2 = 0, pi",
        "th2 = 45 deg: det J_A = {det45} m^2, a1 a2 = {a1a2} m^2; th2 = 0: {det0}"),
    "manipulability": ("manipulability",
        "planar w = abs(a1 a2 sin th2) (`manipulability.manipulability`); the pseudo-inverse "
        "climbs the seed's square root (rows y, z, phi of J_A)",
        "the root depends on th1 and does not vanish at th2 = 0: sin^2 th2 is neither it nor w",
        "th2 = 45 deg: sin^2 th2 = {sin2}, w = {w45} m^2; the root {wr45} (th1 = 0), {wr90} "
        "(th1 = 90 deg), {wr00} at th1 = th2 = 0"),
    "arc": ("arc centre and sweep",
        "{arc}",
        "no circle about the seed's centre joins waypoints 6 and 7; its x, z are kept, its y "
        "moved onto the chord's bisector",
        "seed radii {r6} m and {r7} m; its {seed_deg} deg arc from waypoint 6 ends {gap7} m "
        "from waypoint 7"),
    "segments": ("missing segments",
        "{n_seg} segments, one per pair of consecutive waypoints; lines fill {gaps}",
        "the path must be continuous, and move once along each segment",
        "gaps {gap_len}; the seed moves {twice} twice"),
    "via_times": ("via-point times",
        "blends at waypoints {via}, overlapping the windows by {overlap} s",
        "the seed's text and code disagree and fix no segment time; its {seed_via} s is kept as "
        "the overlap of the two windows a via point joins",
        "time from the waypoint before to the one after: {across}"),
    "time_split": ("time split (left open)",
        "per segment a cubic with null end slopes; durations proportional to "
        "sqrt(L^2 + (orientation_length dphi)^2)",
        "the seed does not say how the duration is shared among the segments",
        "{n_win} windows of {t_min} to {t_max} s, {t_all} s in all"),
    "parameters": ("dynamic parameters",
        "10 per body, armature and F_v per joint (`dynamics.parameters`)",
        "the seed's list assumes known centres of mass and no off-axis inertia; the full vector "
        "makes Y pi = tau exact for any URDF (only base combinations are identifiable)",
        "seed {seed_n_par}; toolkit {n_par}, of which {n_base} base parameters "
        "(`dynamics.base_parameters`)"),
    "lyapunov_h": ("robust control's H",
        "H = [[0, I], [-KP, -KD]] (`RobustController.H`), Q from H^T Q + Q H = -P",
        "the seed's H (the open loop) has only zero eigenvalues: H^T Q + Q H = -P has no solution",
        "smallest singular value of the Lyapunov operator: seed {lyap_seed}, toolkit {lyap}; "
        "eigenvalues of H: {eig}"),
    "rotor_coupling": ("rotor inertial coupling",
        "k_r^2 I_m on the diagonal only (Pinocchio's armature); the rest is "
        "`deviations.rotor_coupling`, in the plant with the plant option `rotor_coupling`",
        "Pinocchio's armature is diagonal; the rest is constant and small "
        "(robots/scara/README.md)",
        "B14 = B24: {b14} modelled, {db14} kg m^2 neglected ({pct44}% of B44); B12: {db12} "
        "neglected, {b12} modelled; B13 = B23: {db13} kg m neglected"),
    "robust_p": ("robust P (left open)",
        "P = p I, p = {p}",
        "P scales Q and so z; robust.py picks the largest round p the sampled loop tolerates",
        "z = {q21} e + {q22} de per joint at p = {p_used}"),
    "adaptive_kpi": ("adaptive K_pi (left open)",
        "K_pi^-1 = gamma I, gamma = {gamma}",
        "the payload's base parameter m3 + m4 lags by (KD + F_v3) / (2 gamma g^2) "
        "(scara/control/adaptive.py): short against the path, long against the control period",
        "(KD + F_v3) / (2 gamma g^2) = {lag}; path {t_all} s, period {dt}"),
    "clik_k0": ("null-space gain k0 (left open)",
        "k0 = {k0}",
        "the seed gives no value; any k0 > 0 climbs w, and the scheme's unit default is kept "
        "(like its K = I)",
        "mean w of (y, z, phi): {w_inv} by the inverse scheme, {w_ps} by this one; x drifts "
        "{x_drift}; {limits} samples outside the joint limits"),
    "opspace_gains": ("operational-space gains (left open)",
        "KP = {os_kp}, KD = {os_kd}, KI = {os_ki}",
        "a triple pole at -omega: KD = 3 omega, KP = 3 omega^2, KI = omega^3; the plain law "
        "sets KI = 0",
        "roots of s^3 + KD s^2 + KP s + KI: {poles}"),
}  # fmt: skip
MISSING = "(not in this summary)"


class Deviation(NamedTuple):
    key: str  # short name, also in the README's section
    topic: str
    seed: str
    toolkit: str
    why: str
    number: str


def rotor_coupling(model: Robot) -> np.ndarray:
    """Rotor inertia terms of B the model leaves out (nv, nv) [kg m^2, kg m or kg]: the
    coupling matrix B_c of :func:`scara.model.rotors.coupling_matrix` (its docstring derives
    it), which the plant adds with ``plant = { rotor_coupling = true }``.

    The rotor of motor i sits on link i-1 and spins k_ri times joint i about the joint's
    (vertical) axis; its kinetic energy ``1/2 I_mi w_mi^2`` adds ``I_mi v_i v_i^T`` to B, v_i
    the coefficients of its angular velocity about z. The model keeps only the diagonal
    ``k_ri^2 I_mi`` (Pinocchio's armature); the rest is returned: ``k_ri I_mi s_i s_j``
    between joint i and each revolute joint j < i (the coupling), and ``I_mi s_j s_k`` for
    revolute j, k < i (the rotor carried by its link). Constant in q: with parallel axes it
    adds no Coriolis term, and no gyroscopic one.

    Raises:
        InputError: a rotor whose carrier turns about an axis not parallel to its own.
    """
    return coupling_matrix(model)


def _num(x: Any) -> float | None:
    """A finite number (the first of a per-joint list), else None."""
    if isinstance(x, list | tuple) and x:
        x = x[0]  # a gain given per joint: the first (the study's are uniform)
    if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
        return None
    return float(x)


def _g(x: Any, digits: int = 4) -> str:
    """A number to ``digits`` significant digits ("0" below 1e-12; where the digits would
    take an exponent, 3 of them as :func:`scara.campaign.report.number` writes them:
    ``2.09 × 10⁵``), or :data:`MISSING`."""
    from scara.core.numbers import number

    x = _num(x)
    if x is None:
        return MISSING
    text = "0" if abs(x) < 1e-12 else f"{x:.{digits}g}"
    return number(x) if "e" in text else text


def _sub(d: Any, *keys: str) -> dict:
    """d[k1][k2]... where each is a dict, else {}."""
    for k in keys:
        d = d.get(k) if isinstance(d, dict) else None
    return d if isinstance(d, dict) else {}


def _run_gains(summary: dict, controller: str) -> dict:
    """The gains of the first control run of ``controller`` in the summary ({} if none)."""
    runs = [m for m in _sub(summary, "control").values() if isinstance(m, dict)]
    return next((_sub(m, "gains") for m in runs if m.get("controller") == controller), {})


def _kinematics(model: Robot) -> dict[str, str]:
    """det J_A [m^2], the planar w [m^2] and the seed's root (rows y, z, phi) at th2 = 45 deg
    and 0 (th4 = 0, d3 mid-range)."""
    from scara.model.manipulability import manipulability
    from scara.motion.clik.pseudoinverse import reduced_manipulability

    geo, d3 = kinematics.geometry(model), 0.5 * (model.q_lower[2] + model.q_upper[2])
    at = {"45": (0.0, math.pi / 4), "90": (math.pi / 2, math.pi / 4), "00": (0.0, 0.0)}
    q = {k: np.array([a, b, d3, 0.0]) for k, (a, b) in at.items()}
    return {"det45": _g(kinematics.jacobian_determinant(model, q["45"])),
            "det0": _g(kinematics.jacobian_determinant(model, q["00"])),
            "a1a2": _g(geo.a1 * geo.a2), "sin2": _g(math.sin(math.pi / 4) ** 2),
            "w45": _g(manipulability(model, q["45"])),
            **{f"wr{k}": _g(reduced_manipulability(model, q[k])) for k in at}}  # fmt: skip


def _path(trajectory) -> dict[str, str]:
    """The seed's arc against waypoints 6 and 7 [m, deg], its segment list against the
    path's, and the path's blends and windows [s]."""
    from scara.motion.trajectory import Arc
    from scara.views.text import md_text

    wp, prims, laws = trajectory.waypoints, trajectory.primitives, trajectory.laws
    v = {k: "(no waypoint 7 on this path)" for k in ("r6", "r7", "gap7")}
    c, ang = np.array(SEED_DATA["arc_center"]), SEED_DATA["arc_angle"]
    if len(wp) >= 7:  # the seed's arc: ang about c from waypoint 6
        rot = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
        end = c[:2] + rot @ (wp[5, :2] - c[:2])
        v.update(r6=_g(float(np.linalg.norm(wp[5, :3] - c))),
                 r7=_g(float(np.linalg.norm(wp[6, :3] - c))),
                 gap7=_g(float(np.linalg.norm(end - wp[6, :2]))))  # fmt: skip
    arcs = [f"{md_text(p.name)}: centre {np.round(p.center, 4).tolist()}, radius {_g(p.radius)} m, "
            f"sweep {_g(math.degrees(p.sweep))} deg {p.direction}"
            for p in prims if isinstance(p, Arc)]  # fmt: skip
    seed = [pr for s in SEED_DATA["segments"] for pr in zip(s[:-1], s[1:])]
    gaps = [(i + 1, i + 2) for i in range(len(prims)) if (i + 1, i + 2) not in seed]
    length = lambda a, b: _g(float(np.linalg.norm(wp[b - 1, :3] - wp[a - 1, :3])))  # noqa: E731
    twice = [f"{a}->{b}" for a, b in sorted(set(seed)) if seed.count((a, b)) > 1]
    dur, bl = np.array([w.t1 - w.t0 for w in laws]), trajectory.blended
    v.update(seed_deg=_g(math.degrees(ang)), arc="; ".join(arcs) or "no arc",
             n_seg=str(len(prims)), gaps=", ".join(f"{a}->{b}" for a, b in gaps) or "none",
             gap_len=", ".join(f"{a}->{b}: {length(a, b)} m" for a, b in gaps) or "none",
             twice=", ".join(twice) or "no segment", via=str([k + 1 for k in bl]),
             overlap=", ".join(_g(laws[k - 1].t1 - laws[k].t0, 3) for k in bl) or "none",
             across=", ".join(f"{k}->{k + 2}: {_g(laws[k].t1 - laws[k - 1].t0, 3)} s" for k in bl)
             or "no blend", n_win=str(len(dur)), t_min=_g(dur.min(), 3),
             t_max=_g(dur.max(), 3), t_all=_g(trajectory.duration, 3))  # fmt: skip
    return v


def _model(model: Robot, summary: dict) -> dict[str, str]:
    """Parameter counts, the robust controller's H and Q (the summary's gains, else the
    seed's KP, KD and p = 1), and the rotor coupling against B at q = 0 (clipped to the
    limits) [kg m^2, kg m]."""
    from scara.motion.control.robust import RobustController

    n_base = _sub(summary, "dynamics").get("n_base_parameters")
    if not isinstance(n_base, int):
        n_base = dynamics.base_parameters(model).rank
    kp, kd, p = (_num(_run_gains(summary, "robust").get(k)) for k in ("KP", "KD", "P"))
    ctrl = RobustController(model, kp or SEED_DATA["kp"], kd or SEED_DATA["kd"], p=p or 1.0)
    m = ctrl.H.shape[0]
    seed_h = np.block([[np.zeros((m // 2, m // 2)), np.eye(m // 2)], [np.zeros((m // 2, m))]])

    def lyap(H: np.ndarray) -> str:  # vec(H^T Q + Q H) = (I kron H^T + H^T kron I) vec(Q)
        L = np.kron(np.eye(m), H.T) + np.kron(H.T, np.eye(m))
        return _g(np.linalg.svd(L, compute_uv=False)[-1], 3)

    dB = rotor_coupling(model)
    B = dynamics.mass_matrix(model, np.clip(np.zeros(model.nq), model.q_lower, model.q_upper))
    eig = sorted({round(float(e.real), 4) for e in np.linalg.eigvals(ctrl.H)})
    return {"n_par": str(len(dynamics.parameters(model))), "n_base": str(n_base),
            "seed_n_par": str(SEED_DATA["n_parameters"]), "seed_via": _g(SEED_DATA["via_s"]),
            "lyap_seed": lyap(seed_h), "lyap": lyap(ctrl.H), "eig": str(eig), "p": _g(p),
            "p_used": _g(ctrl.P[0, 0]), "q21": _g(ctrl.Q21[0, 0], 3),
            "q22": _g(ctrl.Q22[0, 0], 3), "b14": _g(B[0, 3], 2), "db14": _g(dB[0, 3], 3),
            "pct44": _g(100 * abs(dB[0, 3]) / B[3, 3], 2), "db12": _g(dB[0, 1], 3),
            "b12": _g(B[0, 1], 3), "db13": _g(dB[0, 2], 3)}  # fmt: skip


def _gains(summary: dict) -> dict[str, str]:
    """The choices the seed leaves open, as the summary records them: the adaptive lag [s],
    k0 and what it does, the operational-space gains and their closed-loop poles [1/s]."""
    ag, og = _run_gains(summary, "adaptive"), _run_gains(summary, "operational_space")
    gamma, kd = _num(ag.get("K_pi_inv")), _num(ag.get("KD"))
    fv = _sub(summary, "dynamics").get("viscous_friction")
    fv3 = float(fv[2]) if isinstance(fv, list) and len(fv) > 2 else 0.0  # the quill's F_v
    ps, inv = _sub(summary, "clik", "pseudoinverse"), _sub(summary, "clik", "inverse")
    kp, kd_os, ki = (_num(og.get(k)) for k in ("KP", "KD", "KI"))
    roots = None if None in (kp, kd_os, ki) else np.roots([1.0, kd_os, kp, ki])
    lim, drift = ps.get("joint_limit_samples"), _g(ps.get("max_relaxed_x_deviation_m"), 3)
    counted = isinstance(lim, list) and all(isinstance(c, int) for c in lim)
    dt = _num(_sub(summary, "study").get("dt"))
    return {"gamma": _g(gamma), "k0": _g(_sub(ps, "gains").get("k0")),
            "dt": f"{_g(dt * 1e3)} ms" if dt else MISSING,
            "lag": f"{_g((kd + fv3) / (2 * gamma * GRAVITY**2), 3)} s"
            if gamma and kd else MISSING,
            "w_inv": _g(inv.get("mean_manipulability_reduced"), 3),
            "w_ps": _g(ps.get("mean_manipulability_reduced"), 3),
            "x_drift": drift if drift == MISSING else f"{drift} m",
            "limits": f"{sum(lim)} of {_g(ps.get('n_samples'), 9)}" if counted else MISSING,
            **{f"os_{k.lower()}": _g(og.get(k)) for k in ("KP", "KD", "KI")},
            "poles": MISSING if roots is None else
            str(sorted({round(float(r.real), 2) for r in roots}))}  # fmt: skip


def values(model: Robot, trajectory, summary: dict) -> dict[str, str]:
    """The fields of :data:`TEXT`, formatted (see the helpers' docstrings for each)."""
    return {**_kinematics(model), **_path(trajectory), **_model(model, summary), **_gains(summary)}


def rows(model: Robot, trajectory, summary: dict) -> list[Deviation]:
    """One :class:`Deviation` per place the toolkit departs from the seed, numbers filled in."""
    v = values(model, trajectory, summary if isinstance(summary, dict) else {})
    return [Deviation(k, t[0], SEED[k], *(s.format(**v) for s in t[1:])) for k, t in TEXT.items()]


#: the rows about the seed's path: they apply only where the study's path is the seed's
PATH_ROWS = ("arc", "segments", "via_times", "time_split")


def is_seed_path(trajectory) -> bool:
    """True when ``trajectory`` has the seed path's waypoints (``scenarios/seed_path.toml``,
    to 1e-9 m and rad): the premise of the rows in :data:`PATH_ROWS`."""
    from scara.data import SEED_PATH
    from scara.data import path as data_path
    from scara.motion.trajectory import load

    seed = load(data_path(SEED_PATH)).waypoints
    wp = np.asarray(trajectory.waypoints, dtype=float)
    return wp.shape == seed.shape and bool(np.allclose(wp, seed, rtol=0.0, atol=1e-9))


def applicable(model: Robot, trajectory, summary: dict) -> tuple[list[Deviation], list[str]]:
    """(the rows whose premise holds, the keys left out): the path's rows only on the seed
    path (:func:`is_seed_path`), and no row whose numbers need a run or a section this
    summary does not have (a controller or CLIK scheme the study did not run)."""
    seed_path = is_seed_path(trajectory)
    kept, left = [], []
    for r in rows(model, trajectory, summary):
        ok = (seed_path or r.key not in PATH_ROWS) and MISSING not in r.toolkit + r.number
        (kept if ok else left).append(r if ok else r.key)
    return kept, left


def section(model: Robot, trajectory, summary: dict) -> list[str]:
    """Markdown lines of the report section "## Deviations from the seed": the table of the
    rows that apply (:func:`applicable`: key, topic, what the seed says, what the toolkit
    does, why, the number), and which rows were left out and why."""
    kept, left = applicable(model, trajectory, summary)
    out = [
        "## Deviations from the seed",
        "",
        "Where the toolkit departs from the seed report, why, and the number that shows it "
        "(computed from the model, the path and this study's summary).",
        "",
    ]
    if left:
        path = [k for k in left if k in PATH_ROWS]
        other = [k for k in left if k not in PATH_ROWS]
        why = []
        if path:
            why.append(f"{', '.join(f'`{k}`' for k in path)} (this study's path is not the seed's)")
        if other:
            why.append(
                f"{', '.join(f'`{k}`' for k in other)} (this study has no run they describe)"
            )
        out += [f"Left out, their premise does not hold here: {'; '.join(why)}.", ""]
    if not kept:
        return out
    out += [
        "| key | topic | the seed says | the toolkit | why | number |",
        "|---|---|---|---|---|---|",
    ]
    for r in kept:
        cells = [f"`{r.key}`", *r[1:]]
        out.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return out + [""]
