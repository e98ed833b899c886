"""Publish -> receive latency between two processes, over LCM udpm and CAN udp_multicast,
inside a private network namespace (needs root).

    .venv/bin/python bench/protocol_latency.py [--rounds N]

A `ping` process publishes BaseVelocity; an `echo` process answers each with a
Gripper; the ping side times the round trip. One-way latency = RTT / 2. Every message
is signed and checked (protocol version 2; the MAC runs with or without a key). Two
runs per wire: the BaseVelocity alone, and first in a daemon-like cycle (base, arm,
hand, mode): on CAN the authenticator frame closes the cycle, so the base waits for the
rest of it; the difference is the latency the per-cycle authentication adds.
Target: median one-way < 1 ms; the added command latency < 1 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import uuid

TOOL = [sys.executable, "-m", "gesture_teleop.protocol.roundtrip"]
WIRES = {
    "LCM udpm": ["--transport", "lcm", "--lcm-url", "udpm://239.255.76.67:7667?ttl=0"],
    "CAN udp_multicast": ["--transport", "can", "--can-interface", "udp_multicast"],
}


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True)


def _ping(ns: str, flags: list[str], args: argparse.Namespace, cycle: bool) -> dict:
    wrap = ["ip", "netns", "exec", ns]
    echo = subprocess.Popen(
        [*wrap, *TOOL, "echo", "--timeout", "600", *flags], stdout=subprocess.PIPE, text=True
    )
    try:
        assert echo.stdout.readline().strip() == "READY"
        ping = ["ping", "--rounds", str(args.rounds), "--interval", str(args.interval)]
        ping += ["--cycle"] if cycle else []
        out = subprocess.run(
            [*wrap, *TOOL, *ping, *flags], check=True, capture_output=True, text=True
        ).stdout
    finally:
        echo.kill()
        echo.wait()
    return json.loads(out.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2000)
    parser.add_argument("--interval", type=float, default=0.002, help="s between pings")
    args = parser.parse_args()
    if os.geteuid() != 0:
        print("SKIPPED: needs root (the benchmark runs inside a private network namespace)")
        return 0
    ns = f"gt-bench-{uuid.uuid4().hex[:8]}"
    ip("netns", "add", ns)
    try:
        ip("-n", ns, "link", "set", "lo", "up")
        ip("-n", ns, "link", "set", "lo", "multicast", "on")
        ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "lo")
        for label, flags in WIRES.items():
            medians = {}
            for cycle in (False, True):
                r = _ping(ns, flags, args, cycle)
                medians[cycle] = r["one_way_median_us"]
                verdict = "met" if r["one_way_median_us"] < 1000 else "MISSED"
                what = "base in a 4-message cycle" if cycle else "base alone"
                print(
                    f"{label:<18} {what:<26} rounds {r['rounds']}, lost {r['lost']}: RTT "
                    f"median {r['rtt_median_us']:.0f} us, p99 {r['rtt_p99_us']:.0f} us; "
                    f"one-way median {r['one_way_median_us']:.0f} us (target < 1000 us: "
                    f"{verdict})"
                )
            added = medians[True] - medians[False]
            print(
                f"{label:<18} the cycle adds {added:.0f} us one-way to the base command "
                f"(target < 1000 us: {'met' if added < 1000 else 'MISSED'})"
            )
        print(f"load average: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    finally:
        subprocess.run(["ip", "netns", "delete", ns], capture_output=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
