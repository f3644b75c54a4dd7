"""Numba-callable wrappers of the shim's functions (nopython mode, cached).

A function of the shim is reached through its address, a run-time argument (the table
``nat`` of :class:`scara.model.native.NativeModel`), never a constant compiled in: so the
functions that call it are cached by Numba like any other, and one compiled loop serves
every model and process. Each wrapper takes ``(nat, h, arrays...)``: the address table, the
model handle and C-contiguous float64 arrays (matrices row-major), as the shim's C functions
(``shim_algorithms.cpp``) document.
"""

from __future__ import annotations

from llvmlite import ir
from numba import njit, types
from numba.core.errors import TypingError
from numba.extending import intrinsic

#: Indices of the shim's functions in the address table ``nat`` (NativeModel.nat).
FUNCTIONS = (
    "scara_aba",
    "scara_frame_placement",
    "scara_placement",
    "scara_rnea",
    "scara_nle",
    "scara_gravity",
    "scara_crba",
    "scara_regressor",
    "scara_frame_jacobians",
    "scara_frame_jacobian",
)
(ABA, FRAME_PLACEMENT, PLACEMENT, RNEA, NLE, GRAVITY, CRBA, REGRESSOR, FRAME_JACOBIANS,
 FRAME_JACOBIAN) = range(len(FUNCTIONS))  # fmt: skip


def _codegen(context, builder, signature, args):
    """Call the C function at address args[0] with the handle args[1] and the data pointers
    of the arrays args[2:]: ``int f(void *h, double *...)``."""
    double_p = ir.DoubleType().as_pointer()
    void_p = ir.IntType(8).as_pointer()
    arrays = signature.args[2:]
    fnty = ir.FunctionType(ir.IntType(32), [void_p] + [double_p] * len(arrays))
    fn = builder.inttoptr(args[0], fnty.as_pointer())
    h = builder.inttoptr(args[1], void_p)
    pointers = [context.make_array(ty)(context, builder, v).data for ty, v in zip(arrays, args[2:])]
    return builder.call(fn, [h, *pointers])


def _typed(fn, h, arrays):
    for ty in arrays:
        if not (isinstance(ty, types.Array) and ty.dtype == types.float64 and ty.layout == "C"):
            raise TypingError(f"the shim takes C-contiguous float64 arrays, got {ty}")
    return types.int32(fn, h, *arrays), _codegen


@intrinsic
def _call1(typingctx, fn, h, a):
    return _typed(fn, h, (a,))


@intrinsic
def _call2(typingctx, fn, h, a, b):
    return _typed(fn, h, (a, b))


@intrinsic
def _call3(typingctx, fn, h, a, b, c):
    return _typed(fn, h, (a, b, c))


@intrinsic
def _call4(typingctx, fn, h, a, b, c, d):
    return _typed(fn, h, (a, b, c, d))


@intrinsic
def _call5(typingctx, fn, h, a, b, c, d, e):
    return _typed(fn, h, (a, b, c, d, e))


@njit(cache=True)
def aba(nat, h, q, v, tau, ddq):
    """ddq = ABA(q, v, tau), Pinocchio's WORLD convention (the joint placements stay in data)."""
    _call4(nat[ABA], h, q, v, tau, ddq)


@njit(cache=True)
def frame_placement(nat, h, M):
    """M (4 x 4) = the end-effector frame's placement from the joint placements in data."""
    _call1(nat[FRAME_PLACEMENT], h, M)


@njit(cache=True)
def placement(nat, h, q, M):
    """M (4 x 4) = the end-effector frame's placement at q (forward kinematics first)."""
    _call2(nat[PLACEMENT], h, q, M)


@njit(cache=True)
def rnea(nat, h, q, v, a, tau):
    """tau = RNEA(q, v, a) (no friction: the model's armature is in B)."""
    _call4(nat[RNEA], h, q, v, a, tau)


@njit(cache=True)
def nle(nat, h, q, v, out):
    """out = the nonlinear effects C(q, v) v + g(q)."""
    _call3(nat[NLE], h, q, v, out)


@njit(cache=True)
def gravity(nat, h, q, out):
    """out = g(q)."""
    _call2(nat[GRAVITY], h, q, out)


@njit(cache=True)
def crba(nat, h, q, B):
    """B (nv x nv) = the joint-space inertia at q, upper triangle (as pinocchio.crba)."""
    _call2(nat[CRBA], h, q, B)


@njit(cache=True)
def regressor(nat, h, q, v, a, Y):
    """Y (nv x 10 njoints) = Pinocchio's joint torque regressor Y_0(q, v, a)."""
    _call4(nat[REGRESSOR], h, q, v, a, Y)


@njit(cache=True)
def frame_jacobians(nat, h, q, v, J, dJ, M):
    """The end-effector frame's Jacobian J and its time variation dJ (6 x nv each,
    LOCAL_WORLD_ALIGNED) and its placement M (4 x 4), in one pass."""
    _call5(nat[FRAME_JACOBIANS], h, q, v, J, dJ, M)


@njit(cache=True)
def frame_jacobian(nat, h, q, J, M):
    """The end-effector frame's Jacobian J (6 x nv, LOCAL_WORLD_ALIGNED) and its placement M
    (4 x 4) at q, as ``pinocchio.computeFrameJacobian`` (forward kinematics up to the frame)."""
    _call3(nat[FRAME_JACOBIAN], h, q, J, M)
