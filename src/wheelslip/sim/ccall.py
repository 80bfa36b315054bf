"""Calls of the exported C controller's entry points from compiled code, by address: numba
calls a C function pointer held as an integer through these intrinsics (its ``cfunc`` and
ctypes support need a typed function object per library; an address is one integer per run).
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic


@intrinsic
def call_speed(typingctx, fn, state, inputs, u_prev):
    """Call the C function at address ``fn`` as ``double f(void *, void *, double)``."""
    sig = types.float64(types.intp, types.intp, types.intp, types.float64)

    def codegen(context, builder, signature, args):
        vp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.DoubleType(), [vp, vp, ir.DoubleType()])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(f, [builder.inttoptr(args[1], vp), builder.inttoptr(args[2], vp),
                                args[3]])

    return sig, codegen


@intrinsic
def call_step(typingctx, fn, state, inputs, outputs):
    """Call the C function at address ``fn`` as ``void f(void *, void *, void *)``."""
    sig = types.void(types.intp, types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        vp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [vp, vp, vp])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(a, vp) for a in args[1:]])
        return context.get_dummy_value()

    return sig, codegen
