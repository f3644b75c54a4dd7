"""The C++ reference loop of benchmarks/run.py (cpp_loop.cpp), built against the imported
Pinocchio as the shim is (scara.model.native.build) and run through ctypes."""

from __future__ import annotations

import ctypes
import hashlib
import subprocess
from pathlib import Path

import numpy as np

from scara.model.native import build

SOURCE = Path(__file__).with_name("cpp_loop.cpp")
LAWS = {"robust": 0, "computed_torque": 0, "pd_gravity": 1, "adaptive": 2, "operational_space": 3}
_lib = None


def library() -> ctypes.CDLL:
    global _lib
    if _lib is None:
        cxx = build.compiler()
        tag = hashlib.sha256(SOURCE.read_bytes() + build.library_path().name.encode()).hexdigest()
        out = build.cache_dir() / f"libscara_bench-{tag[:16]}.so"
        if not out.is_file():
            print(f"building the C++ reference loop into {out} (a minute or two)", flush=True)
            subprocess.run(build.command(cxx, out, SOURCE), check=True)
        _lib = ctypes.CDLL(str(out))
        _lib.bench_run.restype = ctypes.c_double
    return _lib


def _p(a: np.ndarray):
    return np.ascontiguousarray(a, dtype=np.float64).ctypes.data_as(ctypes.c_void_p)


def law_numbers(ctrl) -> np.ndarray:
    """The numbers cpp_loop.cpp's law reads, from a prepared controller of the package."""
    if ctrl.name in ("robust", "computed_torque"):
        rho = getattr(ctrl, "rho", 0.0)
        eps = getattr(ctrl, "eps", 1.0)
        DtQ = getattr(ctrl, "DtQ", np.zeros((4, 8)))
        return np.concatenate([ctrl.kp, ctrl.kd, [rho, eps], np.ravel(DtQ)])
    if ctrl.name == "pd_gravity":
        return np.concatenate([ctrl.kp, ctrl.kd])
    if ctrl.name == "operational_space":
        c = ctrl._constants[0]
        return np.concatenate([np.ravel(c["KP"]), np.ravel(c["KD"]), c["KI"], c["heading"],
                               [c["a1a2"], c["sin_min"]], ctrl._W[3]])  # fmt: skip
    return np.concatenate([ctrl.lam, ctrl.kd, ctrl.dt * ctrl.gamma, ctrl.pi0])


def run(plant, model, ctrl, n: int, dt: float):
    """Seconds of the C++ loop for n steps of ``ctrl``'s law (prepared on the reference),
    and its logged positions (n, nv)."""
    lib = library()
    nv = plant.model.nv
    if ctrl.name == "operational_space":
        R = np.hstack([ctrl.x_d, ctrl.xdot_d, ctrl.xddot_d])[:n]  # the law's pose reference
    else:
        R = np.hstack([ctrl.q_d, ctrl.dq_d, ctrl.ddq_d])[:n]
    S0 = np.concatenate(ctrl.initial_state())
    Q, H = np.zeros((n, nv)), np.zeros((n, 16))
    keep = [plant.model.saveToString().encode(), model.model.saveToString().encode()]
    fv_model = model.viscous_friction
    seconds = lib.bench_run(
        ctypes.c_char_p(keep[0]), ctypes.c_char_p(keep[1]), ctypes.c_long(plant.ee_frame_id),
        ctypes.c_int(LAWS[ctrl.name]), ctypes.c_int(n), ctypes.c_double(dt), _p(R),
        _p(S0), _p(law_numbers(ctrl)), _p(fv_model), _p(plant.viscous_friction),
        _p(plant.coulomb_friction), _p(plant.effort_limit), Q.ctypes.data_as(ctypes.c_void_p),
        H.ctypes.data_as(ctypes.c_void_p),
    )  # fmt: skip
    if seconds < 0:
        raise RuntimeError(f"the C++ loop stopped at step {int(-1 - seconds)}: J_A singular")
    return seconds, Q
