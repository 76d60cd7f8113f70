"""Optional numba JIT.

Every per-trial kernel is written once, as plain scalar Python, and compiled by numba when it is
installed. Without numba the very same functions run as Python (correct, only slower), so the
core has one implementation of each equation, shared by the batch engine and the ROS nodes.
"""

from __future__ import annotations

import os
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
