"""Two real processes exchange every message type over LCM udpm and CAN udp_multicast,
inside a private network namespace: everything arrives, in order, none lost."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from gesture_teleop.protocol.messages import ALL_MESSAGE_TYPES
from gesture_teleop.tools.roundtrip import sample_messages

ROUNDS = 20  # > 16: the CAN receiver unwraps the 4-bit counter into seq
TOOL = [sys.executable, "-m", "gesture_teleop.tools.roundtrip"]

TRANSPORTS = {
    "lcm-udpm": ["--transport", "lcm", "--lcm-url", "udpm://239.255.76.67:7667?ttl=0"],
    "can-udp_multicast": ["--transport", "can", "--can-interface", "udp_multicast"],
}


def _exchange(netns, flags: list[str]) -> dict:
    expected = len(ALL_MESSAGE_TYPES) * ROUNDS
    receiver = netns.popen(
        [*TOOL, "receive", "--rounds", str(ROUNDS), "--count", str(expected), *flags],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert receiver.stdout.readline().strip() == "READY"
    netns.run([*TOOL, "publish", "--rounds", str(ROUNDS), *flags], timeout=30)
    out, err = receiver.communicate(timeout=30)
    assert receiver.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.netns
@pytest.mark.parametrize("flags", TRANSPORTS.values(), ids=TRANSPORTS.keys())
def test_every_message_type_arrives_in_order_none_lost(netns, flags: list[str]) -> None:
    result = _exchange(netns, flags)
    expected = [[type(m).__name__, m.seq] for m in sample_messages(ROUNDS, 0)]
    assert result["received"] == expected
    assert result["payload_mismatches"] == 0, result["first_mismatch"]
    assert sum(result["rejects"].values()) == 0
