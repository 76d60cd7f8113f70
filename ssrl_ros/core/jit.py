"""Optional numba JIT.

Every per-trial kernel is written once, as plain scalar Python, and compiled by numba when it is
installed. Without numba the very same functions run as Python (correct, only slower), so the
core has one implementation of each equation, shared by the batch engine and the ROS nodes.
"""

from __future__ import annotations

import hashlib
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

