"""A third process floods the bus with malformed and replayed traffic while two real
processes exchange every message type: nothing bad is applied, nothing good is lost."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from gesture_teleop.protocol.messages import ALL_MESSAGE_TYPES
from gesture_teleop.tools.roundtrip import sample_messages

ROUNDS = 30
TOOL = [sys.executable, "-m", "gesture_teleop.tools.roundtrip"]
FLOOD = [sys.executable, "-m", "gesture_teleop.tools.flood"]
TRANSPORTS = {
    "lcm-udpm": ["--transport", "lcm", "--lcm-url", "udpm://239.255.76.67:7667?ttl=0"],
    "can-udp_multicast": ["--transport", "can", "--can-interface", "udp_multicast"],
}


@pytest.mark.netns
@pytest.mark.parametrize("flags", TRANSPORTS.values(), ids=TRANSPORTS.keys())
def test_flood_is_rejected_and_counted_while_real_traffic_passes(netns, flags) -> None:
    expected = [[type(m).__name__, m.seq] for m in sample_messages(ROUNDS, 0)]
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    receiver = netns.popen(
        [*TOOL, "receive", "--rounds", str(ROUNDS), "--count", str(len(expected)), *flags],
        **pipes,
    )
    assert receiver.stdout.readline().strip() == "READY"
    flood = netns.popen(
        [*FLOOD, "--capture", "0.2", "--duration", "2.5", "--rate", "800", *flags], **pipes
    )
    publisher = netns.popen(
        [*TOOL, "publish", "--rounds", str(ROUNDS), "--interval", "0.008", *flags], **pipes
    )
    assert publisher.wait(timeout=30) == 0, publisher.stderr.read()
    out, _ = receiver.communicate(timeout=30)
    flood_out, flood_err = flood.communicate(timeout=30)
    summary = json.loads(flood_out.strip().splitlines()[-1])
    result = json.loads(out.strip().splitlines()[-1])
    assert summary["sent"] > 500, flood_err
    assert result["received"] == expected  # all, in order, none lost
    assert result["payload_mismatches"] == 0, result["first_mismatch"]
    rejects = result["rejects"]
    assert rejects["stale_counter"] > 0 and sum(rejects.values()) > 300, rejects
    assert len(ALL_MESSAGE_TYPES) * ROUNDS == len(result["received"])
