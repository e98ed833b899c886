"""The Zenoh transport on a real Zenoh router in this process (Unix socket, no network).

What it proves: the payload is the LCM encoding and everything received goes through the
LCM receive path (validation, freshness, reject counts); one type is never delivered out of
order and poll()/fileno() keep their contract; robots' key spaces are separate; liveliness
announces robots; the view rides beside the commands without entering poll().
"""

from __future__ import annotations

import dataclasses
import json
import select
import struct
import threading
import time

import cv2
import numpy as np
import pytest
from gesture_teleop.protocol.channels import channel_name
from gesture_teleop.protocol.lcm_codec import LcmCodec
from gesture_teleop.protocol.messages import (
    ALL_MESSAGE_TYPES,
    ArmTarget,
    BaseVelocity,
    DaemonState,
    EStop,
    Gripper,
    Heartbeat,
    ModeState,
    RobotState,
)
from gesture_teleop.protocol.transports.zenoh_transport import (
    MESSAGE_KEYS,
    RobotAnnouncement,
    ZenohConfigError,
    ZenohOptions,
    ZenohTransport,
)
from gesture_teleop.protocol.view import ViewFrame
from gesture_teleop.tools.roundtrip import payload_key, sample_messages

from tests.support.zenoh_router import client, local_router, wait_until


@pytest.fixture
def router(tmp_path):
    with local_router(tmp_path) as endpoint:
        yield endpoint


@pytest.fixture
def pair(router):
    """A daemon-side and a robot-side client of robot r1, subscribed and connected."""
    daemon, robot = client(router), client(router)
    yield daemon, robot
    daemon.close()
    robot.close()


def connected(tx: ZenohTransport, rx: ZenohTransport, got: list) -> None:
    """Send probe heartbeats until one arrives (declarations propagate asynchronously).
    The probes come from a session of their own, so the real stream starts afresh."""
    probe = LcmCodec()
    seqs = iter(range(1, 10_000))

    def arrived() -> bool:
        beat = Heartbeat(seq=next(seqs), stamp_us=time.time_ns() // 1000 - 1_000_000)
        tx.publish_raw(MESSAGE_KEYS[Heartbeat], probe.encode(beat))
        return any(isinstance(m, Heartbeat) for m in got)

    assert wait_until(arrived, 5.0, poll=[rx])
    wait_until(lambda: False, 0.3, poll=[rx])  # the probes still in flight
    got.clear()


def jpeg(width: int = 32, height: int = 24) -> bytes:
    image = np.full((height, width, 3), 90, np.uint8)
    return cv2.imencode(".jpg", image)[1].tobytes()


def test_every_type_round_trips_as_the_lcm_encoding(pair) -> None:
    daemon, robot = pair
    got: list = []
    robot.subscribe(got.append)
    connected(daemon, robot, got)
    sent = sample_messages(3)
    for msg in sent:
        daemon.publish(msg)
    assert wait_until(lambda: len(got) == len(sent), poll=[robot])
    for kind in ALL_MESSAGE_TYPES:  # per type in order (priorities differ between types)
        assert [payload_key(m) for m in got if type(m) is kind] == [
            payload_key(m) for m in sent if type(m) is kind
        ]
    assert {type(m) for m in got} == set(ALL_MESSAGE_TYPES)
    assert robot.rejects.total == 0
    # the wire bytes are exactly LcmCodec's: a raw LCM payload is accepted as it is
    codec = LcmCodec()
    stamp = time.time_ns() // 1000
    robot_side: list = []
    robot.subscribe(robot_side.append, (Gripper,))
    daemon.publish_raw(
        MESSAGE_KEYS[Gripper], codec.encode(Gripper(opening=0.3, seq=5, stamp_us=stamp))
    )
    assert wait_until(lambda: any(m.opening == 0.3 for m in robot_side), poll=[robot])


def test_one_type_never_out_of_order_and_fileno_becomes_readable(pair) -> None:
    daemon, robot = pair
    got: list = []
    robot.subscribe(got.append)
    connected(daemon, robot, got)
    assert select.select([robot.fileno()], [], [], 0.0)[0] == []
    stamp = time.time_ns() // 1000
    n = 3000
    for seq in range(1, n + 1):  # a burst, interleaving priorities (commands, e-stop, status)
        daemon.publish(BaseVelocity(v=0.001 * (seq % 500), seq=seq, stamp_us=stamp + seq))
        if seq % 10 == 0:
            daemon.publish(EStop(engaged=False, seq=seq, stamp_us=stamp + seq))
            daemon.publish(Heartbeat(seq=n + seq, stamp_us=stamp + seq))
    assert select.select([robot.fileno()], [], [], 2.0)[0] == [robot.fileno()]
    wait_until(lambda: any(m.seq == n for m in got if isinstance(m, BaseVelocity)), 5.0, [robot])
    wait_until(lambda: False, 0.3, poll=[robot])
    # CongestionControl.DROP may drop part of a burst this size; it never reorders
    arrived = sum(isinstance(m, BaseVelocity) for m in got)
    print(f"\nburst of {n}: {arrived} BaseVelocity arrived")
    assert arrived > n // 10
    for kind in (BaseVelocity, EStop, Heartbeat):
        seqs = [m.seq for m in got if isinstance(m, kind)]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs), kind
    assert robot.rejects.total == 0 and robot.overflow == 0
    assert robot.poll() == 0 and select.select([robot.fileno()], [], [], 0.0)[0] == []


def test_rejects_are_counted_by_the_lcm_receive_path(pair) -> None:
    daemon, robot = pair
    got: list = []
    robot.subscribe(got.append)
    connected(daemon, robot, got)
    codec = LcmCodec()
    stamp = time.time_ns() // 1000
    good = codec.encode(BaseVelocity(v=0.2, seq=7, stamp_us=stamp))
    key = MESSAGE_KEYS[BaseVelocity]
    daemon.publish_raw(key, good)
    daemon.publish_raw(key, good)  # replay: stale
    daemon.publish_raw(key, good[:-3])  # truncated: malformed
    daemon.publish_raw(key, codec.encode(Gripper(seq=8, stamp_us=stamp)))  # wrong type
    bad = bytearray(codec.encode(BaseVelocity(v=0.2, seq=9, stamp_us=stamp)))
    bad[-8:] = struct.pack(">d", float("nan"))  # omega = NaN
    daemon.publish_raw(key, bytes(bad))
    assert wait_until(lambda: robot.rejects.total == 4, poll=[robot])
    rejects = robot.rejects
    assert (rejects.stale_counter, rejects.malformed, rejects.wrong_type) == (1, 1, 1)
    assert rejects.out_of_range == 1
    assert [m.seq for m in got] == [7]


def test_robots_never_see_each_others_commands(router) -> None:
    d1, r1 = client(router, "r1"), client(router, "r1")
    d2, r2 = client(router, "r2"), client(router, "r2")
    try:
        got1, got2 = [], []
        r1.subscribe(got1.append)
        r2.subscribe(got2.append)
        connected(d1, r1, got1)
        connected(d2, r2, got2)
        stamp = time.time_ns() // 1000
        for seq in range(1, 51):
            d1.publish(BaseVelocity(v=0.5, seq=seq, stamp_us=stamp + seq))
            d2.publish(BaseVelocity(v=-0.5, seq=seq, stamp_us=stamp + seq))
        ok = wait_until(lambda: len(got1) == 50 and len(got2) == 50, poll=[r1, r2])
        assert ok, (len(got1), len(got2), [m.seq for m in got1][:5], r1.rejects, r2.rejects)
        time.sleep(0.2)
        r1.poll(), r2.poll()
        assert {m.v for m in got1} == {0.5} and {m.v for m in got2} == {-0.5}
        assert r1.rejects.total == r2.rejects.total == 0  # nothing foreign even arrived
    finally:
        for t in (d1, r1, d2, r2):
            t.close()


def test_own_publications_are_not_received(pair) -> None:
    daemon, robot = pair
    mine: list = []
    daemon.subscribe(mine.append)
    seqs = iter(range(1, 1000))

    def state_arrived() -> bool:
        seq = next(seqs)
        daemon.publish(BaseVelocity(seq=seq, stamp_us=seq))
        robot.publish(RobotState(seq=seq, stamp_us=time.time_ns() // 1000))
        return bool(mine)

    assert wait_until(state_arrived, 5.0, poll=[daemon])
    assert {type(m) for m in mine} == {RobotState}


def test_liveliness_announces_name_profile_and_holder(router) -> None:
    robot, other, viewer = client(router, "r1"), client(router, "r2"), client(router, "ops")
    try:
        robot.announce("husky_vx300")
        other.announce("stretch")
        expected = [
            RobotAnnouncement("r1", "husky_vx300"),
            RobotAnnouncement("r2", "stretch"),
        ]
        assert wait_until(lambda: viewer.live_robots(0.5) == expected)
        holder = 0x2F3A_0C41_9E77_D015
        robot.announce("husky_vx300", holder=holder)  # the lease holder: re-declared
        held = RobotAnnouncement("r1", "husky_vx300", "2f3a0c419e77d015")
        assert wait_until(lambda: held in viewer.live_robots(0.5))
        assert RobotAnnouncement("r1", "husky_vx300") not in viewer.live_robots(0.5)
        assert held.holder_session == holder and expected[0].holder_session == 0
        other.close()
        assert wait_until(lambda: [a.name for a in viewer.live_robots(0.5)] == ["r1"])
        with pytest.raises(ZenohConfigError):
            robot.announce("husky/*")
    finally:
        for t in (robot, other, viewer):
            t.close()


def test_view_frames_arrive_on_their_own_path_newest_only(pair) -> None:
    daemon, robot = pair
    frames: list = []
    threads: set = set()
    commands: list = []
    daemon.subscribe(commands.append)

    def on_frame(frame) -> None:
        threads.add(threading.current_thread().name)
        frames.append(frame)

    assert not robot.view_watched  # nobody subscribes yet: the robot would not render
    daemon.subscribe_view(on_frame)
    image = jpeg()
    assert wait_until(lambda: robot.view_watched, 5.0)
    stamp = time.time_ns() // 1000
    for seq in (1, 2, 3, 2, 1, 4):  # 2 and 1 again: late, dropped
        robot.publish_view(ViewFrame(image, 32, 24, seq=seq, stamp_us=stamp + seq))
    assert wait_until(lambda: len(frames) == 4)
    time.sleep(0.1)
    assert [f.seq for f in frames] == [1, 2, 3, 4]
    assert frames[0].jpeg == image and frames[0].session == robot.session
    assert threading.main_thread().name not in threads  # delivered by Zenoh, not by poll()
    assert daemon.poll() == 0 and commands == []  # the view never enters the command queue
    assert daemon.rejects.total == 0
    with pytest.raises(ValueError, match="not a JPEG"):
        robot.publish_view(ViewFrame(b"\x00" * 100, 32, 24, seq=5))


def test_options_are_validated_with_one_line_messages(tmp_path) -> None:
    for kwargs, text in (
        ({"robot_name": "r/1"}, "--robot-name"),
        ({"robot_name": "*"}, "--robot-name"),
        ({"mode": "router"}, "--zenoh-mode"),
        ({"connect": ("192.168.1.2:7447",)}, "--zenoh-connect"),
        ({"listen": ("carrier-pigeon/x",)}, "--zenoh-listen"),
        ({"mode": "client", "listen": ("tcp/127.0.0.1:0",)}, "client does not listen"),
        ({"config_file": str(tmp_path / "missing.json5")}, "no such file"),
    ):
        with pytest.raises(ZenohConfigError, match=text) as info:
            ZenohOptions(**kwargs)
        assert "\n" not in str(info.value)
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: 'peer', nonsense: [ }")
    with pytest.raises(ZenohConfigError, match=r"bad\.json5"):
        ZenohOptions(config_file=str(bad)).build()


def test_a_native_config_file_is_used_and_flags_override_it(tmp_path) -> None:
    path = tmp_path / "z.json5"
    path.write_text(
        '{ mode: "client", connect: { endpoints: ["tcp/10.0.0.9:7447"] },'
        " transport: { link: { tx: { lease: 7000 } } } }"
    )
    config = ZenohOptions(config_file=str(path)).build()
    assert json.loads(config.get_json("mode")) == "client"
    assert json.loads(config.get_json("connect/endpoints")) == ["tcp/10.0.0.9:7447"]
    assert json.loads(config.get_json("transport/link/tx/lease")) == 7000  # the file's, not ours
    config = ZenohOptions(config_file=str(path), connect=("tcp/10.0.0.1:7447",)).build()
    assert json.loads(config.get_json("connect/endpoints")) == ["tcp/10.0.0.1:7447"]
    defaults = ZenohOptions().build()  # no file: host-local peer, like LCM's ttl=0
    assert json.loads(defaults.get_json("mode")) == "peer"
    assert json.loads(defaults.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]
    assert json.loads(defaults.get_json("scouting/multicast/interface")) == "lo"
    routed = ZenohOptions(mode="client", connect=("tls/router.example:7447",)).build()
    assert json.loads(routed.get_json("scouting/multicast/enabled")) is False


def test_the_channel_of_every_key_is_the_lcm_channel(router) -> None:
    with client(router, "r9") as transport:
        for msg_type in ALL_MESSAGE_TYPES:
            key = f"gt/r9/{MESSAGE_KEYS[msg_type]}"
            assert transport._channel_of_key[key] == channel_name(msg_type)


def test_poll_is_bounded_and_returns_on_a_flood(pair) -> None:
    daemon, robot = pair
    got: list = []
    robot.subscribe(got.append, (BaseVelocity,))
    connected_probe: list = []
    robot.subscribe(connected_probe.append, (Heartbeat,))
    connected(daemon, robot, connected_probe)
    stamp = time.time_ns() // 1000
    for seq in range(1, 20_001):
        daemon.publish(BaseVelocity(seq=seq, stamp_us=stamp + seq))
    time.sleep(1.0)
    first = robot.poll()
    assert 0 < first <= 10_000  # one poll handles at most a bounded batch
    wait_until(lambda: False, 0.5, poll=[robot])
    assert len(got) + robot.overflow + robot.rejects.total >= 1  # nothing raised, all counted
    seqs = [m.seq for m in got]
    assert seqs == sorted(seqs)


def test_message_types_are_all_keyed() -> None:
    assert set(MESSAGE_KEYS) == set(ALL_MESSAGE_TYPES)
    assert dataclasses.is_dataclass(RobotAnnouncement)


def test_a_sessions_command_cycles_arrive_in_send_order_across_types(pair) -> None:
    """What the LCM socket gives and the robot's rules rely on: one session's messages reach
    `poll()` in the order they were sent, across types (one priority on one link), so a
    STOPPING heartbeat (it releases the lease) never overtakes the stops sent before it.
    Zenoh's default Python callbacks run on one thread per subscriber, which reorders types."""
    daemon, robot = pair
    got: list = []
    robot.subscribe(got.append, (BaseVelocity, ArmTarget, Gripper, ModeState, Heartbeat))
    connected(daemon, robot, got)
    stamp = time.time_ns() // 1000
    sent: list = []
    for seq in range(1, 301):
        cycle = [
            BaseVelocity(v=0.1, seq=seq, stamp_us=stamp + seq),
            ArmTarget(seq=seq, stamp_us=stamp + seq),
            Gripper(opening=0.5, seq=seq, stamp_us=stamp + seq),
            ModeState(seq=seq, stamp_us=stamp + seq),
        ]
        daemon.publish_cycle(cycle, nonce=7)
        sent += cycle
        if seq % 10 == 0:
            beat = Heartbeat(state=DaemonState.STOPPING, seq=seq, stamp_us=stamp + seq)
            daemon.publish(beat, nonce=7)
            sent.append(beat)
    assert wait_until(lambda: any(m.seq == 300 for m in got), 10.0, poll=[robot])
    wait_until(lambda: False, 0.5, poll=[robot])
    position = {(type(m), m.seq): i for i, m in enumerate(sent)}
    order = [position[(type(m), m.seq)] for m in got]
    commands = [i for i, m in zip(order, got, strict=True) if not isinstance(m, Heartbeat)]
    print(f"\n{len(got)} of {len(sent)} arrived")
    assert commands == sorted(commands)  # one priority: exactly the send order
    for k, msg in enumerate(got):  # a heartbeat never passes a command sent before it
        if isinstance(msg, Heartbeat):
            overtaken = [
                (type(m).__name__, m.seq)
                for i, m in zip(order[k + 1 :], got[k + 1 :], strict=True)
                if i < order[k] and not isinstance(m, Heartbeat)
            ]
            assert not overtaken, (msg.seq, overtaken[:4])
    assert robot.rejects.total == 0
