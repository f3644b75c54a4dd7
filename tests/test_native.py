"""The shim's model is the Python model: Pinocchio's algorithms through the compiled shim
(scara.model.native) against the same algorithms through Pinocchio's Python bindings, at
1,000 random states, to 1e-12 relative (each array against its own scale)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import scara
from scara.model.native import NativeModel, calls

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
RTOL = 1e-12
N_STATES = 1000


def close(a, b, what):
    """|a - b| <= RTOL * max(1, max |b|), elementwise, with the array's own scale."""
    scale = max(1.0, float(np.max(np.abs(b))))
    err = float(np.max(np.abs(np.asarray(a) - np.asarray(b))))
    assert err <= RTOL * scale, f"{what}: {err:.3g} against {RTOL * scale:.3g}"


def states(model, rng, n):
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi)
    for _ in range(n):
        q = pin.randomConfiguration(model, lo, hi)
        yield q, *rng.normal(size=(3, model.nv)) * [[2.0], [3.0], [20.0]]


def compare(robot, rng, n):
    model = robot.model
    data = model.createData()
    native = NativeModel(robot)
    nat, h, nv, fid = native.nat, native.h, model.nv, robot.ee_frame_id
    out, B, M = np.empty(nv), np.empty((nv, nv)), np.empty((4, 4))
    Y = np.empty((nv, 10 * (model.njoints - 1)))
    J, dJ = np.empty((6, nv)), np.empty((6, nv))
    for q, v, a, tau in states(model, rng, n):
        calls.aba(nat, h, q, v, tau, out)
        close(out, pin.aba(model, data, q, v, tau, pin.Convention.WORLD), "ABA")
        calls.frame_placement(nat, h, M)
        pin.updateFramePlacement(model, data, fid)
        close(M, data.oMf[fid].homogeneous, "placement after ABA")
        calls.rnea(nat, h, q, v, a, out)
        close(out, pin.rnea(model, data, q, v, a), "RNEA")
        calls.nle(nat, h, q, v, out)
        close(out, pin.nonLinearEffects(model, data, q, v), "nonlinear effects")
        calls.gravity(nat, h, q, out)
        close(out, pin.computeGeneralizedGravity(model, data, q), "gravity")
        calls.crba(nat, h, q, B)
        upper = np.triu_indices(nv)
        close(B[upper], pin.crba(model, data, q)[upper], "B (CRBA, upper triangle)")
        calls.regressor(nat, h, q, v, a, Y)
        close(Y, pin.computeJointTorqueRegressor(model, data, q, v, a), "regressor")
        calls.placement(nat, h, q, M)
        pin.framesForwardKinematics(model, data, q)
        close(M, data.oMf[fid].homogeneous, "placement")
        calls.frame_jacobians(nat, h, q, v, J, dJ, M)
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        close(J, pin.getFrameJacobian(model, data, fid, LWA), "frame Jacobian")
        close(dJ, pin.getFrameJacobianTimeVariation(model, data, fid, LWA), "its time variation")
        close(M, data.oMf[fid].homogeneous, "placement with the Jacobians")
        calls.frame_jacobian(nat, h, q, J, M)
        close(J, pin.computeFrameJacobian(model, data, q, fid, LWA), "computeFrameJacobian")
        close(M, data.oMf[fid].homogeneous, "placement with computeFrameJacobian")


def test_the_shim_is_the_python_model_on_the_reference_arm_with_a_payload():
    compare(scara.load_robot(payload=3.0), np.random.default_rng(1), N_STATES)


def test_the_shim_is_model_driven_another_arm_from_example_robot_data():
    from scara.urdf import example_robot_urdf

    urdf = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    robot = scara.load_robot(urdf, ee_frame="tool0", strict=False)
    compare(robot, np.random.default_rng(2), 200)


def test_the_native_model_keeps_an_edited_model():
    """A model changed in Python before the handle is made (a perturbed plant) is the one
    the shim computes with: B differs from the unedited model's exactly as Python's does."""
    robot = scara.load_robot()
    edited = scara.load_robot()
    edited.model.inertias[2].mass *= 1.5
    q = np.array([0.3, -0.7, 0.1, 0.2])
    B = [np.empty((4, 4)) for _ in range(2)]
    for r, out in zip((robot, edited), B):
        native = NativeModel(r)
        calls.crba(native.nat, native.h, q, out)
    upper = np.triu_indices(4)
    for r, out in zip((robot, edited), B):
        close(out[upper], pin.crba(r.model, r.model.createData(), q)[upper], "B")
    assert abs(B[1][0, 0] - B[0][0, 0]) > 1e-3  # the edit shows


def test_a_missing_compiler_is_one_line_naming_the_fix(monkeypatch, tmp_path) -> None:
    """No shim in the cache and no C++ compiler: one line with the install command (not a
    crash inside the build)."""
    from scara.errors import NativeBuildError

    from scara.model.native import build

    monkeypatch.setattr(build, "_loaded", None)
    monkeypatch.setenv("SCARA_NATIVE_CACHE", str(tmp_path))
    monkeypatch.delenv("CXX", raising=False)
    monkeypatch.setattr(build.shutil, "which", lambda name: None)
    with pytest.raises(NativeBuildError) as info:
        NativeModel(scara.load_robot())
    message = str(info.value)
    assert "\n" not in message and "apt-get install g++" in message
    assert not list(tmp_path.iterdir())  # nothing half-built


def test_a_shim_built_for_another_pinocchio_is_refused_naming_the_file(monkeypatch) -> None:
    """A library whose compiled-in Pinocchio version is not the imported pin's (pin upgraded
    under a kept file): one line naming the file to delete, never a call into it."""
    from scara.errors import NativeBuildError

    from scara.model.native import build

    path = build.library_path()  # the real one, built for the installed pin
    monkeypatch.setattr(build, "_loaded", None)
    monkeypatch.setattr(build, "library_path", lambda: path)
    monkeypatch.setattr(build.pin, "__version__", "0.0.1")
    with pytest.raises(NativeBuildError) as info:
        build.library()
    message = str(info.value)
    assert "\n" not in message and "pin 0.0.1" in message and f"delete {path}" in message
