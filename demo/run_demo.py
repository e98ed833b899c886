"""Interim `make demo`: the protocol round trip, end to end, in two real processes.

A daemon-side publisher sends every message type and an endpoint-side receiver
checks what arrived (in order, none lost, payloads intact), over LCM udpm and
then CAN (python-can udp_multicast). As root it runs inside a private network
namespace it creates and deletes (`ip netns`), so no multicast leaves the
machine; otherwise it runs LCM only, on the host, with ttl=0.
Later issues replace this with the real daemon -> PyBullet demo.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
import uuid

ROUNDS = 25
TOOL = [sys.executable, "-m", "gesture_teleop.tools.roundtrip"]
LCM_FLAGS = ["--transport", "lcm", "--lcm-url", "udpm://239.255.76.67:7667?ttl=0"]
CAN_FLAGS = ["--transport", "can", "--can-interface", "udp_multicast"]


class Namespace:
    """A private network namespace with multicast on lo (like tests/support/netns.py)."""

    def __init__(self) -> None:
        self.name = f"gt-demo-{uuid.uuid4().hex[:8]}"
        subprocess.run(["ip", "netns", "add", self.name], check=True)
        for cmd in (
            ["link", "set", "lo", "up"],
            ["link", "set", "lo", "multicast", "on"],
            ["route", "add", "224.0.0.0/4", "dev", "lo"],
        ):
            subprocess.run(["ip", "-n", self.name, *cmd], check=True)

    def wrap(self, argv: list[str]) -> list[str]:
        return ["ip", "netns", "exec", self.name, *argv]

    def close(self) -> None:
        subprocess.run(["ip", "netns", "delete", self.name], capture_output=True)


def exchange(label: str, flags: list[str], wrap) -> bool:
    from gesture_teleop.protocol.messages import ALL_MESSAGE_TYPES
    from gesture_teleop.tools.roundtrip import sample_messages

    expected = [[type(m).__name__, m.seq] for m in sample_messages(ROUNDS, 0)]
    start = time.monotonic()
    receiver = subprocess.Popen(
        wrap([*TOOL, "receive", "--rounds", str(ROUNDS), "--count", str(len(expected)), *flags]),
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        if receiver.stdout.readline().strip() != "READY":
            print(f"{label}: the endpoint-side receiver did not start")
            return False
        subprocess.run(wrap([*TOOL, "publish", "--rounds", str(ROUNDS), *flags]), check=True)
        out, _ = receiver.communicate(timeout=20)
    finally:
        if receiver.poll() is None:
            receiver.kill()
    result = json.loads(out.strip().splitlines()[-1])
    elapsed = time.monotonic() - start
    received = result["received"]
    ok = received == expected and result["payload_mismatches"] == 0
    rejects = sum(result["rejects"].values())
    print(
        f"{label:<24} {len(received):>4}/{len(expected)} messages of {len(ALL_MESSAGE_TYPES)} "
        f"types, in order: {'yes' if received == expected else 'NO'}, payloads intact: "
        f"{'yes' if result['payload_mismatches'] == 0 else 'NO'}, rejects: {rejects}, "
        f"{elapsed:.1f} s"
    )
    return ok


def main() -> int:
    print("gesture-teleop interim demo: protocol round trip, daemon side -> endpoint side")
    namespace = None
    if os.geteuid() == 0 and shutil.which("ip"):
        namespace = Namespace()
        print(f"private network namespace: {namespace.name}")
        wrap = namespace.wrap
    else:
        print("not root: LCM only, on the host with ttl=0 (CAN needs a private namespace)")
        wrap = list
    try:
        results = [exchange("LCM udpm", LCM_FLAGS, wrap)]
        if namespace is not None:
            results.append(exchange("CAN udp_multicast", CAN_FLAGS, wrap))
    finally:
        if namespace is not None:
            namespace.close()
    print("demo:", "OK" if all(results) else "FAILED")
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
