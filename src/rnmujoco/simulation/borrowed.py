"""Borrowed views of a loop's bundles: the same arrays without numba's reference count.

Every array a compiled kernel takes out of a bundle (``cyl.hp``), every row view (``hp[c]``)
and every array handed to a helper costs numba an atomic increment and decrement of the
array's reference count (NRT_incref / NRT_decref). In the closed loop that was about 145
atomic pairs per control tick, 10 % of a run's time (perf), more than all our own arithmetic.
NRT skips both when an array has no meminfo (a null pointer), so :func:`borrow` returns the
bundle with each array's meminfo (and Python parent) cleared: the same data, shape and
strides, and the pairs become a null test.

Safe because a borrowed bundle never outlives its owner: it is made at the top of a kernel
from the bundle the kernel was called with (which keeps every array alive for the call), used
only inside that call, and never returned or stored. Arrays allocated inside the kernel keep
their own counts. Nothing numerical changes (tests: bit-identical runs)."""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["borrow"]


def _borrow_array(context, builder, aryty, value):
    src = context.make_array(aryty)(context, builder, value=value)
    dst = context.make_array(aryty)(context, builder)
    for name in ("nitems", "itemsize", "data", "shape", "strides"):
        setattr(dst, name, getattr(src, name))
    dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
    dst.parent = cgutils.get_null_value(dst.parent.type)
    return dst._getvalue()


@intrinsic
def borrow(typingctx, bundle):
    """``bundle`` (a namedtuple of arrays and scalars, or an array) with every array replaced
    by a view without a reference count (module doc). The type is unchanged."""
    if isinstance(bundle, types.Array):
        def codegen(context, builder, sig, args):
            return _borrow_array(context, builder, bundle, args[0])
        return bundle(bundle), codegen
    if not isinstance(bundle, types.BaseNamedTuple):
        return None

    def codegen(context, builder, sig, args):
        out = args[0]
        for i, ty in enumerate(bundle.types):
            if isinstance(ty, types.Array):
                member = builder.extract_value(args[0], i)
                out = builder.insert_value(out, _borrow_array(context, builder, ty, member), i)
            elif context.enable_nrt:
                # a member that is not an array passes through: the result owns a reference
                context.nrt.incref(builder, ty, builder.extract_value(args[0], i))
        return out
    return bundle(bundle), codegen
