"""Bad input through the real codec and receive path (inproc transport): rejected,
counted in RobotState, and never moving anything."""

from __future__ import annotations

import time
import uuid

import pytest
from gesture_teleop.protocol.channels import channel_name
from gesture_teleop.protocol.lcm_codec import LcmCodec
from gesture_teleop.protocol.messages import ArmTarget, BaseVelocity, RobotState
from gesture_teleop.protocol.transports import open_transport


@pytest.fixture
def bus():
    name = f"sim-{uuid.uuid4().hex[:8]}"
    opened = []

    def make():
        t = open_transport("inproc", bus=name)
        opened.append(t)
        return t

    yield make
    for t in opened:
        t.close()


def test_bad_messages_are_rejected_counted_and_inert(make_endpoint, bus):
    endpoint_side, sender = bus(), bus()
    ep = make_endpoint("husky_vx300", transport=endpoint_side)
    states: list[RobotState] = []
    sender.subscribe(states.append, (RobotState,))
    codec = LcmCodec(session=sender.session)  # raw frames of the sender's own session
    seq = 0

    def good(**fields) -> BaseVelocity:
        nonlocal seq
        seq += 1
        return BaseVelocity(seq=seq, stamp_us=time.time_ns() // 1000, **fields)

    ep.run_for(1 / 48)
    sender.poll(0.0)
    nonce = states[-1].nonce  # the robot's nonce: the good commands echo it
    first = codec.encode(good(), nonce=nonce)
    sender.publish_raw(channel_name(BaseVelocity), first)
    for _ in range(60):
        sender.publish(good(), nonce=states[-1].nonce)  # a stopped base: the watchdog is fed
        truncated = codec.encode(good(v=1.0))[:-6]
        sender.publish_raw(channel_name(BaseVelocity), truncated)
        sender.publish_raw(channel_name(BaseVelocity), b"\x00\x01garbage")
        sender.publish_raw(channel_name(BaseVelocity), first)  # replay
        wrong = codec.encode(RobotState(seq=seq, stamp_us=time.time_ns() // 1000))
        sender.publish_raw(channel_name(ArmTarget), wrong)  # a state where a target belongs
        ep.run_for(1 / 48)
        sender.poll(0.0)
    assert states, "the endpoint published no state"
    last = states[-1]
    assert last.rejected.malformed >= 60
    assert last.rejected.wrong_type >= 2 * 60
    assert last.rejected.stale_counter >= 60
    assert last.watchdog.name == "OK" and last.lease_holder == sender.session
    assert last.rejected.bad_mac == last.rejected.not_holder == 0  # the good ones all passed
    assert abs(last.base_x) < 2e-3 and abs(last.base_y) < 2e-3
    assert max(abs(q) for q in last.joint_positions[: last.n_joints]) < 2e-3
    assert last.rejected == endpoint_side.rejects
