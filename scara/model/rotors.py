"""The rotors' inertial coupling: what the motors add to B(q) beyond Pinocchio's armature.

Pinocchio (4.1) keeps a motor only as ``model.armature``, ``k_r^2 I_m`` added to the diagonal
of B(q) by CRBA and ABA; its ``rotorInertia`` and ``rotorGearRatio`` are stored (the SRDF
reader fills them and adds ``I_m k_r^2`` to the armature) but no algorithm reads them. Drake's
``JointActuator`` (rotor inertia, gear ratio) adds the same reflected inertia to the diagonal
only. The coupling is derived here, from the model's joint axes and Jacobians.

Derivation (Siciliano et al. 2009, sec. 7.1.1). The rotor of motor i sits on the body carried
by joint i's parent joint p(i) (on the base when p(i) is the universe) and spins k_r,i times
joint i about joint i's axis z_i (a unit vector in the world frame). Its angular velocity is

    w_mi = J_w,p(i)(q) dq + k_r,i z_i dq_i = (J_w,p(i) + k_r,i z_i e_i^T) dq,

J_w,p(i) the rotational rows of the parent's world Jacobian. The URDF gives the rotor only as
I_m (its inertia about its spin axis), so its inertia tensor is ``I_m z_i z_i^T`` and its
kinetic energy ``1/2 w_mi^T I_m z_i z_i^T w_mi = 1/2 I_m,i (r_i dq + k_r,i dq_i)^2`` with the
row ``r_i = z_i^T J_w,p(i)`` (1 x nv). It adds ``I_m,i (r_i + k_r,i e_i^T)^T (r_i + k_r,i
e_i^T)`` to B(q); the armature already holds ``k_r,i^2 I_m,i e_i e_i^T``, so the rest is

    B_c = sum_i I_m,i [ r_i^T r_i + k_r,i (r_i^T e_i^T + e_i r_i) ].

When every revolute joint that turns rotor i's carrier has its axis parallel to z_i (a SCARA:
all four axes vertical), r_i holds the constants s_j s_i = +-1 (s the axes' directions) for
those joints and 0 elsewhere: B_c is constant, so it adds no Coriolis or centrifugal term, and
the rotor's spin is parallel to its carrier's angular velocity, so no gyroscopic torque
``w_p x (I_m k_r dq_i z_i)`` either. On the reference arm (axes along world z: +1, +1, -1,
-1; rotor 2 on link 1, rotors 3 and 4 on link 2) that gives B14 = B24 = -k_r4 I_m4 =
-0.025 kg m^2 (joint 4's axis points down, against joints 1 and 2), B12 = k_r2 I_m2 + I_m3 +
I_m4, B13 = B23 = -k_r3 I_m3 (the screw's rotor turning about joint 3's axis as d3 grows), and
the carried rotors' I_m on B11, B12, B22 (robots/scara/README.md has the table).

An arm whose rotor rides on a carrier that turns about another axis has a B_c that varies
with q, with Coriolis and gyroscopic terms this module does not model: :func:`coupling_matrix`
refuses it in one line.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from scara.core.errors import InputError
from scara.model.robot import Robot

#: |z_i x z_j| above which two joint axes count as not parallel
PARALLEL_TOL = 1e-9


def joint_axes(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(nv, 3) each joint's axis in the world frame at q (the angular part of its column of
    the world Jacobian for a revolute joint, the linear part for a prismatic one)."""
    model, data = robot.model, robot.model.createData()
    J = pin.computeJointJacobians(model, data, q)
    kinds = robot.joint_kind_array()
    return np.array([J[3:, i] if kinds[i] == "R" else J[:3, i] for i in range(model.nv)])


def coupling_matrix(robot: Robot) -> np.ndarray:
    """B_c (nv, nv) [kg m^2, kg m or kg]: the rotors' inertia beyond the armature (see the
    module docstring), from the model's joint axes and the world Jacobians of each rotor's
    carrier, at the neutral configuration (B_c is constant on the arms accepted here).

    Raises:
        InputError: a joint with other than one degree of freedom, or a rotor (I_m > 0) on a
            carrier turned by a joint whose axis is not parallel to the rotor's: there B_c
            varies with q and carries gyroscopic torques, which the plant does not model.
    """
    model = robot.model
    nv = model.nv
    for j in range(1, model.njoints):
        if model.joints[j].nv != 1:
            raise InputError(
                f"rotor coupling: joint {model.names[j]!r} has {model.joints[j].nv} degrees of "
                "freedom; the rotor model needs one per joint"
            )
    q = np.clip(pin.neutral(model), robot.q_lower, robot.q_upper)
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    axes = joint_axes(robot, q)
    kinds = robot.joint_kind_array()
    kr = np.asarray(robot.gear_ratio, dtype=float)
    im = np.asarray(robot.rotor_inertia, dtype=float)
    Bc = np.zeros((nv, nv))
    for i in range(nv):
        joint = i + 1  # Pinocchio's joint index of the joint at velocity index i
        parent = model.parents[joint]
        Jw = np.zeros((3, nv))
        if parent > 0:
            Jw = pin.getJointJacobian(model, data, parent, pin.ReferenceFrame.WORLD)[3:]
        if im[i] == 0.0:
            continue
        z = axes[i]
        for j in range(nv):
            if (
                kinds[j] == "R"
                and np.any(Jw[:, j])
                and np.linalg.norm(np.cross(z, axes[j])) > PARALLEL_TOL
            ):
                raise InputError(
                    f"rotor coupling: the rotor of joint {model.names[joint]!r} turns with joint "
                    f"{model.names[j + 1]!r}, whose axis is not parallel to its own; its "
                    "coupling would vary with q and carry gyroscopic torques, which the plant "
                    "does not model (only arms with parallel revolute axes, e.g. a SCARA)"
                )
        r = z @ Jw  # (nv,) the carrier's angular velocity about z_i per joint velocity
        e = np.zeros(nv)
        e[i] = 1.0
        Bc += im[i] * (np.outer(r, r) + kr[i] * (np.outer(r, e) + np.outer(e, r)))
    return Bc
