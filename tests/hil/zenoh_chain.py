"""The HIL chain over Zenoh: gesture-router, gesture-sim, gesture-daemon and a bus recorder as
separate processes over real TCP (or mutual TLS) on loopback in the test's namespace, and an
impairment relay (tests/support/impair.py) where a test wants a bad network.

Every process is a Zenoh client of the router; each names its robot (``--robot-name``).
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from tests.hil.chain import ROOT, VENV_BIN, Chain, Process

ROUTER_PORT = 7447
RELAY_PORT = 17447
DEPLOY_TLS = ROOT / "deploy" / "tls"
MDWE = [sys.executable, str(ROOT / "tests/support/mdwe.py")]  # the unit's W^X rules


@dataclass
class Tls:
    """The deployment's own CA script and JSON5 templates, pointed at a temp folder."""

    folder: Path

    @classmethod
    def make(cls, folder: Path, members: tuple[str, ...]) -> Tls:
        subprocess.run(
            [str(DEPLOY_TLS / "make-certs.sh"), str(folder), "localhost", *members],
            check=True,
            capture_output=True,
        )
        return cls(folder)

    def router_config(self, port: int = ROUTER_PORT) -> Path:
        text = (DEPLOY_TLS / "router.json5").read_text()
        text = text.replace("/run/credentials/gesture-router.service/", f"{self.folder}/")
        text = text.replace("/etc/gesture-teleop/tls/", f"{self.folder}/")
        text = text.replace("tls/[::]:7447", f"tls/127.0.0.1:{port}")
        path = self.folder / "router.json5"
        path.write_text(text)
        return path

    def member_config(self, member: str, port: int = ROUTER_PORT, ca: Path | None = None) -> Path:
        text = (DEPLOY_TLS / "member.json5").read_text()
        text = text.replace("/etc/gesture-teleop/tls/MEMBER", f"{self.folder}/{member}")
        text = text.replace("/etc/gesture-teleop/tls/ca.pem", str(ca or self.folder / "ca.pem"))
        text = text.replace("router.example.org:7447", f"localhost:{port}")
        path = self.folder / f"{member}.json5"
        path.write_text(text)
        return path


class ZenohChain(Chain):
    """`Chain` with a router; `wire_args` are set per process (robot name, endpoint, TLS)."""

    def __init__(self, netns, workdir: Path, tls: Tls | None = None) -> None:
        super().__init__(netns, workdir, "lcm")
        self.tls = tls
        self.wire = "zenoh-tls" if tls else "zenoh"
        self.router: Process | None = None

    def zenoh_args(self, robot: str, member: str = "", port: int = ROUTER_PORT) -> tuple:
        args = ("--transport", "zenoh", "--robot-name", robot)
        if self.tls is not None:
            return (*args, "--zenoh-config", str(self.tls.member_config(member, port)))
        return (*args, "--zenoh-mode", "client", "--zenoh-connect", f"tcp/127.0.0.1:{port}")

    def start_router(self, name: str = "router") -> Process:
        argv = [*MDWE, str(VENV_BIN / "gesture-router")]
        if self.tls is not None:
            argv += ["--config", str(self.tls.router_config())]
        else:
            argv += ["--listen", f"tcp/127.0.0.1:{ROUTER_PORT}"]
        self.router = self.start(name, argv)
        self.wait_log(self.router, "listening on", 20)
        return self.router

    def wait_log(self, process: Process, text: str, timeout: float) -> float:
        deadline = time.monotonic() + timeout
        while text not in process.log():
            if not process.alive() or time.monotonic() > deadline:
                raise AssertionError(f"{process.name}: no {text!r}\n{self.logs()}")
            time.sleep(0.05)
        return time.time()

    def start_sim_on(self, robot_name: str, robot: str, *extra: str, name: str = "sim") -> Process:
        self.wire_args = self.zenoh_args(robot_name, member=f"robot-{robot_name}")
        return self.start_sim(robot, *extra, name=name)

    def start_daemon_on(
        self, robot_name: str, source, profile: str, *extra: str, name: str = "daemon", port=None
    ) -> Process:
        self.wire_args = self.zenoh_args(robot_name, member="board-01", port=port or ROUTER_PORT)
        return self.start_daemon(source, profile, *extra, name=name)

    def start_recorder_on(self, robot_name: str, name: str = "bus") -> Path:
        self.wire_args = self.zenoh_args(robot_name, member="board-01")
        return self.start_recorder(name=name)

    def start_robot_on(self, name: str = "r1", robot: str = "husky_vx300", *extra: str) -> Path:
        """A bus recorder and a gesture-sim on robot `name`; returns the recording once the
        first RobotState is in it."""
        bus = self.start_recorder_on(name, name=f"bus_{name}")
        self.start_sim_on(name, robot, *extra, name=f"sim_{name}")
        self.wait_robot_state(bus)
        return bus

    def sim(self, name: str = "r1") -> Process:
        return next(p for p in reversed(self.processes) if p.name == f"sim_{name}")

    def start_script_on(self, robot_name: str, name: str, script: dict, **kwargs):
        """A tests.support.script_sender on robot `robot_name` (see Chain.start_script)."""
        self.wire_args = self.zenoh_args(robot_name, member="board-01")
        return self.start_script(name, script, **kwargs)

    def start_capture_on(self, robot_name: str, path: Path, name: str = "capture") -> Process:
        """Raw Zenoh traffic of one robot into `path` (tests.support.zenoh_capture)."""
        argv = [sys.executable, "-m", "tests.support.zenoh_capture", "record", str(path)]
        process = self.start(name, [*argv, *self.zenoh_args(robot_name, "board-01")[2:]])
        self.wait_log(process, "recording", 20)
        return process

    def start_replay_on(
        self, robot_name: str, path: Path, speed: float = 1.0, name: str = "replay"
    ) -> Process:
        argv = [sys.executable, "-m", "tests.support.zenoh_capture", "replay", str(path)]
        argv += ["--speed", str(speed), *self.zenoh_args(robot_name, "board-01")[2:]]
        return self.start(name, argv)

    def robots(self) -> list[list[str]]:
        """`gesture-daemon robots` on this router: [name, profile, lease holder] rows."""
        listing = self.netns.run(
            [str(VENV_BIN / "gesture-daemon"), "robots", *self.zenoh_args("ops", "board-01")[2:]],
            capture_output=True,
            text=True,
        )
        assert listing.returncode == 0, listing.stderr
        return [line.split() for line in listing.stdout.splitlines()[1:]]

    def start_relay(self, delay_ms: float = 0, jitter_ms: float = 0, seed: int = 1) -> Relay:
        argv = [
            sys.executable, "-m", "tests.support.impair",
            "--listen", f"127.0.0.1:{RELAY_PORT}", "--target", f"127.0.0.1:{ROUTER_PORT}",
            "--delay-ms", str(delay_ms), "--jitter-ms", str(jitter_ms), "--seed", str(seed),
        ]  # fmt: skip
        popen = self.netns.popen(
            argv, cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        relay = Relay(popen)
        assert popen.stdout.readline().strip() == "READY"
        return relay


class Relay:
    def __init__(self, popen: subprocess.Popen) -> None:
        self.popen = popen

    def send(self, command: str) -> None:
        self.popen.stdin.write(command + "\n")
        self.popen.stdin.flush()
        answer = self.popen.stdout.readline().strip()
        assert answer == f"OK {command}", answer

    def close(self) -> None:
        if self.popen.poll() is None:
            with contextlib.suppress(BrokenPipeError, AssertionError):
                self.send("quit")
            try:
                self.popen.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.popen.kill()


def sim_summary(log: str) -> dict[str, float]:
    """The endpoint's exit lines: applied count and command age (sender stamp -> received)."""
    out: dict[str, float] = {}
    for line in log.splitlines():
        if "commands applied" in line:
            out["applied"] = float(line.split("sim time: ")[1].split(" commands")[0])
        if "command age" in line:
            for key in ("median", "p99", "max"):
                out[f"age_{key}_ms"] = float(line.split(f"{key} ")[1].split(" ms")[0])
    return out


def fetch_json(netns, url: str) -> dict:
    code = (
        "import sys, urllib.request; "
        f"sys.stdout.write(urllib.request.urlopen({url!r}, timeout=5).read().decode())"
    )
    out = netns.run([sys.executable, "-c", code], capture_output=True, text=True).stdout
    return json.loads(out)
