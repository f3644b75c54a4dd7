"""The closed loop, compiled: the plant's step and the run of a law over many steps.

:func:`plant_step` is the plant's one control step, written once: the commanded torque held
(saturation, rate limit), RK4 with ``substeps`` steps of ``dt / substeps`` on
``ddq = ABA(q, dq, tau - friction(dq) + tau_stop(q, dq))`` with Pinocchio's ABA (through
the shim, :mod:`scara.model.native`), the end-effector placement logged at Q[k]. The
simulator calls it from :func:`run_law` for a controller with a compiled law (no Python
between two steps) and from Python, once per control step, for a controller of the user's
written in Python.

A compiled law has the signature ``law(k, q, dq, tau, ctx) -> int``: the torque at step k
for the measured (q, dq) written into ``tau``, ``ctx`` a tuple of the law's arrays and
numbers (its reference, gains, workspaces, logs, its model's handle); 0 when all is well,
another code for the controller to explain (:meth:`scara.control.Controller.law_error`).
:func:`run_law` takes the law as a first-class function (its type is the law's signature,
so the loop is compiled and cached once per kind of ``ctx``).
"""

from __future__ import annotations

from numba import njit, types

from scara.core.kernels import (
    PLANT_ROWS,
    ledger,
    net_torque,
    plant_hold,
    plant_stage,
    plant_update,
    state_ok,
)
from scara.model.native.calls import aba, crba, frame_placement
from scara.motion.sensors import sense
from scara.motion.stiction import catch, hold, stick_start

_Q, _DQ, _TN, _Q2, _V2, _Q3, _V3, _Q4, _V4 = (
    PLANT_ROWS.index(r) for r in ("q", "dq", "tau_net", "q2", "v2", "q3", "v3", "q4", "v4")
)
#: steps between two returns of :func:`run_law` to Python (signals, the progress bar)
CHUNK = 2000
#: what :func:`run_law` returns as its second value
DONE, CHECK_FAILED, LAW_FAILED = 0, 1, 2


@njit(cache=True)
def plant_step(nat, h, S, A, tau, TT, k, Q, DQ, DDQ, H, substeps, hh, hs, h6, last, W, B, sticky):
    """One control step k of the plant in the workspace S (rows PLANT_ROWS) from the
    commanded torque tau: held (TT[1, k] commanded, TT[0, k] applied), the placement at Q[k]
    into H[k], the acceleration at Q[k] into DDQ[k], and (unless ``last``) RK4 to Q[k + 1],
    DQ[k + 1], its work in the energy ledger (:func:`scara.core.kernels.ledger`). A: (nv,)
    scratch for ABA's result. hh, hs, h6: h / 2, h, h / 6 with h = dt / substeps. ``sticky``:
    some joint has static friction (:mod:`scara.motion.stiction`, scratch W and B)."""
    plant_hold(S, tau, TT, k)
    if sticky:
        stick_start(nat, h, S, A, W)
    else:
        aba(nat, h, S[_Q], S[_DQ], S[_TN], A)
    frame_placement(nat, h, H[k])
    if last:
        for i in range(A.size):
            DDQ[k, i] = A[i]
        return
    h3 = h6 + h6
    for sub in range(substeps):
        if sub:
            if sticky:
                stick_start(nat, h, S, A, W)
            else:
                net_torque(S, 1)
                aba(nat, h, S[_Q], S[_DQ], S[_TN], A)
        ledger(S, _DQ, h6)
        plant_stage(S, A, hh, 2, DDQ, -1 if sub else k)
        aba(nat, h, S[_Q2], S[_V2], S[_TN], A)
        if sticky:
            hold(nat, h, S, A, _Q2, _V2, W)
        ledger(S, _V2, h3)
        plant_stage(S, A, hh, 3, DDQ, -1)
        aba(nat, h, S[_Q3], S[_V3], S[_TN], A)
        if sticky:
            hold(nat, h, S, A, _Q3, _V3, W)
        ledger(S, _V3, h3)
        plant_stage(S, A, hs, 4, DDQ, -1)
        aba(nat, h, S[_Q4], S[_V4], S[_TN], A)
        if sticky:
            hold(nat, h, S, A, _Q4, _V4, W)
        ledger(S, _V4, h6)
        plant_update(S, A, h6, Q, DQ, k + 1)
        if sticky:
            catch(nat, h, S, B, DQ, k + 1)


@njit(cache=True)
def plant_ok(nat, h, S, B, TAU, k, check_every, lower, upper, e_max):
    """The cheap state check after step k (:func:`scara.core.kernels.state_ok` over the last
    ``check_every`` torques), True when it is not due."""
    if k % check_every != check_every - 1:
        return True
    crba(nat, h, S[_Q], B)
    return state_ok(TAU, k + 1 - check_every, k + 1, S, lower, upper, B, e_max)


def run_law(law, ctx, k0, k1, plant, logs, sensors, checks):
    """Steps k0 .. k1 - 1 of a run: the law's torque from the (measured) state, the plant's
    step, the state check; returns (k, DONE, 0) at k1 or the end of the run,
    (k, CHECK_FAILED, 0) when the check after step k failed, (k, LAW_FAILED, code) when the
    law returned ``code`` at step k.

    plant: (nat, h, S, A, tau, substeps, hh, hs, h6, W, B, sticky); logs: (Q, DQ, DDQ, TT, H);
    sensors: (sensing, C, NOISE, QM, DQM, dt, delay); checks: (check_every, lower, upper,
    B, e_max).
    """
    nat, h, S, A, tau, substeps, hh, hs, h6, W, B, sticky = plant
    Q, DQ, DDQ, TT, H = logs
    sensing, C, NOISE, QM, DQM, dt, delay = sensors
    check_every, lower, upper, B, e_max = checks
    n = Q.shape[0]
    TAU = TT[0]
    for k in range(k0, k1):
        if sensing:
            j = sense(k, Q, DQ, C, NOISE, QM, DQM, dt, delay)
            code = law(k, QM[j], DQM[j], tau, ctx)
        else:
            code = law(k, Q[k], DQ[k], tau, ctx)
        if code != 0:
            return k, LAW_FAILED, code
        last = k == n - 1
        plant_step(
            nat, h, S, A, tau, TT, k, Q, DQ, DDQ, H, substeps, hh, hs, h6, last, W, B, sticky
        )
        if last:
            return n, DONE, 0
        if not plant_ok(nat, h, S, B, TAU, k, check_every, lower, upper, e_max):
            return k, CHECK_FAILED, 0
    return k1, DONE, 0


_VECTOR = types.Array(types.float64, 1, "C")


def law_type(ctx) -> types.FunctionType:
    """The first-class function type of a law taking ``ctx``."""
    from numba import typeof

    return types.FunctionType(types.int64(types.int64, _VECTOR, _VECTOR, _VECTOR, typeof(ctx)))


_RUNNERS: dict = {}


def compiled_run(law, ctx, *args):
    """:func:`run_law` compiled (or loaded from Numba's cache) for ``law`` taking this
    ``ctx`` and for these further arguments: a dispatcher with that one explicit signature,
    whose ``law`` argument is a first-class function (so one compiled loop serves every law
    of that signature, in every process, from the cache). ``law`` is compiled for its
    signature first."""
    from numba import typeof

    ftype = law_type(ctx)
    law.compile(ftype.signature.args)
    sig = (ftype, typeof(ctx), *(typeof(a) for a in args))
    runner = _RUNNERS.get(sig)
    if runner is None:
        runner = _RUNNERS[sig] = njit(sig, cache=True)(run_law)
    return runner
