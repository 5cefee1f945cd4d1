"""The lane record of the rollout kernels: what a block of lanes keeps of each plant step.

:func:`dynshape.simulation._rollout.rollout_chunk` gathers T steps of a block of ``LANES`` trials in
one C array (T + 1, rows, LANES), lane-major, and writes them out to the trial-major results (B, S, n)
every T steps, each trial's rows one contiguous run (strided writes of every step into the
results cost more than the rest of the record). A slot s holds the state at the start of step s,
what the step draws and what it records; the state after the step is the next slot's.
"""

from __future__ import annotations

from typing import NamedTuple

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic, register_jitable
from numba.np.arrayobj import populate_array

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)

__all__ = ["SlotRows", "flat", "nonfinite", "slot_rows", "store_fence", "stream_store"]


class SlotRows(NamedTuple):
    """First row of each quantity in a slot of an n-joint chain; ``size`` rows in all."""

    q: int  #: joint positions (n) [rad] or [m], at the start of the step
    qd: int  #: joint velocities (n)
    pos: int  #: task point (x, y, z) [m], of q
    tau: int  #: torque at the start of the step (n) [N m]
    noise: int  #: the noise torque of the step (n) [N m]
    brk: int  #: 1.0 if the trial brakes in this step, else 0.0
    crossed: int  #: > 0 once a joint has left its limits (the largest excess so far)
    size: int


@register_jitable
def slot_rows(n: int) -> SlotRows:
    """The rows of a slot of an n-joint chain (callable from Python and from compiled code)."""
    return SlotRows(q=0, qd=n, pos=2 * n, tau=2 * n + 3, noise=3 * n + 3, brk=4 * n + 3, crossed=4 * n + 4,
                    size=4 * n + 5)


@intrinsic
def flat(typingctx, arr):
    """The C-contiguous array arr as a 1-D view of all its elements (what ``arr.reshape(arr.size)`` gives,
    without the shape checks, whose error messages alone cost numba seconds of compilation)."""
    if not (isinstance(arr, types.Array) and arr.layout == "C"):
        return None
    view = arr.copy(ndim=1)

    def codegen(context, builder, signature, args):
        src = context.make_array(signature.args[0])(context, builder, args[0])
        out = context.make_array(view)(context, builder)
        populate_array(out, data=src.data, shape=cgutils.pack_array(builder, [src.nitems]),
                       strides=cgutils.pack_array(builder, [src.itemsize]), itemsize=src.itemsize,
                       meminfo=src.meminfo, parent=src.parent)
        return impl_ret_borrowed(context, builder, view, out._getvalue())

    return view(arr), codegen


@intrinsic
def stream_store(typingctx, arr, idx, val):
    """arr[idx] = val (arr 1-D C float64, 0 <= idx < arr.size) as a non-temporal store: the results
    are written once and not read again by the kernel, so they need not be fetched into the cache
    first (no read-for-ownership) nor evict the lane record. Call :func:`store_fence` after them."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and arr.layout == "C"
            and arr.dtype == types.float64):
        return None

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        ptr = builder.gep(ary.data, [args[1]], inbounds=True)
        store = builder.store(context.cast(builder, args[2], signature.args[2], types.float64), ptr)
        store.set_metadata("nontemporal", builder.module.add_metadata([ir.Constant(ir.IntType(32), 1)]))
        return context.get_dummy_value()

    return types.void(arr, types.intp, types.float64), codegen


@intrinsic
def store_fence(typingctx):
    """A sequentially consistent fence (``mfence`` on x86, ``dmb`` on ARM): orders the non-temporal
    stores before all later memory operations, on any target LLVM builds for."""

    def codegen(context, builder, signature, args):
        builder.fence("seq_cst")
        return context.get_dummy_value()

    return types.void(), codegen


@intrinsic
def nonfinite(typingctx, x):
    """1 if the float64 x is an infinity or a NaN (its exponent bits all ones), else 0 (int64): an integer
    test of the bits, which the kernels' fast-math flags (no NaNs, no infinities assumed) cannot fold away
    as they would ``np.isfinite``."""
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        bits = builder.bitcast(args[0], i64)
        exp = builder.and_(builder.lshr(bits, ir.Constant(i64, 52)), ir.Constant(i64, 0x7FF))
        return builder.zext(builder.icmp_unsigned("==", exp, ir.Constant(i64, 0x7FF)), i64)

    return types.int64(x), codegen
