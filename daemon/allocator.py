"""A steady heap for the frame loop: glibc's malloc with fixed thresholds.

Every frame allocates a few buffers of about a megabyte (the decoded frame, its RGB copy,
MediaPipe's own copy of it and its tensors) and frees them again. glibc serves a block of
that size from the heap or, above ``M_MMAP_THRESHOLD``, with a fresh ``mmap``; the
threshold moves with what was freed before, and the heap's free top is given back to the
kernel above ``M_TRIM_THRESHOLD``. Depending on the order of the first frames' allocations a
process can settle in a mode where those buffers get fresh pages on every frame: the page
faults of zero-filling them cost ~1.5 ms a frame of 640x480 here (bench/stage_cpu.py prints
the minor faults per frame: 353 against 35 for the same code, whose ``to_rgb``, ``mp.Image``
and decoder took up to 3x the CPU). Fixed thresholds (``mallopt``, which also
stops the moving) keep those blocks on the heap and reuse them: 32 MB (glibc's largest
threshold for the moving one, far above a frame) and a 64 MB trim (free heap kept for the
next frames, not returned to the kernel at once). The same is ``GLIBC_TUNABLES=
glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=67108864`` set before the
process starts; :func:`steady_heap` sets it from inside, before the first frame.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging

log = logging.getLogger(__name__)

M_TRIM_THRESHOLD = -1  # glibc's malloc.h
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 * 1024 * 1024
TRIM_THRESHOLD = 64 * 1024 * 1024


def steady_heap() -> bool:
    """Fix glibc malloc's thresholds (see the module docstring). False, and nothing
    changed, where the C library is not glibc or refuses."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    done = (
        mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
        and mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
    )
    log.debug("malloc thresholds %s", "fixed" if done else "left as they were")
    return done
