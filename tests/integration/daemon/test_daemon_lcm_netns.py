"""The daemon and a receiver as two processes on real LCM multicast (udpm) inside a private
network namespace: the receiver's own codec and freshness checks accept every command."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

URL = "udpm://239.255.76.67:7667?ttl=0"
RECEIVER = """
import json, signal, sys, time
from gesture_teleop.protocol.transports import open_transport
t = open_transport("lcm", url=sys.argv[1])
got = []
t.subscribe(lambda m: got.append((time.time(), type(m).__name__, getattr(m, "v", None),
                                  m.valid, getattr(m, "state", None))))
end = time.monotonic() + float(sys.argv[2])
signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))  # the test is done: report
try:
    while time.monotonic() < end:
        t.poll(0.05)
finally:
    print(json.dumps({"got": got, "rejected": t.rejects.total}))
"""


@pytest.mark.netns
def test_daemon_to_receiver_over_udpm(netns, husky_trace: Path) -> None:
    receiver = netns.popen(
        [sys.executable, "-c", RECEIVER, URL, "20"], stdout=subprocess.PIPE, text=True
    )
    time.sleep(0.5)
    daemon = netns.popen(
        [sys.executable, "-m", "gesture_teleop.daemon.cli", "--transport", "lcm",
         "--lcm-url", URL, "--source", str(husky_trace), "--loop-source"],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    time.sleep(4.0)
    daemon.send_signal(signal.SIGTERM)
    _, err = daemon.communicate(timeout=10)
    assert daemon.returncode == 0, err
    time.sleep(0.3)  # the daemon's last datagrams (its stop) are in (was: a fixed 6 s receiver)
    receiver.send_signal(signal.SIGTERM)
    out, _ = receiver.communicate(timeout=15)
    result = json.loads(out)
    assert result["rejected"] == 0
    base = [g for g in result["got"] if g[1] == "BaseVelocity"]
    beats = [g for g in result["got"] if g[1] == "Heartbeat"]
    assert len(base) > 30 and beats
    assert all(g[3] for g in base)  # valid
    assert base[-1][2] == 0.0  # the stop on SIGTERM arrived
    span = base[-1][0] - base[0][0]
    assert 20 <= (len(base) - 3) / span <= 36  # 30 Hz (slack for a loaded machine)
