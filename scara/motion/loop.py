"""The closed loop, compiled: the plant's step and the run of a law over many steps.

:func:`plant_step` is the plant's one control step, written once: the commanded torque held
(saturation, rate limit), RK4 with ``substeps`` steps of ``dt / substeps`` on
``ddq = ABA(q, dq, tau - friction(dq) + tau_stop(q, dq))`` with Pinocchio's ABA (through
the shim, :mod:`scara.model.native`; with the rotors' coupling, ``(B + B_c)^-1 B`` times
ABA's: :mod:`scara.motion.rotor_coupling`), the end-effector placement logged at Q[k]. The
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

from scara.core.borrow import borrowed
from scara.core.kernels import (
    PLANT_ROWS,
    ledger,
    net_torque,
    plant_hold,
    plant_stage,
    plant_update,
    state_ok,
)
from scara.model.native.calls import crba, frame_placement
from scara.motion.rotor_coupling import accel
from scara.motion.sensors import sense
from scara.motion.stiction import W_SAVE, catch, hold, stick_start

_Q, _DQ, _TN, _Q2, _V2, _Q3, _V3, _Q4, _V4 = (
    PLANT_ROWS.index(r) for r in ("q", "dq", "tau_net", "q2", "v2", "q3", "v3", "q4", "v4")
)
#: steps between two returns of :func:`run_law` to Python (signals, the progress bar): at
#: most 0.1 s of the slowest law; each return costs about 0.4 ms (the arguments' unboxing)
CHUNK = 5000
#: what :func:`run_law` returns as its second value
DONE, CHECK_FAILED, LAW_FAILED = 0, 1, 2


#: RK4 steps that replace a plant step in which a joint enters or leaves a hard stop
EVENT_SPLIT = 16
_SAVED = (_Q, _DQ, PLANT_ROWS.index("w_in"), PLANT_ROWS.index("w_loss"))
_LO, _HI, _KS = (PLANT_ROWS.index(r) for r in ("lo", "hi", "ks"))


@njit(cache=True)
def plant_step(nat, h, S, A, tau, TT, k, Q, DQ, DDQ, H, substeps, hh, hs, h6, last, W, B, sticky,
               R):  # fmt: skip
    """One control step k of the plant in the workspace S (rows PLANT_ROWS) from the
    commanded torque tau: held (TT[1, k] commanded, TT[0, k] applied), the placement at Q[k]
    into H[k], the acceleration at Q[k] into DDQ[k], and (unless ``last``) ``substeps`` RK4
    steps (:func:`rk4_step`) to Q[k + 1], DQ[k + 1]. A: (nv,) scratch for ABA's result. hh,
    hs, h6: h / 2, h, h / 6 with h = dt / substeps. ``sticky``: some joint has static
    friction (:mod:`scara.motion.stiction`). W, B: scratch (stiction, a step's saved start).
    R: the rotors' coupling and its scratch (:mod:`scara.motion.rotor_coupling`; no rows:
    off, the accelerations ABA's).

    An RK4 step in which a joint enters or leaves a hard stop (inside its limits at one end
    of the step, outside at the other) is redone as :data:`EVENT_SPLIT` steps, and the one
    of those that holds the event as as many again (h / 256 across the event): the stop's
    damping force jumps at the entry, and one RK4 step across it errs by several per cent
    in the peak penetration and the rebound energy. Steps without an event are as before."""
    plant_hold(S, tau, TT, k)
    if sticky:
        stick_start(nat, h, R, S, A, W)
    else:
        accel(nat, h, R, S[_Q], S[_DQ], S[_TN], A)
    frame_placement(nat, h, H[k])
    if last:
        for i in range(A.size):
            DDQ[k, i] = A[i]
        return
    stops = False
    for i in range(A.size):
        stops = stops or S[_KS, i] > 0.0
    for sub in range(substeps):
        if stops:
            _save(S, W, W_SAVE)
        _advance(nat, h, R, S, A, hh, hs, h6, W, B, sticky, sub > 0, Q, DQ, DDQ, k, sub)
        if stops and _crossed(S, W, W_SAVE):
            _restore(S, W, W_SAVE)
            m = EVENT_SPLIT
            for _ in range(m):
                _save(S, W, W_SAVE + 4)
                _advance(nat, h, R, S, A, hh / m, hs / m, h6 / m, W, B, sticky, True, Q, DQ, DDQ,
                         k, 1)  # fmt: skip
                if _crossed(S, W, W_SAVE + 4):
                    _restore(S, W, W_SAVE + 4)
                    mm = m * m
                    for _ in range(m):
                        _advance(nat, h, R, S, A, hh / mm, hs / mm, h6 / mm, W, B, sticky, True, Q,
                                 DQ, DDQ, k, 1)  # fmt: skip


@njit(cache=True)
def _advance(nat, h, R, S, A, hh, hs, h6, W, B, sticky, start, Q, DQ, DDQ, k, sub):
    """One RK4 step (:func:`rk4_step`, or :func:`rk4_sticky` with stiction; DDQ[k] logged
    when sub is 0), its update into Q[k + 1], DQ[k + 1] and stiction's catch."""
    if sticky:
        rk4_sticky(nat, h, R, S, A, hh, hs, h6, W, start, DDQ, -1 if sub else k)
        plant_update(S, A, h6, Q, DQ, k + 1)
        catch(nat, h, R, S, B, DQ, k + 1)
    else:
        rk4_step(nat, h, R, S, A, hh, hs, h6, start, DDQ, -1 if sub else k)
        plant_update(S, A, h6, Q, DQ, k + 1)


@njit(cache=True)
def _save(S, W, base):
    """The state and ledger of S into rows base .. base + 3 of W."""
    for r in range(4):
        for i in range(S.shape[1]):
            W[base + r, i] = S[_SAVED[r], i]


@njit(cache=True)
def _restore(S, W, base):
    """The state and ledger saved by :func:`_save` back into S."""
    for r in range(4):
        for i in range(S.shape[1]):
            S[_SAVED[r], i] = W[base + r, i]


@njit(cache=True)
def _crossed(S, W, base):
    """Whether a joint with a stop is inside its limits at one end of the step and outside
    at the other (the start saved in row base of W)."""
    for i in range(S.shape[1]):
        if S[_KS, i] > 0.0:
            x0, x1, lo, hi = W[base, i], S[_Q, i], S[_LO, i], S[_HI, i]
            if (lo <= x0 <= hi) != (lo <= x1 <= hi):
                return True
    return False


@njit(cache=True)
def rk4_step(nat, h, R, S, A, hh, hs, h6, start, DDQ, k):
    """The stages of one RK4 step of 2 hh from (q, dq) in S, with their work in the energy
    ledger (:func:`scara.core.kernels.ledger`): A is left with the fourth stage's
    acceleration for :func:`scara.core.kernels.plant_update`. ``start``: compute the first
    acceleration (else A and tau_net already hold it); DDQ[k] gets it when k >= 0. Each
    acceleration is :func:`scara.motion.rotor_coupling.accel`'s (ABA's without the rotors'
    coupling)."""
    if start:
        net_torque(S, 1)
        accel(nat, h, R, S[_Q], S[_DQ], S[_TN], A)
    h3 = h6 + h6
    ledger(S, _DQ, h6)
    plant_stage(S, A, hh, 2, DDQ, k)
    accel(nat, h, R, S[_Q2], S[_V2], S[_TN], A)
    ledger(S, _V2, h3)
    plant_stage(S, A, hh, 3, DDQ, -1)
    accel(nat, h, R, S[_Q3], S[_V3], S[_TN], A)
    ledger(S, _V3, h3)
    plant_stage(S, A, hs, 4, DDQ, -1)
    accel(nat, h, R, S[_Q4], S[_V4], S[_TN], A)
    ledger(S, _V4, h6)


@njit(cache=True)
def rk4_sticky(nat, h, R, S, A, hh, hs, h6, W, start, DDQ, k):
    """:func:`rk4_step` with the stuck joints held at every stage (:mod:`scara.motion.stiction`,
    the step started by its stick-slip test). Apart from the test and the holds, the same
    stages (kept apart: calls to the holds in the plain step slowed every run by a third)."""
    if start:
        stick_start(nat, h, R, S, A, W)
    h3 = h6 + h6
    ledger(S, _DQ, h6)
    plant_stage(S, A, hh, 2, DDQ, k)
    accel(nat, h, R, S[_Q2], S[_V2], S[_TN], A)
    hold(nat, h, R, S, A, _Q2, _V2, W)
    ledger(S, _V2, h3)
    plant_stage(S, A, hh, 3, DDQ, -1)
    accel(nat, h, R, S[_Q3], S[_V3], S[_TN], A)
    hold(nat, h, R, S, A, _Q3, _V3, W)
    ledger(S, _V3, h3)
    plant_stage(S, A, hs, 4, DDQ, -1)
    accel(nat, h, R, S[_Q4], S[_V4], S[_TN], A)
    hold(nat, h, R, S, A, _Q4, _V4, W)
    ledger(S, _V4, h6)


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

    plant: (nat, h, S, A, tau, substeps, hh, hs, h6, W, B, sticky, R); logs: (Q, DQ, DDQ, TT, H);
    sensors: (sensing, C, NOISE, QM, DQM, dt, delay); checks: (check_every, lower, upper,
    B, e_max).
    """
    ctx = borrowed(ctx)  # no reference counting in the loop: the caller holds every array
    nat, h, S, A, tau, substeps, hh, hs, h6, W, Bs, sticky, R = borrowed(plant)
    Q, DQ, DDQ, TT, H = borrowed(logs)
    sensing, C, NOISE, QM, DQM, dt, delay = borrowed(sensors)
    check_every, lower, upper, B, e_max = borrowed(checks)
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
            nat, h, S, A, tau, TT, k, Q, DQ, DDQ, H, substeps, hh, hs, h6, last, W, Bs, sticky, R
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
