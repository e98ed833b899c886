"""The endpoint as a separate process, driven by another process over real LCM (and CAN)
in a private network namespace."""

from __future__ import annotations

import math
import os
import signal
import time

import pytest

pytestmark = [pytest.mark.netns, pytest.mark.slow]

STOP = {"type": "BaseVelocity"}
# A robot takes motion from a new sender only after a zero/hold (protocol/authority.py).
ZERO_FIRST = {"duration": 0.2, "messages": [STOP], "once": False}


def seg(duration, *messages, once=False):
    return {"duration": duration, "messages": list(messages), "once": once}


def cartesian(x, y, z):
    return {"type": "ArmTarget", "mode": "CARTESIAN", "ee_position": [x, y, z]}


def test_husky_drive_and_grasp_over_lcm(sim_run):
    """Drive ~0.82 m towards the block on its stand, then (like an operator watching the
    robot) place the gripper over the block from the reported odometry, close, lift: the
    floor scene's success check (block held off the stand by two fingers) must report it."""
    sim_run.start_sim("husky_vx300", "--snapshot-dir", str(sim_run.dir / "snaps"))
    drive = {
        "rate_hz": 50,
        "segments": [
            seg(0.5, STOP, {"type": "Gripper", "action": "OPEN"}),
            seg(2.05, {"type": "BaseVelocity", "v": 0.4}),
            seg(0.5, STOP),
        ],
    }
    states, _ = sim_run.send(drive, name="drive")
    assert not any(s["task_success"] for s in states)
    parked = states[-1]
    assert parked["base_x"] == pytest.approx(0.82, abs=0.08)
    assert abs(parked["base_y"]) < 0.01 and abs(parked["base_yaw"]) < 0.01
    x = 1.5 - parked["base_x"]  # the block (world x = 1.5) in the robot base frame
    grasp = {
        "rate_hz": 50,
        "segments": [
            seg(2.0, STOP, cartesian(x, 0.0, 0.45)),
            seg(1.5, STOP, cartesian(x, 0.0, 0.335)),
            seg(1.0, STOP, {"type": "Gripper", "action": "CLOSE"}),
            seg(2.0, STOP, cartesian(x, 0.0, 0.45)),
            seg(0.4, STOP),
        ],
    }
    states, sent = sim_run.send(grasp, settle=0.6, name="grasp")
    assert len(states) > 300  # ~50 Hz for ~7 s
    assert not states[0]["task_success"]
    last_sent = sent[-1]["send_wall"]
    held = [s for s in states if s["recv_wall"] < last_sent][-1]
    assert held["task_success"], held
    assert held["watchdog"] == "OK" and not held["ik_clamped"]
    assert 0.3 < held["gripper_opening"] < 0.8  # closed on a 40 mm block, not empty
    # the sender has gone quiet: the watchdog trips, the arm holds and keeps the grasp
    final = states[-1]
    assert final["watchdog"] == "TRIPPED" and final["task_success"]

    os.kill(sim_run.sim_pid(), signal.SIGUSR1)
    deadline = time.monotonic() + 5
    while not list((sim_run.dir / "snaps").glob("floor_*.png")) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert list((sim_run.dir / "snaps").glob("floor_*.png")), sim_run.log()
    assert sim_run.stop() == 0, sim_run.log()


def test_watchdog_stops_the_base_in_wall_time(sim_run):
    """Realtime endpoint: the first TRIPPED state arrives within 250 ms + one tick (+ one
    state period and the wire) of the last base command sent, and the base stops."""
    sim_run.start_sim("husky_vx300")
    script = {
        "rate_hz": 50,
        "segments": [
            ZERO_FIRST,
            seg(1.5, {"type": "BaseVelocity", "v": -1.0}),
            seg(1.2),  # silence: the operator side has died
        ],
    }
    states, sent = sim_run.send(script)
    last_sent = max(m["send_wall"] for m in sent if m["type"] == "BaseVelocity")
    moving = [s for s in states if s["recv_wall"] < last_sent]
    assert moving[-1]["watchdog"] == "OK" and moving[-1]["base_v"] < -0.9
    tripped = [s for s in states if s["watchdog"] == "TRIPPED"]
    assert tripped, "watchdog never tripped"
    delay = tripped[0]["recv_wall"] - last_sent
    # + one tick, + one state period (the trip shows in the next RobotState), + 50 ms for the
    # wire and the scheduling of two processes on a shared 2-core machine
    assert 0.25 - 0.02 <= delay <= 0.25 + 1 / 240 + 1 / 50 + 0.05, delay
    # deadman brake: the state that reports the trip already shows the base at rest
    # (below 0.03 m/s: the chassis settles from a small contact bounce within a few ticks)
    assert abs(tripped[0]["base_v"]) < 0.03, tripped[0]
    after = [s for s in states if s["recv_wall"] >= tripped[0]["recv_wall"]]
    assert after and all(abs(s["base_v"]) < 0.03 for s in after)
    assert sim_run.stop() == 0


def test_bad_messages_are_counted_and_never_move_anything(sim_run):
    sim_run.start_sim("stretch")
    script = {
        "rate_hz": 50,
        "segments": [
            seg(0.3, STOP),
            seg(
                1.5,
                STOP,
                {"raw_hex": "00" * 12, "channel_of": "BaseVelocity"},
                {"encode": {"type": "RobotState"}, "channel_of": "ArmTarget"},
                {"replay": "BaseVelocity"},
                {"type": "BaseVelocity", "v": 0.3, "valid": False},
                {
                    "type": "ArmTarget",
                    "joint_mask": 7,
                    "joint_positions": [1.0, 0.5, 1.0, 0, 0, 0, 0],
                    "valid": False,
                },
            ),
            seg(0.3, STOP),
        ],
    }
    states, _ = sim_run.send(script)
    final = states[-1]
    rejected = final["rejected"]
    assert rejected["wrong_type"] >= 60 and rejected["stale_counter"] >= 60, rejected
    assert rejected["malformed"] + rejected["wrong_type"] >= 2 * 60, rejected
    assert math.hypot(final["base_x"], final["base_y"]) < 0.005
    home = (0.3, 0.0, 0.0)
    assert all(abs(q - h) < 0.003 for q, h in zip(final["joint_positions"], home, strict=False))
    assert final["watchdog"] == "OK"
    assert sim_run.stop() == 0


def test_stretch_commands_over_lcm_move_their_joints(sim_run):
    sim_run.start_sim("stretch")
    script = {
        "rate_hz": 50,
        "segments": [
            ZERO_FIRST,
            seg(1.5, {"type": "BaseVelocity", "v": 0.2}),
            seg(
                2.5,
                STOP,
                {
                    "type": "ArmTarget",
                    "joint_mask": 3,
                    "joint_positions": [0.6, 0.3, 0, 0, 0, 0, 0],
                },
            ),
            seg(1.0, STOP, {"type": "Gripper", "action": "CLOSE"}),
        ],
    }
    states, sent = sim_run.send(script)
    t_arm = min(m["send_wall"] for m in sent if m["type"] == "ArmTarget")
    before_arm = [s for s in states if s["recv_wall"] < t_arm][-1]
    final = states[-1]
    assert before_arm["base_x"] > 0.15
    assert before_arm["joint_positions"][:3] == pytest.approx([0.3, 0.0, 0.0], abs=0.003)
    # stopped with Stretch's 0.3 m/s^2: another v^2 / 2a = 0.067 m, then still
    assert final["base_x"] == pytest.approx(before_arm["base_x"] + 0.2**2 / 0.6, abs=0.02)
    assert abs(final["base_v"]) < 0.01
    assert final["joint_positions"][:3] == pytest.approx([0.6, 0.3, 0.0], abs=0.01)
    assert final["gripper_opening"] < 0.05
    assert sim_run.stop() == 0


def test_stretch_over_can_udp_multicast(sim_run):
    """The same endpoint over the CAN transport (python-can udp_multicast in the namespace;
    socketcan can0 on real buses): base and lift move, the state comes back."""
    sim_run.wire = ("--transport", "can", "--can-interface", "udp_multicast")
    sim_run.start_sim("stretch")
    script = {
        "rate_hz": 50,
        "segments": [
            ZERO_FIRST,
            seg(
                1.5,
                {"type": "BaseVelocity", "v": 0.2},
                {"type": "ArmTarget", "joint_mask": 1, "joint_positions": [0.5, 0, 0, 0, 0, 0, 0]},
            ),
            seg(1.0, STOP),
        ],
    }
    states, _ = sim_run.send(script)
    final = states[-1]
    assert final["watchdog"] == "OK"
    assert final["base_x"] == pytest.approx(0.2 * 1.5, abs=0.05)  # ramps cancel out
    assert final["joint_positions"][0] == pytest.approx(0.5, abs=0.01)
    assert sim_run.stop() == 0
