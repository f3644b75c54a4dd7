"""Borrowed arrays for the compiled loop: views that Numba does not reference-count.

Numba counts the references to an array's memory (its ``meminfo``) with atomic operations:
each array passed to a compiled function that is not inlined, and each view such as
``S[k]``, costs an atomic increment and decrement. In the closed loop that is a few hundred
per control step, about a sixth of a step's time. :func:`borrowed` gives an array (or every
array in a tuple, nested tuples included) with the same data, shape and strides but no
``meminfo``: Numba's increments and decrements skip a null one, so nothing derived from it
is counted.

Only for arrays that their owner keeps alive for as long as the borrowed ones are used: a
compiled function borrows its arguments (which its caller holds) and lets no borrowed array
out (neither returned nor stored).
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


def _borrow(context, builder, ty, value):
    """``value`` of type ``ty`` with every array in it borrowed (other values as they are)."""
    if isinstance(ty, types.Array):
        src = context.make_array(ty)(context, builder, value)
        out = context.make_array(ty)(context, builder)
        for field in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(out, field, getattr(src, field))
        out.meminfo = cgutils.get_null_value(out.meminfo.type)
        out.parent = cgutils.get_null_value(out.parent.type)
        return out._getvalue()
    if isinstance(ty, types.BaseTuple):
        out = value
        for i, member in enumerate(ty):
            if _holds_array(member):
                item = builder.extract_value(value, i)
                out = builder.insert_value(out, _borrow(context, builder, member, item), i)
        return out
    return value


def _holds_array(ty) -> bool:
    return isinstance(ty, types.Array) or (
        isinstance(ty, types.BaseTuple) and any(_holds_array(t) for t in ty)
    )


@intrinsic
def borrowed(typingctx, x):
    """``x`` (an array or a tuple) with its arrays borrowed: the same type and values, no
    reference counting (the module docstring)."""

    def codegen(context, builder, signature, args):
        return _borrow(context, builder, signature.args[0], args[0])

    return x(x), codegen


__all__ = ["borrowed"]
