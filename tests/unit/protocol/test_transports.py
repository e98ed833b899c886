"""Transports: factory and CLI flags, inproc and virtual-CAN delivery, fuzzed receive loops."""

from __future__ import annotations

import argparse
import dataclasses
import select
import time
import uuid

import pytest
from gesture_teleop.protocol.messages import ALL_MESSAGE_TYPES, BaseVelocity, Gripper, RobotState
from gesture_teleop.protocol.transports import (
    add_transport_arguments,
    open_transport,
    transport_from_args,
)
from gesture_teleop.protocol.transports.base import Transport
from gesture_teleop.tools.fuzz import fuzz_can, fuzz_lcm
from gesture_teleop.tools.roundtrip import payload_key, sample_messages


def _parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_transport_arguments(parser)
    return parser.parse_args(argv)


def test_cli_flags_and_defaults(monkeypatch) -> None:
    args = _parse()
    assert (args.transport, args.lcm_url, args.can_interface, args.can_channel) == (
        "lcm",
        None,
        "socketcan",
        "can0",
    )
    assert args.channel_prefix == "GT_"
    args = _parse("--transport", "inproc", "--channel-prefix", "R2_")
    with transport_from_args(args) as transport:
        assert transport.name == "inproc" and transport.channel_prefix == "R2_"
    with pytest.raises(SystemExit):
        _parse("--transport", "serial")
    with pytest.raises(ValueError, match="unknown transport"):
        open_transport("serial")


def test_lcm_url_default_comes_from_the_environment(monkeypatch) -> None:
    monkeypatch.setenv("LCM_DEFAULT_URL", "memq://")
    with open_transport("lcm") as transport:
        assert transport.url == "memq://"
        assert transport.fileno() >= 0
    monkeypatch.delenv("LCM_DEFAULT_URL")
    from gesture_teleop.protocol.transports.lcm_transport import default_lcm_url

    assert default_lcm_url() == "udpm://239.255.76.67:7667?ttl=0"


def _exchange(tx: Transport, rx: Transport) -> tuple[list, list]:
    got: list = []
    rx.subscribe(got.append)
    sent = sample_messages(3)
    for msg in sent:
        tx.publish(msg)
    deadline = time.monotonic() + 2.0
    while len(got) < len(sent) and time.monotonic() < deadline:
        rx.poll(0.05)
    return sent, got


def test_inproc_delivers_every_type_in_order_and_wakes_select() -> None:
    bus = uuid.uuid4().hex
    with open_transport("inproc", bus=bus) as tx, open_transport("inproc", bus=bus) as rx:
        sent, got = _exchange(tx, rx)
        assert [payload_key(m) for m in got] == [payload_key(m) for m in sent]
        assert rx.rejects.total == 0
        assert select.select([rx.fileno()], [], [], 0.0)[0] == []
        tx.publish(BaseVelocity(v=0.1, seq=100, stamp_us=sent[-1].stamp_us + 1))
        assert select.select([rx.fileno()], [], [], 1.0)[0] == [rx.fileno()]
        assert rx.poll() == 1 and got[-1].seq == 100


def test_own_published_types_are_not_received_and_filters_apply() -> None:
    bus = uuid.uuid4().hex
    with open_transport("inproc", bus=bus) as a, open_transport("inproc", bus=bus) as b:
        a_got, b_got = [], []
        a.subscribe(a_got.append)
        b.subscribe(b_got.append, (RobotState,))
        a.publish(BaseVelocity(seq=1, stamp_us=1))
        b.publish(RobotState(seq=1, stamp_us=1))
        a.poll(), b.poll()
        assert [type(m) for m in a_got] == [RobotState]  # not its own BaseVelocity
        assert b_got == []  # a's BaseVelocity filtered out, its own RobotState not received
        assert a.rejects.total == b.rejects.total == 0


def test_inproc_rejects_replays_and_counts_them() -> None:
    bus = uuid.uuid4().hex
    with open_transport("inproc", bus=bus) as tx, open_transport("inproc", bus=bus) as rx:
        got: list = []
        rx.subscribe(got.append)
        for seq in (1, 2, 2, 1, 3):
            tx.publish(Gripper(opening=0.5, seq=seq, stamp_us=1000 + seq))
        assert rx.poll() == 3
        assert [m.seq for m in got] == [1, 2, 3]
        assert rx.rejects.stale_counter == 2


def test_virtual_can_delivers_every_type_in_order() -> None:
    channel = uuid.uuid4().hex
    with (
        open_transport("can", interface="virtual", channel=channel) as tx,
        open_transport("can", interface="virtual", channel=channel) as rx,
    ):
        assert rx.fileno() >= 0  # the reader-thread pipe for buses without a socket
        sent, got = _exchange(tx, rx)
        assert [type(m) for m in got] == [type(m) for m in sent]
        assert [payload_key(m) for m in got] == [payload_key(m) for m in sent]
        assert [m.seq for m in got if isinstance(m, BaseVelocity)] == [1, 2, 3]
        assert rx.rejects.total == 0


def test_a_restarted_can_sender_is_followed_at_once() -> None:
    channel = uuid.uuid4().hex
    with open_transport("can", interface="virtual", channel=channel) as rx:
        got: list = []
        rx.subscribe(got.append)
        t0 = time.time_ns() // 1000
        with open_transport("can", interface="virtual", channel=channel) as daemon:
            for seq in range(20, 26):
                daemon.publish(BaseVelocity(v=0.2, seq=seq, stamp_us=t0 + seq * 33_000))
                time.sleep(0.002)
            _drain(rx, 6, got)
        assert len(got) == 6
        with open_transport("can", interface="virtual", channel=channel) as restarted:
            t1 = t0 + 26 * 33_000 + 200_000
            for seq in range(0, 6):  # counter restarts at 0
                restarted.publish(BaseVelocity(v=-0.2, seq=seq, stamp_us=t1 + seq * 33_000))
                time.sleep(0.002)
            _drain(rx, 11, got)
        after = [m for m in got if m.v < 0]
        assert len(after) == 6  # a new session (its authenticator says so): followed at once
        assert rx.rejects.stale_counter == 0


def _drain(rx: Transport, count: int, got: list) -> None:
    deadline = time.monotonic() + 2.0
    while len(got) < count and time.monotonic() < deadline:
        rx.poll(0.05)
    rx.poll(0.05)


@pytest.mark.parametrize("fuzz", [fuzz_lcm, fuzz_can], ids=["lcm", "can"])
def test_fuzzed_receive_loop_rejects_and_counts_every_bad_case(fuzz) -> None:
    report = fuzz(4000, seed=7)
    assert report.escaped == 0
    assert report.misfiled == 0, report.first_problem
    assert report.accepted_bad == 0, report.first_problem
    assert report.good_lost == 0 and report.good_sent > 100
    assert set(report.by_category) >= {"replay", "random"}


def test_no_exception_escapes_poll_on_garbage() -> None:
    bus = uuid.uuid4().hex
    with open_transport("inproc", bus=bus) as tx, open_transport("inproc", bus=bus) as rx:
        rx.subscribe(lambda msg: None)
        tx.publish_raw("GT_NOT_A_CHANNEL", b"\x00" * 40)
        tx.publish_raw("GT_BASE_VELOCITY", b"")
        assert rx.poll() == 0
        assert dataclasses.astuple(rx.rejects) == (0, 0, 1, 1, 0, 0, 0, 0)


def test_every_message_type_is_covered_by_the_samples() -> None:
    assert {type(m) for m in sample_messages(1)} == set(ALL_MESSAGE_TYPES)


def test_restarted_lcm_sender_is_followed_at_once_and_replays_of_the_old_run_refused() -> None:
    from gesture_teleop.protocol.channels import channel_name
    from gesture_teleop.protocol.lcm_codec import LcmCodec

    bus = uuid.uuid4().hex
    channel = channel_name(BaseVelocity)
    first_run, second_run = LcmCodec(), LcmCodec()
    t0 = time.time_ns() // 1000
    with open_transport("inproc", bus=bus) as wire, open_transport("inproc", bus=bus) as rx:
        got: list = []
        rx.subscribe(got.append)
        recorded = [
            first_run.encode(BaseVelocity(v=0.5, seq=seq, stamp_us=t0 + seq * 33_000))
            for seq in range(100, 110)
        ]
        for data in recorded:
            wire.publish_raw(channel, data)
        assert rx.poll() == 10
        for seq in range(0, 5):  # the daemon restarted: seq from 0, newer stamps
            stamp = t0 + 5_000_000 + seq * 33_000
            wire.publish_raw(
                channel, second_run.encode(BaseVelocity(v=-0.5, seq=seq, stamp_us=stamp))
            )
        assert rx.poll() == 5  # followed at once, nothing lost
        for data in recorded:  # replaying the first run's traffic
            wire.publish_raw(channel, data)
        assert rx.poll() == 0
        assert rx.rejects.stale_counter == len(recorded)
        assert [m.v for m in got] == [0.5] * 10 + [-0.5] * 5


def test_unopenable_buses_raise_a_clear_error() -> None:
    with pytest.raises(OSError, match="cannot open CAN bus socketcan:gt-no-such-can"):
        open_transport("can", interface="socketcan", channel="gt-no-such-can")
    with pytest.raises(OSError, match="cannot open LCM"):
        open_transport("lcm", url="udpm://300.1.1.1:7667")


def test_can_command_set_the_base_closes_its_own_authenticated_cycle() -> None:
    """The base twist never waits behind the arm and hand frames: an e-stop and the base go
    out first with their own authenticator, then the rest of the set with another."""
    import can
    from gesture_teleop.protocol.messages import ArmTarget, EStop, HandJoints, ModeState

    channel = uuid.uuid4().hex
    with (
        open_transport("can", interface="virtual", channel=channel) as tx,
        open_transport("can", interface="virtual", channel=channel) as rx,
    ):
        wire = can.Bus(interface="virtual", channel=channel)
        got: list = []
        rx.subscribe(got.append)
        cycle = [EStop(seq=1), BaseVelocity(v=0.2, seq=1), ArmTarget(seq=1), HandJoints(seq=1)]
        tx.publish_cycle([*cycle, ModeState(seq=1)])
        ids = []
        while (frame := wire.recv(0.5)) is not None and len(ids) < 13:
            ids.append(frame.arbitration_id)
        wire.shutdown()
        assert ids == [0x080, 0x100, 0x7F0, 0x110, 0x111, 0x112, 0x113, 0x130, 0x131, 0x132,
                       0x140, 0x7F0]  # fmt: skip
        _drain(rx, 5, got)
        assert [type(m).__name__ for m in got] == [
            "EStop", "BaseVelocity", "ArmTarget", "HandJoints", "ModeState",
        ]  # fmt: skip
        assert rx.rejects.total == 0
