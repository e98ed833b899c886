"""The HIL chain as real processes on one private bus: gesture-sim, gesture-daemon and a
passive bus recorder (plus whatever a fault test adds), all inside the test's network
namespace (`netns` fixture), over LCM udpm or CAN (python-can udp_multicast)."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent
LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
CAN_GROUP = "239.74.163.2"  # python-can udp_multicast group (the protocol's default)
# The hand landmarker the daemon runs in the HIL tests (see tests/hil/conftest.py).
HIL_MODEL = os.environ.get("GESTURE_TELEOP_HIL_MODEL", "lite")

WIRES: dict[str, tuple[str, ...]] = {
    "lcm": ("--transport", "lcm", "--lcm-url", LCM_URL),
    "can": ("--transport", "can", "--can-interface", "udp_multicast", "--can-channel", CAN_GROUP),
}

Record = dict[str, Any]


_READ: dict[Path, tuple[int, list[Record]]] = {}  # path -> (bytes parsed, records)


def read_jsonl(path: Path) -> list[Record]:
    """Complete JSON lines of a file that may still be written to (incremental: each call
    parses only what was appended since the last one, so polling a long recording stays
    cheap on a loaded machine). Returns a new list."""
    if not path.exists():
        return []
    offset, records = _READ.get(path, (0, []))
    with path.open("rb") as f:
        if f.seek(0, 2) < offset:  # the file was rewritten
            offset, records = 0, []
        f.seek(offset)
        chunk = f.read()
    end = chunk.rfind(b"\n") + 1  # only whole lines; a line being written waits
    for line in chunk[:end].splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    _READ[path] = (offset + end, records)
    return list(records)


def of_type(records: Sequence[Record], type_name: str) -> list[Record]:
    return [r for r in records if r["type"] == type_name]


def _real_pid(proc: subprocess.Popen) -> int:
    """The pid of the program itself: `ip netns exec` execs it in place, but be sure."""
    try:
        comm = Path(f"/proc/{proc.pid}/comm").read_text().strip()
    except OSError:
        return proc.pid
    if comm != "ip":
        return proc.pid
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
    return int(children[0]) if children else proc.pid


@dataclass
class Process:
    name: str
    popen: subprocess.Popen
    log_path: Path

    @property
    def pid(self) -> int:
        return _real_pid(self.popen)

    def alive(self) -> bool:
        return self.popen.poll() is None

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def signal(self, signum: int) -> None:
        os.kill(self.pid, signum)

    def stop(self, timeout: float = 10.0) -> int:
        if self.alive():
            self.signal(signal.SIGTERM)
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            return self.popen.wait(timeout=5)


class Chain:
    """Start and watch the processes of one HIL scenario on one wire."""

    def __init__(self, netns, workdir: Path, wire: str) -> None:
        self.netns = netns
        self.dir = workdir
        self.wire = wire
        self.wire_args = WIRES[wire]
        self.processes: list[Process] = []
        self.key_file: Path | None = None  # given to the sim, daemon and recorder

    def use_key(self) -> Path:
        """Provision a key (as `gesture-daemon keygen` does) for every later process."""
        path = self.dir / "gesture-teleop.key"
        subprocess.run([str(VENV_BIN / "gesture-daemon"), "keygen", str(path)], check=True)
        self.key_file = path
        return path

    def _key_args(self) -> tuple[str, ...]:
        return () if self.key_file is None else ("--key-file", str(self.key_file))

    def start(self, name: str, argv: Sequence[str], env: dict[str, str] | None = None) -> Process:
        log_path = self.dir / f"{name}.log"
        log = open(log_path, "w")  # noqa: SIM115 (closed when the process is reaped)
        full_env = {**os.environ, **(env or {})}
        popen = self.netns.popen(
            list(argv), cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, env=full_env
        )
        log.close()  # the child keeps its own descriptor
        process = Process(name, popen, log_path)
        self.processes.append(process)
        return process

    def start_sim(self, robot: str, *extra: str, name: str = "sim") -> Process:
        argv = [str(VENV_BIN / "gesture-sim"), *self.wire_args, *self._key_args()]
        return self.start(name, [*argv, "--robot", robot, "--realtime", *extra])

    def start_daemon(
        self, source: str | Path, profile: str, *extra: str, name: str = "daemon"
    ) -> Process:
        argv = [
            str(VENV_BIN / "gesture-daemon"),
            "run",
            *self.wire_args,
            *self._key_args(),
            "--source",
            str(source),
            "--profile",
            profile,
            "--no-mirror",
            "--no-fetch",
            "--model-variant",
            HIL_MODEL,
            *extra,
        ]
        return self.start(name, argv)

    def start_recorder(self, name: str = "bus", duration: float = 120.0) -> Path:
        out = self.dir / f"{name}.jsonl"
        argv = [
            sys.executable,
            "-m",
            "gesture_teleop.tools.bus_recorder",
            *self.wire_args,
            *self._key_args(),
        ]
        self.start(f"{name}_recorder", [*argv, "--out", str(out), "--duration", str(duration)])
        return out

    def start_script(
        self, name: str, script: dict, *, keyed: bool = True, wait_state: float = 30.0
    ) -> tuple[Process, Path]:
        """A tests.support.script_sender process (echoing the robot's nonce); with
        ``keyed=False`` it has no key even when the others have one: a forger, who reads
        the nonce from the raw traffic (tests.support.sniffer)."""
        path = self.dir / f"{name}.json"
        path.write_text(json.dumps(script))
        sent = self.dir / f"{name}_sent.jsonl"
        key = self._key_args() if keyed else ("--sniff-nonce",)
        argv = [sys.executable, "-m", "tests.support.script_sender", *self.wire_args, *key]
        argv += ["--wait-state", str(wait_state), "--sent-log", str(sent), str(path)]
        return self.start(name, argv), sent

    def outage(self, seconds: float) -> tuple[float, float]:
        """Cut the namespace's multicast route for `seconds` (every packet in both
        directions is lost); (start, end) wall times."""

        def route(action: str) -> None:
            argv = ["ip", "-n", self.netns.name, "route", action, "224.0.0.0/4", "dev", "lo"]
            subprocess.run(argv, check=True)

        route("del")
        start = time.time()
        time.sleep(seconds)
        route("add")
        return start, time.time()

    def wait_for(
        self,
        path: Path,
        predicate: Callable[[list[Record]], bool],
        timeout: float,
        what: str,
        watch: Sequence[Process] = (),
    ) -> list[Record]:
        """Poll the recording until `predicate(records)` holds; fail with the logs if not."""
        deadline = time.monotonic() + timeout
        while True:
            records = read_jsonl(path)
            if predicate(records):
                return records
            dead = [p for p in watch if not p.alive()]
            if dead or time.monotonic() > deadline:
                reason = f"{dead[0].name} exited" if dead else f"timeout {timeout} s"
                raise AssertionError(f"waiting for {what}: {reason}\n{self.logs()}")
            time.sleep(0.05)

    def wait_robot_state(self, path: Path, timeout: float = 30.0) -> None:
        sims = [p for p in self.processes if p.name.startswith("sim") and p.alive()]
        self.wait_for(
            path, lambda r: bool(of_type(r, "RobotState")), timeout, "RobotState", watch=sims
        )

    def logs(self, tail: int = 3000) -> str:
        return "\n".join(f"--- {p.name} ---\n{p.log()[-tail:]}" for p in self.processes)

    def close(self) -> None:
        """SIGTERM to every process still running (the last started first), then reap them:
        they shut down side by side, not one after the other."""
        running = [p for p in reversed(self.processes) if p.alive()]
        for process in running:
            with contextlib.suppress(ProcessLookupError):
                process.signal(signal.SIGTERM)
        deadline = time.monotonic() + 5.0
        for process in running:
            try:
                process.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.popen.kill()
                process.popen.wait(timeout=5)
