from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
LCM_URL = "udpm://239.255.76.67:7667?ttl=0"


class SimRun:
    """A real `gesture-sim` process and a real script_sender process over LCM, both in the
    test's private network namespace."""

    def __init__(self, netns, tmp_path: Path) -> None:
        self.netns = netns
        self.dir = tmp_path
        self.sim: subprocess.Popen | None = None

    wire = ("--transport", "lcm", "--lcm-url", LCM_URL)

    def start_sim(self, robot: str, *extra: str) -> subprocess.Popen:
        self.pidfile = self.dir / "sim.pid"
        self.sim_log = open(self.dir / "sim.log", "w")  # noqa: SIM115
        argv = [
            sys.executable,
            "-m",
            "gesture_teleop.sim_endpoint.cli",
            *self.wire,
            "--robot",
            robot,
            "--pidfile",
            str(self.pidfile),
            *extra,
        ]
        self.sim = self.netns.popen(argv, cwd=ROOT, stdout=self.sim_log, stderr=subprocess.STDOUT)
        return self.sim

    def send(
        self, script: dict, *, settle: float = 0.15, timeout: float = 60.0, name: str = "script"
    ):
        """Run the script sender; returns (recorded states, sent messages)."""
        path = self.dir / f"{name}.json"
        path.write_text(json.dumps(script))
        states, sent = self.dir / f"{name}_states.jsonl", self.dir / f"{name}_sent.jsonl"
        argv = [
            sys.executable,
            "-m",
            "tests.support.script_sender",
            *self.wire,
            "--wait-state",
            "20",
            "--record",
            str(states),
            "--sent-log",
            str(sent),
            "--settle",
            str(settle),
            str(path),
        ]
        proc = self.netns.run(
            argv, cwd=ROOT, capture_output=True, text=True, timeout=timeout, check=False
        )
        assert proc.returncode == 0, proc.stderr + self.log()
        from tests.support.script_sender import read_states

        return read_states(states), read_states(sent)

    def sim_pid(self) -> int:
        return int(self.pidfile.read_text())

    def stop(self) -> int:
        os.kill(self.sim_pid(), signal.SIGTERM)
        return self.sim.wait(timeout=10)

    def log(self) -> str:
        self.sim_log.flush()
        return (self.dir / "sim.log").read_text()


@pytest.fixture
def sim_run(netns, tmp_path):
    run = SimRun(netns, tmp_path)
    yield run
    if run.sim is not None and run.sim.poll() is None:
        run.sim.kill()
        run.sim.wait(timeout=10)
