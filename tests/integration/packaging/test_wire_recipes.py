"""The docs/PROTOCOL.md recipes for standard tools, run for real inside a private network
namespace: `lcm-logger` records our LCM traffic (every event decodes with our types), and
`python -m can.logger` records our CAN traffic in candump's log format, which
`cantools decode $(gesture-daemon protocol path --dbc)` decodes. The traffic comes from a
separate publisher process (tools/roundtrip.py, every message type)."""

from __future__ import annotations

import importlib
import signal
import subprocess
import sys
import time
from pathlib import Path

import lcm
import pytest
from gesture_teleop.protocol.channels import channel_name
from gesture_teleop.protocol.messages import ALL_MESSAGE_TYPES

BIN = Path(sys.executable).parent
# paced: LCM over UDP may drop a burst under load (lcm-logger is one more reader)
PUBLISH = [sys.executable, "-m", "gesture_teleop.tools.roundtrip", "publish", "--rounds", "3",
           "--interval", "0.01"]  # fmt: skip
LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
pytestmark = pytest.mark.netns


def record(netns, logger: list[str], publisher: list[str], log: Path) -> None:
    proc = netns.popen(logger, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 20
    while not log.exists() and time.monotonic() < deadline:  # the logger is listening
        time.sleep(0.05)
    time.sleep(0.3)
    netns.run(publisher, timeout=60, capture_output=True)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    assert log.exists(), out + err


def test_lcm_logger_records_every_channel(netns, tmp_path: Path) -> None:
    log = tmp_path / "gt.lcmlog"
    record(netns, [str(BIN / "lcm-logger"), "--lcm-url", LCM_URL, "-c", "GT_.*", str(log)],
           [*PUBLISH, "--transport", "lcm", "--lcm-url", LCM_URL], log)  # fmt: skip
    by_channel = {channel_name(t): t.__name__ for t in ALL_MESSAGE_TYPES}
    seen: set[str] = set()
    for event in lcm.EventLog(str(log), "r"):
        _lcm_type(event.channel).decode(event.data)  # raises on a fingerprint/size mismatch
        seen.add(by_channel[event.channel])
    assert seen == set(by_channel.values())


def _lcm_type(channel: str):
    name = {
        "BASE_VELOCITY": "base_velocity_t",
        "ARM_TARGET": "arm_target_t",
        "GRIPPER": "gripper_t",
        "HAND_JOINTS": "hand_joints_t",
        "MODE_STATE": "mode_state_t",
        "ESTOP": "estop_t",
        "HEARTBEAT": "heartbeat_t",
        "ROBOT_STATE": "robot_state_t",
    }[channel.removeprefix("GT_")]  # fmt: skip  (docs/PROTOCOL.md's channel table)
    module = importlib.import_module(f"gesture_teleop.protocol.lcmtypes.{name}")
    return getattr(module, name)


def test_can_logger_log_decodes_with_cantools_and_the_installed_dbc(netns, tmp_path: Path) -> None:
    log = tmp_path / "gt.log"
    record(netns, [sys.executable, "-m", "can.logger", "-i", "udp_multicast", "-c",
                   "239.74.163.2", "-f", str(log)],
           [*PUBLISH, "--transport", "can", "--can-interface", "udp_multicast"], log)  # fmt: skip
    dbc = subprocess.run(
        [BIN / "gesture-daemon", "protocol", "path", "--dbc"], capture_output=True, text=True
    ).stdout.strip()
    decoded = subprocess.run(
        [BIN / "cantools", "decode", "--single-line", dbc], stdin=log.open(),
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert decoded.returncode == 0, decoded.stderr
    frames = [line for line in decoded.stdout.splitlines() if line.strip()]
    assert len(frames) == len(log.read_text().splitlines()) and frames
    names = {line.split("::", 1)[1].split("(", 1)[0].strip() for line in frames}
    assert {"BASE_VELOCITY", "ESTOP", "HEARTBEAT_0", "ROBOT_STATE_0"} <= names, names
    assert not [line for line in frames if "Unknown frame id" in line]
