"""daemon/allocator.py: glibc's malloc thresholds fixed before the first frame."""

from __future__ import annotations

import platform
import subprocess
import sys

import pytest


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's mallopt")
def test_the_heap_thresholds_are_fixed_and_large_frames_reuse_the_heap() -> None:
    """In a fresh interpreter: mallopt takes both settings, and a frame-sized buffer made
    and freed over and over then costs no fresh pages (with glibc's default 128 KB
    threshold the first of them is mmapped and faulted in page by page: ~220 faults)."""
    probe = (
        "import resource\n"
        "from gesture_teleop.daemon.allocator import steady_heap\n"
        "assert steady_heap()\n"
        "def faults(): return resource.getrusage(resource.RUSAGE_SELF).ru_minflt\n"
        "bytearray(1 << 20)\n"
        "before = faults()\n"
        "for _ in range(50): bytearray(900 * 1024)\n"
        "print(faults() - before)\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True, timeout=60)  # fmt: skip
    assert int(out.stdout) < 50
