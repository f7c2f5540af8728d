"""glibc malloc tuned for the SAC update's allocation pattern.

One update allocates and frees a few dozen activation tensors of 0.3-1.5 MB. glibc serves
blocks that large with fresh ``mmap`` pages, or trims them off the heap when they are freed
together, so every update page-faults the same memory in again (~600 faults per update,
13 % of its CPU time on the no-AMX Xeon, docs/learning.md). Raising the mmap and trim
thresholds keeps freed blocks in the heap for the next update; blocks above 32 MB (the
replay buffer's arrays) are still mapped and returned as usual.

Process-wide and idempotent. ``LGR2_MALLOC_TUNE=0`` leaves the allocator alone; other C
libraries (musl, macOS) have no ``mallopt`` and are left alone too.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 << 20  # glibc's upper limit for this setting on 64-bit
TRIM_THRESHOLD = 256 << 20  # free heap kept before it is returned to the system
ENV_SWITCH = "LGR2_MALLOC_TUNE"


def tune_allocator() -> bool:
    """Keep freed update-sized blocks in the heap; True when glibc accepted both settings."""
    if os.environ.get(ENV_SWITCH, "1") == "0":
        return False
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    mallopt = getattr(ctypes.CDLL(name), "mallopt", None)
    if mallopt is None:
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    trim = mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    mmap = mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)
    return bool(trim and mmap)
