"""MuJoCo from compiled code: the addresses of ``mj_step1``/``mj_step2`` and a numba intrinsic
that calls them, so the loop kernels (:mod:`rnmujoco.simulation.core`) step MuJoCo without
returning to Python."""

from __future__ import annotations

import ctypes
from functools import lru_cache
from pathlib import Path

from numba import types
from numba.extending import intrinsic

__all__ = ["mujoco_step_addresses", "call_mj"]


@lru_cache(maxsize=1)
def mujoco_step_addresses() -> tuple[int, int]:
    """Addresses of mj_step1 and mj_step2 in the libmujoco the Python bindings use (the wheel
    ships it beside them; dlopen returns the already loaded library), passed to the loop kernels
    as integers so that the kernels stay cacheable (no ctypes objects baked into them). Looked
    up once per process, not per loop."""
    import mujoco
    here = Path(mujoco.__file__).parent
    names = sorted(here.glob("libmujoco.so*")) + sorted(here.glob("libmujoco*.dylib")) + \
        sorted(here.glob("mujoco*.dll"))
    if not names:
        raise ImportError(f"libmujoco not found beside the mujoco package in {here}")
    lib = ctypes.CDLL(str(names[0]))
    return (ctypes.cast(lib.mj_step1, ctypes.c_void_p).value,
            ctypes.cast(lib.mj_step2, ctypes.c_void_p).value)


@intrinsic
def call_mj(typingctx, fn, m, d):
    """Call the C function void fn(const mjModel*, mjData*) at address ``fn``."""
    sig = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        from llvmlite import ir
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()
    return sig, codegen
