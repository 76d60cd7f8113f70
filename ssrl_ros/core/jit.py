"""Optional numba JIT.

Every per-trial kernel is written once, as plain scalar Python, and compiled by numba when it is
installed. Without numba the very same functions run as Python (correct, only slower), so the
core has one implementation of each equation, shared by the batch engine and the ROS nodes.
The one exception is `simd.py`: the lane kernels' synapse loops for more than one lane, as
vector code, checked bit for bit against the scalar loops they stand for.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path
from typing import Any, Callable

try:  # pragma: no cover - which branch runs depends on the machine
    if os.environ.get("SSRL_DISABLE_JIT") == "1":
        raise ImportError("disabled by SSRL_DISABLE_JIT=1")
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False


def kernel(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Compile `fn` in nopython mode, releasing the GIL, cached on disk (no fastmath: the
    results must be bit-identical wherever the kernel runs)."""
    if not HAVE_NUMBA:
        return fn
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


def kernel_after(*names: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """`kernel`, for a function that calls kernels or intrinsics of other files (`names`, and
    always this one): its name carries their digest, so that numba's disk cache (which checks
    only the function's own file) never hands out code compiled against an older callee."""
    def decorate(fn: Callable[..., Any]) -> Callable[..., Any]:
        fn.__qualname__ = f"{fn.__qualname__}_{sources_digest(*names)}"
        return kernel(fn)
    return decorate


def sources_digest(*names: str) -> str:
    """A digest of these files of ssrl_ros/core and of this file (the compile flags). numba's
    disk cache checks only a kernel's own file, so a kernel that calls kernels of other files
    puts this in its name: a change there then compiles it afresh instead of loading it."""
    here = Path(__file__).parent
    digest = hashlib.sha256()
    for name in (*names, "jit.py"):
        try:
            digest.update((here / name).read_bytes())
        except OSError:  # installed without sources: numba cannot cache then anyway
            digest.update(name.encode())
    return digest.hexdigest()[:12]


ROUNDER = 6755399441055744.0  # 1.5 * 2^52: x + ROUNDER rounds x to an integer, |x| < 2^51
_ROUNDER_BITS = 0x4338000000000000  # its bits; the integer k of t = k + ROUNDER is the difference


def _scale_by_pow2(p: float, t: float) -> float:
    """p * 2^k1 * 2^k2 where k = t - ROUNDER, k1 = floor(k / 2), k2 = k - k1 (see below)."""
    k = int(t - ROUNDER)
    k1 = k >> 1
    # as Python floats: an overflow gives inf without numpy's warning
    return float(p) * math.ldexp(1.0, k1) * math.ldexp(1.0, k - k1)


if HAVE_NUMBA and not numba.config.DISABLE_JIT:
    from llvmlite import ir
    from numba import types
    from numba.core.extending import intrinsic

    @intrinsic
    def scale_by_pow2(typingctx, p, t):
        """p * 2^k1 * 2^k2 for the integer k held in t = k + ROUNDER (|k| <= 1100), with
        k1 = floor(k / 2) and k2 = k - k1: both powers are normal numbers, so the first
        product is exact and the second rounds once, also into overflow or the subnormals.
        Each power of two is built from its bits (exponent k + 1023), integer operations that
        vectorise, where ldexp would be a call."""
        def codegen(context, builder, signature, args):
            i64, f64 = ir.IntType(64), ir.DoubleType()
            k = builder.sub(builder.bitcast(args[1], i64), ir.Constant(i64, _ROUNDER_BITS))
            k1 = builder.ashr(k, ir.Constant(i64, 1))

            def pow2(n):
                biased = builder.add(n, ir.Constant(i64, 1023))
                return builder.bitcast(builder.shl(biased, ir.Constant(i64, 52)), f64)
            return builder.fmul(builder.fmul(args[0], pow2(k1)), pow2(builder.sub(k, k1)))
        return types.float64(types.float64, types.float64), codegen
else:  # pragma: no cover - without numba (or with NUMBA_DISABLE_JIT) the same in Python
    scale_by_pow2 = _scale_by_pow2
