"""Run a command with its stderr on a pseudo-terminal (what a person at a shell sees), for
checks of terminal-only output such as progress bars."""

from __future__ import annotations

import fcntl
import os
import pty
import struct
import subprocess
import termios
import threading


def run_with_tty_stderr(
    argv: list[str], *, env: dict[str, str] | None = None, timeout: float = 300
) -> tuple[int, str, str]:
    """(exit status, stdout, stderr as the terminal received it)."""
    master, slave = pty.openpty()
    # a terminal 100 columns wide (a fresh pty is 0x0, where tqdm draws nothing)
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    chunks: list[bytes] = []

    def drain() -> None:
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:  # EIO: the last writer closed the terminal
                return
            if not data:
                return
            chunks.append(data)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        proc = subprocess.run(
            argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave, env=env,
            timeout=timeout, check=False,
        )  # fmt: skip
    finally:
        os.close(slave)
    reader.join(timeout=10)
    os.close(master)
    return proc.returncode, proc.stdout.decode(), b"".join(chunks).decode(errors="replace")
