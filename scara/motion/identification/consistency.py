"""Physical consistency of identified base parameters, the full parameter set closest to the
nominal URDF that reproduces them, and its URDF.

A base parameter is a combination of standard parameters; what physics asks of the standard
ones (Wensing, Kim and Slotine 2017: a body's 10 inertial parameters are physical exactly
when its pseudo-inertia ``J = [[tr(I)/2 1 - I, h], [h^T, m]]`` is positive semidefinite;
armatures and friction coefficients are >= 0) says something about a base parameter only
where the combination allows it. :func:`checks` tests what the combinations determine
(a base parameter made of masses alone, of armatures and rotor-side terms, of friction
alone, must be > 0 or >= 0), and :func:`reconstruct` answers the whole question: it looks for
a full parameter vector ``pi`` closest to the nominal one (in relative terms) with
``P pi = theta`` (the identified base parameters) and every body's pseudo-inertia positive
definite (SciPy's SLSQP, started from the nominal parameters); if one exists, the estimate
is physically consistent. :func:`write_urdf` writes it as a URDF the toolkit loads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.optimize import minimize

from scara.core.errors import InputError
from scara.model import dynamics as dyn
from scara.model.robot import Robot

PSEUDO_INERTIA_MIN = 1e-9  # smallest eigenvalue of a pseudo-inertia accepted as definite


def projection(basis: dyn.BaseParameters) -> np.ndarray:
    """P (rank, n_par): ``theta = P pi`` (``pi[independent] + beta pi[dependent]``; the
    transpose of :func:`scara.estimates.base_map`)."""
    from scara.model.estimates import base_map

    return base_map(basis).T


def pseudo_inertia(p: np.ndarray) -> np.ndarray:
    """J (4, 4) of one body's ``[m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]``."""
    m, h = p[0], p[1:4]
    I = np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(I) * np.eye(3) - I
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


@dataclass
class Check:
    """One feasibility check: what, on which base parameter, and whether it holds."""

    what: str
    parameter: str
    value: float
    holds: bool

    def to_dict(self) -> dict[str, object]:
        return {"check": self.what, "parameter": self.parameter, "value": self.value,
                "holds": self.holds}  # fmt: skip


def checks(robot: Robot, basis: dyn.BaseParameters, theta: np.ndarray, names: list[str],
           coulomb: np.ndarray | None = None) -> list[Check]:  # fmt: skip
    """The sign checks the base combinations determine (see the module docstring)."""
    std = dyn.parameter_names(robot)
    P = projection(basis)
    out = []
    for i in range(basis.rank):
        used = [(std[k], P[i, k]) for k in np.flatnonzero(P[i])]
        kinds = {n.split(".")[1] for n, _ in used}
        positive = all(c > 0 for _, c in used)
        if kinds <= {"m"} and positive:
            what = "a sum of masses > 0"
        elif kinds <= {"Fv"}:
            what = "viscous friction >= 0"
        elif kinds <= {"armature", "Ixx", "Iyy", "Izz", "m"} and positive:
            what = "a sum of moments of inertia and masses > 0"
        else:
            continue
        holds = theta[i] > 0 if ">" in what and ">=" not in what else theta[i] >= 0
        out.append(Check(what, names[i], float(theta[i]), bool(holds)))
    if coulomb is not None:
        for j, v in zip(robot.joint_names, coulomb):
            out.append(Check("Coulomb friction >= 0", f"{j}.Fc", float(v), bool(v >= 0)))
    return out


@dataclass
class Reconstruction:
    """A full parameter vector reproducing the identified base parameters.

    Attributes:
        pi: (n_par,) the parameters (``scara.dynamics.parameters`` order).
        base_residual: max |P pi - theta| / max(|theta|, 1) over the base parameters.
        min_eigenvalue: per body, the smallest eigenvalue of its own link's pseudo-inertia.
        consistent: every pseudo-inertia positive definite, armatures and friction >= 0,
            and the base parameters reproduced (to 1e-6).
        change: per standard parameter, (pi - nominal) / scale (scale: |nominal|, or the
            body's mass times 1 m or 1 m^2 where the nominal is 0).
        message: the optimiser's.
    """

    pi: np.ndarray
    base_residual: float
    min_eigenvalue: list[float]
    consistent: bool
    change: np.ndarray
    message: str


def fixed_parts(robot: Robot, doc=None) -> np.ndarray:
    """(nb, 10): per body, the nominal parameters of what is fixed to it besides its own
    link (the motors of the next joints, the flange), from the URDF (``doc``: yourdfpy's
    description of it, already read and checked; else it is read here)."""
    if doc is None:
        from scara.model.urdf import parse_urdf

        _, doc = parse_urdf(Path(robot.urdf_path), strict=False)
    links = {ln.name: ln for ln in doc.links}
    child = {j.name: j.child for j in doc.joints}
    m = robot.model
    out = np.zeros((m.njoints - 1, 10))
    for j in range(1, m.njoints):
        total = m.inertias[j].toDynamicParameters()
        link = links[child[m.names[j]]]
        own = np.zeros(10)
        if link.inertial is not None:
            own = _link_inertia(link.inertial).toDynamicParameters()
        out[j - 1] = total - own
    if robot.payload > 0:  # the payload is the plant's, not the arm's
        from scara.model.robot import payload_inertia

        jid, I = payload_inertia(robot.model, robot.ee_frame_id, robot.payload)
        out[jid - 1] -= I.toDynamicParameters()
    return out


def _num(v: float) -> str:
    return repr(float(v))


def _link_inertia(inertial) -> pin.Inertia:
    T = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin)
    R, c = T[:3, :3], T[:3, 3]
    return pin.Inertia(float(inertial.mass), c, R @ np.asarray(inertial.inertia) @ R.T)


def reconstruct(robot: Robot, basis: dyn.BaseParameters, theta: np.ndarray,
                max_iterations: int = 300) -> Reconstruction:  # fmt: skip
    """The parameters closest to ``robot``'s (nominal) with ``P pi = theta`` and each link
    physical (see the module docstring)."""
    nb = robot.model.njoints - 1
    nominal = dyn.parameters(robot)
    if robot.payload > 0:
        raise InputError("reconstruct wants the nominal arm without a payload")
    fixed = fixed_parts(robot)
    P = projection(basis)
    theta = np.asarray(theta, dtype=float)
    scale = np.abs(nominal).copy()
    for b in range(nb):
        mass = max(nominal[10 * b], 1e-3)
        s = scale[10 * b : 10 * b + 10]
        s[1:4] = np.where(s[1:4] > 0, s[1:4], mass * 0.1)
        s[4:] = np.where(s[4:] > 0, s[4:], mass * 0.01)
    tail = scale[10 * nb :]
    tail[:] = np.where(tail > 0, tail, 1e-3)

    def own(pi: np.ndarray, b: int) -> np.ndarray:
        return pi[10 * b : 10 * b + 10] - fixed[b]

    def eig(pi: np.ndarray) -> np.ndarray:
        return np.array([np.linalg.eigvalsh(pseudo_inertia(own(pi, b)))[0] for b in range(nb)])

    x0 = np.zeros_like(nominal)  # x = (pi - nominal) / scale
    Ps = P * scale
    rhs = theta - P @ nominal
    cons = [
        {"type": "eq", "fun": lambda x: Ps @ x - rhs, "jac": lambda x: Ps},
        {"type": "ineq", "fun": lambda x: eig(nominal + scale * x) - PSEUDO_INERTIA_MIN},
    ]
    lower = np.full(nominal.size, -np.inf)
    lower[10 * nb :] = -nominal[10 * nb :] / scale[10 * nb :]  # armature, F_v >= 0
    bounds = list(zip(lower, [np.inf] * nominal.size))
    res = minimize(lambda x: 0.5 * float(x @ x), x0, jac=lambda x: x, method="SLSQP",
                   constraints=cons, bounds=bounds,
                   options={"maxiter": max_iterations, "ftol": 1e-14})  # fmt: skip
    pi = nominal + scale * res.x
    resid = float(np.max(np.abs(P @ pi - theta) / np.maximum(np.abs(theta), 1.0)))
    mins = eig(pi)
    ok = bool(resid < 1e-6 and np.all(mins > 0) and np.all(pi[10 * nb :] >= -1e-12))
    return Reconstruction(pi, resid, mins.tolist(), ok, res.x, str(res.message))


def write_urdf(robot: Robot, pi: np.ndarray, out: str | Path,
               coulomb: np.ndarray | None = None, header: str = "") -> Path:  # fmt: skip
    """Write ``robot``'s URDF with the parameters ``pi``: each joint's child link gets its
    body's parameters less what is fixed to it (:func:`fixed_parts`), each transmission
    ``rotorInertia = armature / k_r^2`` and ``viscousFriction = F_v / k_r^2``, each joint
    ``<dynamics friction>`` the Coulomb friction if given. Returns the path."""
    from lxml import etree

    from scara.model.urdf import read_checked_urdf

    src = Path(robot.urdf_path)
    checked = read_checked_urdf(src, strict=False)  # one read, one check, one parse each
    doc, root = checked.doc, checked.text_root()  # root: this call's own, edited below
    m = robot.model
    nb, nv = m.njoints - 1, m.nv
    fixed = fixed_parts(robot, doc)
    child = {j.name: j.child for j in doc.joints}
    links = {el.get("name"): el for el in root.findall("link")}
    joints = {el.get("name"): el for el in root.findall("joint")}
    for b in range(nb):
        name = m.names[b + 1]
        p = pi[10 * b : 10 * b + 10] - fixed[b]
        mass = float(p[0])
        c = p[1:4] / mass
        I_o = np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])
        I_c = I_o - mass * (float(c @ c) * np.eye(3) - np.outer(c, c))
        link = links[child[name]]
        for old in link.findall("inertial"):
            link.remove(old)
        inertial = etree.Element("inertial")
        etree.SubElement(inertial, "origin", xyz=" ".join(_num(v) for v in c),
                         rpy="0 0 0")  # fmt: skip
        etree.SubElement(inertial, "mass", value=_num(mass))
        etree.SubElement(inertial, "inertia", ixx=_num(I_c[0, 0]), ixy=_num(I_c[0, 1]),
                         ixz=_num(I_c[0, 2]), iyy=_num(I_c[1, 1]), iyz=_num(I_c[1, 2]),
                         izz=_num(I_c[2, 2]))  # fmt: skip
        link.insert(0, inertial)
        if coulomb is not None:
            dyn_el = joints[name].find("dynamics")
            if dyn_el is None:
                dyn_el = etree.SubElement(joints[name], "dynamics")
            dyn_el.set("friction", repr(float(max(coulomb[b], 0.0))))
            if dyn_el.get("damping") is not None:
                dyn_el.set("damping", repr(float(pi[10 * nb + nv + b])))
    k_r = robot.gear_ratio
    for tr in root.findall("transmission"):
        jname = tr.find("joint").get("name")
        i = robot.joint_names.index(jname)
        act = tr.find("actuator")
        act.find("rotorInertia").text = repr(float(pi[10 * nb + i] / k_r[i] ** 2))
        act.find("viscousFriction").text = repr(float(pi[10 * nb + nv + i] / k_r[i] ** 2))
    out = Path(out)
    if header:
        root.insert(0, etree.Comment(header))
    flat = etree.tostring(root, encoding="utf-8")
    tidy = etree.fromstring(flat, etree.XMLParser(remove_blank_text=True))
    out.write_bytes(etree.tostring(tidy, pretty_print=True, xml_declaration=True, encoding="utf-8"))
    return out
