"""What the robot's view costs the endpoint: gesture-sim's CPU (its own process and the
renderer child) with the view off, at the default budget and unbudgeted, over LCM in a
private network namespace (needs root).

    .venv/bin/python bench/view_cost.py [--robot husky_vx300] [--seconds 20]

For each run: the endpoint tree's CPU as a fraction of one core over a steady window
(after start-up), the view frames per second it published (an LCM view listener counts
them; it also asks for them, without a listener nothing is rendered) and the physics
loop's overruns. Target: the view costs <= 10 % of one core.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

BIN = Path(sys.executable).parent
URL = "udpm://239.255.76.67:7667?ttl=0"
COUNTER = """
import sys, time
from gesture_teleop.protocol.transports import open_transport
t = open_transport("lcm", url=sys.argv[1])
n = [0]
t.subscribe_view(lambda f: n.__setitem__(0, n[0] + 1))
time.sleep(float(sys.argv[2])); n0 = n[0]; print("WINDOW", flush=True)
time.sleep(float(sys.argv[3])); print(n[0] - n0, flush=True); t.close()
"""
WARMUP_S = 8.0  # start-up (world, then the renderer once the viewer asks) is not the cost


def tree_cpu_s(pid: int) -> float:
    total, stack = 0.0, [pid]
    while stack:
        current = stack.pop()
        try:
            fields = Path(f"/proc/{current}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
            for task in Path(f"/proc/{current}/task").iterdir():
                stack += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            continue
    return total


def real_pid(popen: subprocess.Popen) -> int:
    time.sleep(0.5)
    if Path(f"/proc/{popen.pid}/comm").read_text().strip() != "ip":
        return popen.pid
    return int(Path(f"/proc/{popen.pid}/task/{popen.pid}/children").read_text().split()[0])


def run(ns: str, robot: str, seconds: float, view_args: list[str]) -> dict:
    wrap = ["ip", "netns", "exec", ns]
    sim = subprocess.Popen(
        [*wrap, str(BIN / "gesture-sim"), "--transport", "lcm", "--lcm-url", URL,
         "--robot", robot, *view_args],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    pid = real_pid(sim)
    counter = subprocess.Popen(
        [*wrap, sys.executable, "-c", COUNTER, URL, str(WARMUP_S), str(seconds)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert counter.stdout.readline().strip() == "WINDOW"
    cpu0, t0 = tree_cpu_s(pid), time.monotonic()
    frames = int(counter.stdout.readline().strip() or 0)
    cpu1, t1 = tree_cpu_s(pid), time.monotonic()
    counter.wait(timeout=10)
    sim.terminate()
    log = sim.communicate(timeout=20)[1]
    overruns = next(
        (int(line.split(" overruns")[0].rsplit(", ", 1)[1]) for line in log.splitlines()
         if " overruns" in line),
        -1,
    )  # fmt: skip
    return {
        "core": (cpu1 - cpu0) / (t1 - t0),
        "fps": frames / seconds,
        "overruns": overruns,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="husky_vx300")
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    if os.geteuid() != 0:
        print("SKIPPED: needs root (the benchmark runs inside a private network namespace)")
        return 0
    print(f"load before: {Path('/proc/loadavg').read_text().strip()}")
    ns = f"gt-view-{uuid.uuid4().hex[:8]}"
    subprocess.run(["ip", "netns", "add", ns], check=True)
    try:
        for cmd in (("link", "set", "lo", "up"), ("link", "set", "lo", "multicast", "on"),
                    ("route", "add", "224.0.0.0/4", "dev", "lo")):  # fmt: skip
            subprocess.run(["ip", "-n", ns, *cmd], check=True)
        runs = {
            "view off": ["--view-rate", "0"],
            "view 10 Hz, budget 10 % (default)": [],
            "view 10 Hz, no budget": ["--view-cpu", "1.0"],
            "view 10 Hz 160x120, budget 10 %": ["--view-size", "160x120"],
        }
        base = None
        for label, view_args in runs.items():
            r = run(ns, args.robot, args.seconds, view_args)
            base = r["core"] if base is None else base
            print(
                f"{label:<36} endpoint {100 * r['core']:5.1f} % of a core "
                f"(view {100 * (r['core'] - base):+5.1f} %), {r['fps']:4.1f} frames/s, "
                f"{r['overruns']} overruns",
                flush=True,
            )
    finally:
        subprocess.run(["ip", "netns", "delete", ns], capture_output=True)
    print(f"load after: {Path('/proc/loadavg').read_text().strip()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
