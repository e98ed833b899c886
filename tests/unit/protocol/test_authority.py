"""Command authority (protocol/authority.py): nonce window, lease, zero first, MAC, keys,
and the robot-side gate through a real in-process transport (the LCM receive path)."""

from __future__ import annotations

import os
import stat
import uuid

import pytest
from gesture_teleop.protocol.authority import (
    CYCLES_PER_NONCE,
    KEY_BYTES,
    CycleCounters,
    KeyFileError,
    Lease,
    Mac,
    NonceWindow,
    Origin,
    RobotAuthority,
    UsedCycles,
    ZeroFirst,
    is_motion,
    is_zero,
    load_key,
    resolve_key_file,
    write_key,
)
from gesture_teleop.protocol.errors import AwaitingZero, BadMac, NotHolder, StaleCounter
from gesture_teleop.protocol.messages import (
    ArmTarget,
    BaseVelocity,
    DaemonState,
    EStop,
    Gripper,
    Heartbeat,
    ModeState,
    RobotState,
    TeleopMode,
)
from gesture_teleop.protocol.transports import open_transport


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


# --- nonce window --------------------------------------------------------------------------


def test_nonces_rotate_and_stay_valid_for_the_window_only() -> None:
    window = NonceWindow(period_s=0.2, window_s=1.0)
    first = window.current(0.0)
    assert first and window.current(0.19) == first  # not rotated within the period
    second = window.current(0.2)
    assert second != first
    assert window.accepts(first, 0.5) and window.accepts(second, 0.5)
    assert window.accepts(first, 1.2)  # replaced at 0.2: valid until 1.2
    assert not window.accepts(first, 1.21)
    assert not window.accepts(0, 0.5)  # "no nonce" is never accepted
    assert not window.accepts(0xDEADBEEF, 0.5)  # never issued


def test_nonces_in_the_window_differ_in_their_low_three_bits() -> None:
    window = NonceWindow(period_s=0.2, window_s=1.0)
    t = 0.0
    for _ in range(200):
        window.current(t)
        indices = [n & 0x7 for n in window.valid(t)]
        assert len(indices) == len(set(indices)) <= 7
        t += 0.2
    with pytest.raises(ValueError):
        NonceWindow(period_s=0.1, window_s=1.0)  # 12 nonces: too many for 3 bits


# --- lease ---------------------------------------------------------------------------------


def test_the_holder_keeps_the_lease_while_it_speaks() -> None:
    lease = Lease(timeout_s=0.25)
    assert lease.claim(1, 0.0) is True  # took the free lease
    for t in (0.1, 0.2, 0.3, 0.4):
        assert lease.claim(2, t) is None  # another session is refused ...
        assert lease.claim(1, t + 0.01) is False  # ... while the holder keeps speaking
    assert lease.holder(0.6) == 1
    assert lease.holder(0.67) is None  # silent for longer than the timeout
    assert lease.claim(2, 0.7) is True
    assert lease.release(1) is False and lease.release(2) is True
    assert lease.holder(0.71) is None


# --- zero first ----------------------------------------------------------------------------


def test_zero_first_refuses_motion_until_a_zero_or_hold() -> None:
    zero = ZeroFirst()
    assert zero.awaiting  # a fresh robot
    for msg in (BaseVelocity(v=0.3), ArmTarget(), Gripper(), BaseVelocity(omega=-0.1)):
        with pytest.raises(AwaitingZero):
            zero.check(msg)
    zero.check(BaseVelocity(v=0.3, valid=False))  # no information: not motion, not zero
    zero.check(ModeState(mode=TeleopMode.ACTIVE, subsystems=1))  # driving: not a zero
    assert zero.awaiting
    zero.check(ModeState(mode=TeleopMode.IDLE, subsystems=0))
    assert not zero.awaiting
    zero.check(BaseVelocity(v=0.3))
    zero.require("watchdog")
    with pytest.raises(AwaitingZero, match="watchdog"):
        zero.check(BaseVelocity(v=0.3))
    zero.check(BaseVelocity())
    zero.check(BaseVelocity(v=0.3))
    assert is_zero(BaseVelocity()) and not is_zero(BaseVelocity(valid=False))
    assert is_motion(ArmTarget()) and not is_motion(ArmTarget(valid=False))


# --- MACs ----------------------------------------------------------------------------------


def test_macs_depend_on_key_and_every_input() -> None:
    a, b, none = Mac(bytes(range(32))), Mac(bytes(range(1, 33))), Mac()
    assert a.keyed and not none.keyed
    tag = a.lcm("GT_BASE_VELOCITY", b"payload")
    assert len(tag) == 16 and a.check_lcm("GT_BASE_VELOCITY", tag, b"payload")
    assert tag != b.lcm("GT_BASE_VELOCITY", b"payload") != none.lcm("GT_BASE_VELOCITY", b"payload")
    assert tag != a.lcm("GT_BASE_VELOCITYX", b"payload")
    frames = [(0x100, bytes(8)), (0x140, bytes(range(8)))]
    can = a.can(0x1234, 0xABCD0001, 3, frames)
    assert 0 <= can < 2**28
    for other in (
        a.can(0x1235, 0xABCD0001, 3, frames),
        a.can(0x1234, 0xABCD0002, 3, frames),
        a.can(0x1234, 0xABCD0001, 4, frames),
        a.can(0x1234, 0xABCD0001, 3, frames[:1]),
        a.can(0x1234, 0xABCD0001, 3, [(0x101, bytes(8)), frames[1]]),
        b.can(0x1234, 0xABCD0001, 3, frames),
    ):
        assert other != can
    with pytest.raises(KeyFileError):
        Mac(b"short")
    with pytest.raises(KeyFileError):
        Mac(bytes(32))  # HMAC pads keys with zeros: all zeros is the public empty key


def test_macs_are_plain_stdlib_hmac_sha256() -> None:
    import hashlib
    import hmac

    key = bytes(range(1, 33))
    expected = hmac.new(key, b"gesture-teleop/2 lcm\0GT_X\0" + b"data", hashlib.sha256)
    assert Mac(key).lcm("GT_X", b"data") == expected.digest()[:16]
    frames = [(0x100, bytes(range(8)))]
    body = b"gesture-teleop/2 can\0" + bytes.fromhex("1234abcd000103") + b"\x01\x00"
    tag = hmac.new(key, body + bytes(range(8)), hashlib.sha256).digest()
    assert Mac(key).can(0x1234, 0xABCD0001, 3, frames) == int.from_bytes(tag[:4], "big") >> 4


def test_cycle_counters_restart_with_each_nonce_and_are_used_once() -> None:
    counters = CycleCounters()
    assert [counters.next(7) for _ in range(3)] == [0, 1, 2]
    assert counters.next(9) == 0
    used = UsedCycles()
    for c in range(CYCLES_PER_NONCE):
        used.take(1, 9, c)
    with pytest.raises(StaleCounter):
        used.take(1, 9, 5)  # a replayed cycle
    used.take(2, 9, 5)  # another session
    used.take(1, 10, 5)  # another nonce


# --- keys ----------------------------------------------------------------------------------


def test_keygen_writes_a_private_32_byte_key_and_refuses_to_overwrite(tmp_path) -> None:
    path = write_key(tmp_path / "k")
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    key = load_key(path)
    assert len(key) == KEY_BYTES
    with pytest.raises(KeyFileError, match="exists"):
        write_key(path)
    write_key(path, force=True)
    assert load_key(path) != key


def test_unusable_key_files_give_one_line_errors(tmp_path) -> None:
    loose = tmp_path / "loose"
    loose.write_bytes(bytes(32))
    os.chmod(loose, 0o644)
    short = tmp_path / "short"
    short.write_bytes(bytes(5))
    os.chmod(short, 0o600)
    zeros = tmp_path / "zeros"
    zeros.write_bytes(bytes(32))
    os.chmod(zeros, 0o600)
    for path, words in (
        (loose, "lets others read"),
        (short, "5 bytes"),
        (zeros, "all zeros"),
        (tmp_path / "missing", "not found"),
        (tmp_path, "not a regular file"),
    ):
        with pytest.raises(KeyFileError, match=words) as info:
            load_key(path)
        assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_the_systemd_credential_is_found_when_no_file_is_configured(tmp_path) -> None:
    assert resolve_key_file(None, {}) is None
    assert resolve_key_file("/x/k", {"CREDENTIALS_DIRECTORY": str(tmp_path)}).name == "k"
    assert resolve_key_file(None, {"CREDENTIALS_DIRECTORY": str(tmp_path)}) is None
    (tmp_path / "gesture-teleop.key").write_bytes(bytes(32))
    found = resolve_key_file(None, {"CREDENTIALS_DIRECTORY": str(tmp_path)})
    assert found == tmp_path / "gesture-teleop.key"


# --- the robot-side gate -------------------------------------------------------------------


def _gate(clock: Clock) -> RobotAuthority:
    return RobotAuthority(keyed=True, lease_timeout_s=0.25, clock=clock)


def test_the_gate_admits_the_holder_only_with_a_current_nonce_and_a_mac() -> None:
    clock = Clock()
    gate = _gate(clock)
    nonce = gate.state().nonce
    a, b = Origin(1, nonce, True), Origin(2, nonce, True)
    with pytest.raises(BadMac):
        gate.admit(BaseVelocity(), Origin(1, nonce, False))  # MAC failed
    with pytest.raises(BadMac):
        gate.admit(BaseVelocity(), Origin(1, 0, True))  # no nonce
    with pytest.raises(BadMac):
        gate.admit(BaseVelocity(), Origin(1, nonce ^ 0x10, True))  # a nonce never issued
    gate.admit(BaseVelocity(), a)  # takes the lease with a zero: armed
    assert gate.state().lease_holder == 1 and not gate.state().awaiting_zero
    gate.admit(BaseVelocity(v=0.5), a)
    clock.t += 0.1
    with pytest.raises(NotHolder):
        gate.admit(BaseVelocity(), b)
    # replays from a recording: nonces the robot issued more than the window ago
    gate.admit(BaseVelocity(v=0.5), a)
    old = nonce
    for _ in range(8):
        clock.t += 0.2
        current = gate.state().nonce
        gate.admit(BaseVelocity(v=0.5), Origin(1, current, True))
    with pytest.raises(BadMac):
        gate.admit(BaseVelocity(v=0.5), Origin(1, old, True))


def test_a_silent_holder_loses_the_lease_and_the_next_needs_zero_first() -> None:
    clock = Clock()
    gate = _gate(clock)
    nonce = gate.state().nonce
    gate.admit(BaseVelocity(), Origin(1, nonce, True))
    gate.admit(BaseVelocity(v=0.5), Origin(1, nonce, True))
    clock.t += 0.3  # session 1 went quiet for longer than the watchdog period
    with pytest.raises(AwaitingZero):
        gate.admit(BaseVelocity(v=0.5), Origin(2, gate.state().nonce, True))
    assert gate.state().lease_holder == 2 and gate.state().awaiting_zero
    with pytest.raises(NotHolder):
        gate.admit(BaseVelocity(), Origin(1, gate.state().nonce, True))  # it came back late
    gate.admit(BaseVelocity(), Origin(2, gate.state().nonce, True))
    gate.admit(BaseVelocity(v=0.5), Origin(2, gate.state().nonce, True))
    assert gate.lease.changes == 2


def test_a_released_lease_passes_at_once_and_the_session_is_retired() -> None:
    clock = Clock()
    gate = _gate(clock)
    nonce = gate.state().nonce
    gate.admit(BaseVelocity(), Origin(1, nonce, True))
    gate.admit(Heartbeat(state=DaemonState.STOPPING), Origin(1, nonce, True))
    assert gate.state().lease_holder == 0
    gate.admit(BaseVelocity(), Origin(2, nonce, True))  # no wait for the timeout
    clock.t += 1.0
    with pytest.raises(StaleCounter):
        gate.admit(BaseVelocity(), Origin(1, gate.state().nonce, True))


def test_anyone_may_stop_the_robot_but_only_the_holder_may_release_it() -> None:
    clock = Clock()
    gate = _gate(clock)
    nonce = gate.state().nonce
    gate.admit(BaseVelocity(), Origin(1, nonce, True))
    gate.admit(EStop(engaged=True), Origin(0, 0, False))  # unauthenticated, no nonce
    gate.admit(EStop(engaged=True), Origin(2, nonce, True))  # another operator
    with pytest.raises(BadMac):
        gate.admit(EStop(engaged=False), Origin(1, nonce, False))  # a forged release
    with pytest.raises(NotHolder):
        gate.admit(EStop(engaged=False), Origin(2, nonce, True))
    with pytest.raises(BadMac):
        gate.admit(EStop(engaged=True, valid=False), Origin(0, 0, False))
    gate.admit(EStop(engaged=False), Origin(1, nonce, True))  # the holder's reset


def test_robot_gate_over_a_real_inproc_transport() -> None:
    """The LCM receive path with the robot's gate: a keyed robot refuses an unkeyed sender,
    a sender echoing no nonce, a replay; it takes the keyed holder's commands."""
    key = bytes(range(32))
    bus = uuid.uuid4().hex
    clock = Clock()
    gate = RobotAuthority(keyed=True, lease_timeout_s=0.25, clock=clock)
    with (
        open_transport("inproc", bus=bus, key=key) as robot,
        open_transport("inproc", bus=bus, key=key) as daemon,
        open_transport("inproc", bus=bus) as forger,
    ):
        robot.set_gate(gate)
        got: list = []
        robot.subscribe(got.append, (BaseVelocity, EStop, Heartbeat))
        robot.publish(RobotState(nonce=gate.state().nonce, seq=1))
        heard: list[RobotState] = []
        daemon.subscribe(heard.append, (RobotState,))
        daemon.poll()
        nonce = heard[-1].nonce
        forger.publish(BaseVelocity(v=0.8, seq=1), nonce=nonce)  # right nonce, no key
        daemon.publish(BaseVelocity(v=0.0, seq=1))  # no nonce
        daemon.publish(BaseVelocity(v=0.0, seq=2), nonce=nonce)
        daemon.publish(BaseVelocity(v=0.4, seq=3), nonce=nonce)
        daemon.publish(BaseVelocity(v=0.4, seq=3), nonce=nonce)  # repeated seq
        robot.poll()
        assert [m.v for m in got] == [0.0, 0.4]
        r = robot.rejects
        assert (r.bad_mac, r.stale_counter, r.not_holder) == (2, 1, 0)
        assert gate.state().lease_holder == daemon.session
