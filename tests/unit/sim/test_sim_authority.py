"""The endpoint's command authority through its real receive path (inproc transport, the
LCM encoding): lease, zero first after a watchdog trip, e-stop latch and its release."""

from __future__ import annotations

import uuid

import pytest
from gesture_teleop.protocol.messages import (
    BaseVelocity,
    DaemonState,
    EStop,
    Heartbeat,
    RobotState,
    WatchdogState,
)
from gesture_teleop.protocol.transports import open_transport

KEY = bytes(range(1, 33))


class Operator:
    """A sender that hears RobotState and echoes the latest nonce, as a daemon does."""

    def __init__(self, bus: str, key: bytes | None = KEY) -> None:
        self.transport = open_transport("inproc", bus=bus, key=key)
        self.states: list[RobotState] = []
        self.transport.subscribe(self.states.append, (RobotState,))
        self.seq = 0

    @property
    def nonce(self) -> int:
        return self.states[-1].nonce if self.states else 0

    def send(self, msg, nonce: int | None = None) -> None:
        self.seq += 1
        self.transport.poll(0.0)
        fields = {"seq": self.seq, "stamp_us": 1}
        self.transport.publish(
            type(msg)(**{**_fields(msg), **fields}), nonce=(self.nonce if nonce is None else nonce)
        )


def _fields(msg) -> dict:
    return {name: getattr(msg, name) for name in msg.__dataclass_fields__}


@pytest.fixture
def robot(make_endpoint):
    bus = f"auth-{uuid.uuid4().hex[:8]}"
    transport = open_transport("inproc", bus=bus, key=KEY)
    ep = make_endpoint("husky_vx300", transport=transport)
    ep.run_for(0.05)  # a first RobotState with a nonce
    yield ep, bus
    transport.close()


def run(ep, seconds: float, *senders) -> RobotState:
    """Step the endpoint; each (operator, msg) pair sends msg every 5 ticks (48 Hz)."""
    for i in range(round(seconds * 240)):
        if i % 5 == 0:
            for operator, msg in senders:
                operator.send(msg)
        ep.run_for(1 / 240)
    return ep.publish_state()


def test_after_a_watchdog_trip_the_held_command_does_not_resume(robot) -> None:
    ep, bus = robot
    op = Operator(bus)
    run(ep, 0.2, (op, BaseVelocity()))  # zero first: the lease and the robot armed
    s = run(ep, 1.0, (op, BaseVelocity(v=-0.5)))
    assert s.base_v < -0.3 and s.lease_holder == op.transport.session
    x = run(ep, 0.5).base_x  # the operator falls silent: the watchdog trips
    assert ep.watchdog_state() is WatchdogState.TRIPPED
    s = run(ep, 1.0, (op, BaseVelocity(v=-0.5)))  # packets again, the same held command
    assert s.awaiting_zero and abs(s.base_x - x) < 0.02 and abs(s.base_v) < 0.03
    assert s.rejected.awaiting_zero >= 40
    run(ep, 0.1, (op, BaseVelocity()))  # a zero re-arms it ...
    assert not ep.publish_state().awaiting_zero
    assert run(ep, 1.0, (op, BaseVelocity(v=-0.5))).base_v < -0.3  # ... and a fresh command drives


def test_a_second_operator_cannot_take_over_a_live_one(robot) -> None:
    ep, bus = robot
    a, b = Operator(bus), Operator(bus)
    run(ep, 0.2, (a, BaseVelocity()))
    s = run(ep, 1.0, (a, BaseVelocity(v=0.4)), (b, BaseVelocity(v=-0.8)))
    assert s.lease_holder == a.transport.session and s.base_v > 0.3
    assert s.rejected.not_holder >= 40
    run(ep, 0.4)  # a stops: after the watchdog period the lease is free
    s = run(ep, 0.5, (b, BaseVelocity(v=-0.8)))
    assert s.lease_holder == b.transport.session and s.awaiting_zero and abs(s.base_v) < 0.03
    run(ep, 0.1, (b, BaseVelocity()))
    assert run(ep, 1.0, (b, BaseVelocity(v=-0.8))).base_v < -0.5


def test_a_stopping_heartbeat_releases_the_lease_at_once(robot) -> None:
    ep, bus = robot
    a, b = Operator(bus), Operator(bus)
    run(ep, 0.2, (a, BaseVelocity()))
    a.send(Heartbeat(state=DaemonState.STOPPING))
    s = run(ep, 0.1, (b, BaseVelocity()))  # no wait for the watchdog period
    assert s.lease_holder == b.transport.session and s.rejected.not_holder == 0


def test_estop_latches_and_only_the_holder_or_the_robot_releases_it(robot) -> None:
    ep, bus = robot
    holder, other, forger = Operator(bus), Operator(bus), Operator(bus, key=None)
    run(ep, 0.2, (holder, BaseVelocity()))
    run(ep, 0.5, (holder, BaseVelocity(v=0.5)))
    other.send(EStop(engaged=True))  # anyone may stop the robot
    s = run(ep, 0.3, (holder, BaseVelocity(v=0.5)))
    assert s.estop_engaged and abs(s.base_v) < 0.05
    forger.send(EStop(engaged=False))  # no key: refused
    other.send(EStop(engaged=False))  # keyed, but not the holder: refused
    s = run(ep, 0.3, (forger, BaseVelocity(v=-0.5)))
    assert s.estop_engaged and s.rejected.bad_mac >= 1 and s.rejected.not_holder >= 1
    holder.send(EStop(engaged=False))
    s = run(ep, 0.3, (holder, BaseVelocity(v=0.5)))  # released, but zero first
    assert not s.estop_engaged and s.awaiting_zero and abs(s.base_v) < 0.05
    run(ep, 0.1, (holder, BaseVelocity()))
    other.send(EStop(engaged=True))
    assert run(ep, 0.2, (holder, BaseVelocity())).estop_engaged
    assert ep.release_estop_locally()  # SIGUSR2 at the robot
    s = run(ep, 0.3, (holder, BaseVelocity(v=0.5)))
    assert not s.estop_engaged and s.awaiting_zero and abs(s.base_v) < 0.05
