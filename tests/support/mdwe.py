"""Run a program under systemd's MemoryDenyWriteExecute= filter, without systemd.

    python tests/support/mdwe.py PROGRAM [ARGS...]

systemd (252, Debian 12) implements MemoryDenyWriteExecute=yes as a seccomp filter that
rejects with EPERM: mmap() with both PROT_WRITE and PROT_EXEC, mprotect() and
pkey_mprotect() with PROT_EXEC, and shmat() with SHM_EXEC (systemd.exec(5)). This installs
the same rules as a classic BPF seccomp program (x86-64), then execs PROGRAM, so a test
can show that the daemon and the endpoint (MediaPipe/XNNPACK, PyBullet, liblcm) work with
the unit's setting. Other architectures are refused rather than left unfiltered.
"""

from __future__ import annotations

import ctypes
import os
import struct
import sys

PR_SET_NO_NEW_PRIVS = 38
PR_SET_SECCOMP = 22
SECCOMP_MODE_FILTER = 2
AUDIT_ARCH_X86_64 = 0xC000003E
NR_MMAP, NR_MPROTECT, NR_SHMAT, NR_PKEY_MPROTECT = 9, 10, 30, 329
PROT_WRITE, PROT_EXEC, SHM_EXEC = 0x2, 0x4, 0o100000
SECCOMP_RET_ALLOW = 0x7FFF0000
SECCOMP_RET_ERRNO = 0x00050000
SECCOMP_RET_KILL_PROCESS = 0x80000000
EPERM = 1
# struct seccomp_data: int nr; u32 arch; u64 instruction_pointer; u64 args[6]
OFFSET_NR, OFFSET_ARCH, OFFSET_ARG2_LOW = 0, 4, 16 + 2 * 8
LD_W_ABS, JEQ_K, JSET_K, AND_K, RET_K = 0x20, 0x15, 0x45, 0x54, 0x06


def _insn(code: int, jt: int, jf: int, k: int) -> bytes:
    return struct.pack("HBBI", code, jt, jf, k)


def filter_program() -> list[bytes]:
    deny = SECCOMP_RET_ERRNO | EPERM
    return [
        _insn(LD_W_ABS, 0, 0, OFFSET_ARCH),
        _insn(JEQ_K, 1, 0, AUDIT_ARCH_X86_64),
        _insn(RET_K, 0, 0, SECCOMP_RET_KILL_PROCESS),
        _insn(LD_W_ABS, 0, 0, OFFSET_NR),
        _insn(JEQ_K, 4, 0, NR_MMAP),  # -> mmap check
        _insn(JEQ_K, 8, 0, NR_MPROTECT),  # -> exec check
        _insn(JEQ_K, 7, 0, NR_PKEY_MPROTECT),  # -> exec check
        _insn(JEQ_K, 8, 0, NR_SHMAT),  # -> shm check
        _insn(RET_K, 0, 0, SECCOMP_RET_ALLOW),
        # mmap: deny when both PROT_WRITE and PROT_EXEC
        _insn(LD_W_ABS, 0, 0, OFFSET_ARG2_LOW),
        _insn(AND_K, 0, 0, PROT_WRITE | PROT_EXEC),
        _insn(JEQ_K, 0, 1, PROT_WRITE | PROT_EXEC),
        _insn(RET_K, 0, 0, deny),
        _insn(RET_K, 0, 0, SECCOMP_RET_ALLOW),
        # mprotect / pkey_mprotect: deny PROT_EXEC
        _insn(LD_W_ABS, 0, 0, OFFSET_ARG2_LOW),
        _insn(JSET_K, 3, 2, PROT_EXEC),
        # shmat: deny SHM_EXEC
        _insn(LD_W_ABS, 0, 0, OFFSET_ARG2_LOW),
        _insn(JSET_K, 1, 0, SHM_EXEC),
        _insn(RET_K, 0, 0, SECCOMP_RET_ALLOW),
        _insn(RET_K, 0, 0, deny),
    ]


def install() -> None:
    """Install the filter on this process (inherited across fork and exec)."""
    if os.uname().machine != "x86_64":
        raise SystemExit(f"mdwe.py: x86-64 only, not {os.uname().machine}")
    program = b"".join(filter_program())
    buffer = ctypes.create_string_buffer(program)

    class SockFprog(ctypes.Structure):
        _fields_ = [("len", ctypes.c_ushort), ("filter", ctypes.c_void_p)]

    fprog = SockFprog(len(program) // 8, ctypes.cast(buffer, ctypes.c_void_p))
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_void_p, ctypes.c_ulong,
                           ctypes.c_ulong]  # fmt: skip
    if libc.prctl(PR_SET_NO_NEW_PRIVS, 1, None, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "PR_SET_NO_NEW_PRIVS")
    if libc.prctl(PR_SET_SECCOMP, SECCOMP_MODE_FILTER, ctypes.byref(fprog), 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "PR_SET_SECCOMP")


def main(argv: list[str]) -> None:
    if not argv:
        raise SystemExit(__doc__)
    install()
    os.execvp(argv[0], argv)


if __name__ == "__main__":
    main(sys.argv[1:])
