"""RobotLink (RobotState in) and the loop's authority rules, against a robot-side node built
from the protocol's own RobotAuthority (the gate a real robot bridge runs), over inproc."""

from __future__ import annotations

import threading
import time
import uuid
from pathlib import Path

import pytest
from gesture_teleop.daemon.config import DaemonConfig, LoopConfig, SourceConfig
from gesture_teleop.daemon.loop import TeleopLoop
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.daemon.pipeline import build_perception
from gesture_teleop.daemon.policy import build_policy
from gesture_teleop.daemon.publisher import Publisher
from gesture_teleop.daemon.robotlink import RobotLink
from gesture_teleop.daemon.service import build_feed
from gesture_teleop.protocol.authority import RobotAuthority
from gesture_teleop.protocol.messages import (
    BaseVelocity,
    Heartbeat,
    LinkStatus,
    ModeState,
    RobotState,
)
from gesture_teleop.protocol.transports import open_transport
from gesture_teleop.tools.tracegen import HandSpec, Trace


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_link_status_follows_what_the_robot_says() -> None:
    bus = uuid.uuid4().hex
    clock = Clock()
    with (
        open_transport("inproc", bus=bus) as daemon,
        open_transport("inproc", bus=bus) as robot,
    ):
        link = RobotLink(daemon, clock=clock)
        assert link.status() is LinkStatus.NO_ROBOT and link.nonce() == 0
        assert link.latest is None and link.age() is None

        def say(seq: int, **fields) -> None:
            robot.publish(RobotState(seq=seq, nonce=0xABC, **fields))
            link.poll()

        say(1)
        assert link.status() is LinkStatus.FREE and link.nonce() == 0xABC
        say(2, lease_holder=link.session)
        assert link.status() is LinkStatus.HOLDER and link.holds_lease()
        say(3, lease_holder=link.session, awaiting_zero=True)
        assert link.status() is LinkStatus.AWAITING_ZERO and link.awaiting_zero()
        say(4, lease_holder=12345)
        assert link.status() is LinkStatus.OTHER_OPERATOR and link.other_operator()
        view = link.view()
        assert view.text == "another operator has control" and not view.commands_obeyed
        clock.t += 0.9  # nothing heard for longer than a nonce stays good
        assert link.status() is LinkStatus.NO_ROBOT and link.nonce() == 0
        assert link.view().age_s == pytest.approx(0.9) and link.latest.seq == 4


def test_what_the_operator_is_told_about_the_robot() -> None:
    """The LinkView behind STATUS=, /status.json robot_state and the preview's robot panel:
    who has control, watchdog, e-stop, refusals, task success, the measured pose, and a
    robot that fell silent says so (with how long)."""
    from gesture_teleop.daemon.preview.overlay import robot_lines
    from gesture_teleop.daemon.preview.server import robot_json
    from gesture_teleop.protocol.messages import RejectCounters, WatchdogState

    bus = uuid.uuid4().hex
    clock = Clock()
    with (
        open_transport("inproc", bus=bus) as daemon,
        open_transport("inproc", bus=bus) as robot,
    ):
        link = RobotLink(daemon, clock=clock)
        heard: list[RobotState] = []
        link.add_listener(heard.append)
        view = link.view()
        assert view.summary() == "robot=no robot heard (holds only)"
        assert robot_lines(view)[0][0] == "ROBOT: none heard yet (holds only)"
        assert robot_json(None) is None  # no link at all (enrolment)
        assert beat(view) == Heartbeat()  # nothing heard: the robot fields say nothing

        robot.publish(
            RobotState(
                seq=1, nonce=7, lease_holder=link.session, base_x=1.25, n_joints=2,
                joint_positions=(0.5, -0.25, 0, 0, 0, 0, 0, 0), watchdog=WatchdogState.OK,
                rejected=RejectCounters(not_holder=3, bad_mac=1), task_success=True,
            )
        )  # fmt: skip
        link.poll()
        assert [s.seq for s in heard] == [1]  # every state goes to the listeners
        view = link.view()
        assert view.lease == "this daemon" and view.rejected == {"not_holder": 3, "bad_mac": 1}
        assert view.summary() == (
            f"robot={view.text} lease=this-daemon watchdog=ok estop=off rejected=4 task=done"
        )
        body = robot_json(view, "waiting for the robot's state")
        assert body["lease"] == "this daemon" and body["rejected_total"] == 4
        assert body["base"][0] == 1.25 and body["joints"] == [0.5, -0.25]
        assert body["task_success"] is True and body["silent_s"] is None
        assert "robot: you have control" in body["lines"]
        assert "arm holds: no robot state yet" in body["lines"]
        assert "task: DONE  refused 4: not_holder=3 bad_mac=1" in body["lines"]
        clock.t += 0.25
        hb = beat(link.view())  # the heartbeat says the same, through the LCM encoding
        assert hb.robot_heard and hb.holds_lease and hb.lease_holder == link.session
        assert hb.robot_watchdog is WatchdogState.OK and not hb.robot_estop and hb.task_success
        assert hb.robot_rejected == RejectCounters(not_holder=3, bad_mac=1)
        assert hb.robot_age_s == pytest.approx(0.25) and not hb.robot_silent

        robot.publish(
            RobotState(seq=2, nonce=8, lease_holder=999, watchdog=WatchdogState.TRIPPED,
                       estop_engaged=True)
        )  # fmt: skip
        link.poll()
        lines = [text for text, _ in robot_lines(link.view())]
        assert lines[:1] == ["ANOTHER OPERATOR has control"]
        assert "watchdog TRIPPED  E-STOP ENGAGED" in lines
        assert "lease=another-operator" in link.view().summary()
        hb = beat(link.view())
        assert (hb.lease_holder, hb.holds_lease, hb.robot_estop) == (999, False, True)
        assert hb.robot_watchdog is WatchdogState.TRIPPED and hb.link is LinkStatus.OTHER_OPERATOR

        clock.t += 2.0
        view = link.view()
        assert view.silent_s == pytest.approx(2.0)
        assert view.summary() == "robot=SILENT for 2.0 s (holds only)"
        assert robot_lines(view)[0][0] == "ROBOT SILENT for 2.0 s (holds only)"
        assert robot_json(view)["lease"] == ""  # not known while silent
        hb = beat(view)
        assert hb.robot_silent and hb.robot_age_s == pytest.approx(2.0)
        clock.t += 3600.0
        assert beat(link.view()).robot_age_s == 600.0  # saturates at the protocol's range


def beat(view) -> Heartbeat:
    """The daemon's Heartbeat for this link view, as a listener decodes it off LCM."""
    from gesture_teleop.daemon.loop import Snapshot
    from gesture_teleop.protocol.lcm_codec import LcmCodec
    from gesture_teleop.protocol.messages import DaemonState, ProfileId, TeleopMode

    snapshot = Snapshot(
        DaemonState.STARTING, ProfileId.NONE, "", TeleopMode.IDLE, 0.0, 0.0, 0.0, 0.0, 0.0,
        0, False, 0, 0, link=view.status, robot=view,
    )  # fmt: skip
    msg, _ = LcmCodec().decode(LcmCodec().encode(snapshot.heartbeat()))
    assert isinstance(msg, Heartbeat)
    return msg


def test_a_robot_with_another_key_is_not_heard() -> None:
    bus = uuid.uuid4().hex
    with (
        open_transport("inproc", bus=bus) as daemon,
        open_transport("inproc", bus=bus, key=bytes(range(1, 33))) as robot,
    ):
        link = RobotLink(daemon)
        robot.publish(RobotState(seq=1, nonce=7))
        link.poll()
        assert link.status() is LinkStatus.NO_ROBOT and daemon.rejects.bad_mac == 1


class RobotBridge:
    """A robot-side node: RobotAuthority as its transport's gate, RobotState at 50 Hz with
    the nonce and lease; it records the BaseVelocity it accepts."""

    def __init__(self, bus: str, joints: tuple[float, ...] = ()) -> None:
        self.joints = joints  # the measured arm it reports (none: a base only)
        self.silent = threading.Event()  # set: it publishes nothing (a frozen robot)
        self.transport = open_transport("inproc", bus=bus)
        self.authority = RobotAuthority(keyed=False, lease_timeout_s=0.25)
        self.transport.set_gate(self.authority)
        self.accepted: list[tuple[float, BaseVelocity]] = []
        self.transport.subscribe(self._on, (BaseVelocity, ModeState, Heartbeat))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _on(self, msg) -> None:
        if isinstance(msg, BaseVelocity):
            self.accepted.append((time.monotonic(), msg))

    def _run(self) -> None:
        seq = 0
        while not self._stop.is_set():
            state = self.authority.state()
            seq += 1
            if not self.silent.is_set():
                self.transport.publish(
                    RobotState(
                        seq=seq,
                        nonce=state.nonce,
                        lease_holder=state.lease_holder,
                        awaiting_zero=state.awaiting_zero,
                        n_joints=len(self.joints),
                        joint_positions=(*self.joints, *[0.0] * (8 - len(self.joints))),
                    ),
                    nonce=state.nonce,
                )
            deadline = time.monotonic() + 0.02
            while (left := deadline - time.monotonic()) > 0:
                self.transport.poll(left)

    def __enter__(self) -> RobotBridge:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.transport.close()


@pytest.fixture(scope="module")
def drive_trace(tmp_path_factory) -> Path:
    """No hand, a left fist that rises (the husky base drives forward) and stays up 2 s."""
    trace = Trace(fps=30)
    trace.nothing(0.3)
    trace.hold(0.4, left=HandSpec(Gesture.CLOSED_FIST, (0.3, 0.6)))
    trace.move(0.6, left=HandSpec(Gesture.CLOSED_FIST, (0.3, 0.6), to=(0.3, 0.45)))
    trace.hold(2.5, left=HandSpec(Gesture.CLOSED_FIST, (0.3, 0.45)))
    return trace.write_jsonl(tmp_path_factory.mktemp("trace") / "drive.jsonl")


def _loop(trace: Path, transport, link: RobotLink | None) -> TeleopLoop:
    config = DaemonConfig(source=SourceConfig(spec=str(trace)), loop=LoopConfig())
    return TeleopLoop(
        build_feed(config),
        build_perception(config, needs_pose=False, needs_trackers=False),
        build_policy("husky_vx300"),
        Publisher(transport, link),
        config.loop,
        link=link,
    )


def test_without_a_robot_the_loop_sends_holds_only(drive_trace) -> None:
    bus = uuid.uuid4().hex
    with (
        open_transport("inproc", bus=bus) as daemon,
        open_transport("inproc", bus=bus) as listener,
    ):
        got: list = []
        listener.subscribe(got.append, (BaseVelocity, Heartbeat))
        loop = _loop(drive_trace, daemon, RobotLink(daemon))
        assert loop.run() == 0
        listener.poll(0.0)
    base = [m for m in got if isinstance(m, BaseVelocity)]
    assert len(base) > 60 and all(m.valid and m.v == 0.0 for m in base)
    beats = [m for m in got if isinstance(m, Heartbeat)]
    assert beats and all(b.link is LinkStatus.NO_ROBOT for b in beats)


def test_the_holder_drives_and_a_robot_awaiting_zero_releases_the_clutch(drive_trace) -> None:
    bus = uuid.uuid4().hex
    with RobotBridge(bus) as robot, open_transport("inproc", bus=bus) as daemon:
        link = RobotLink(daemon)
        loop = _loop(drive_trace, daemon, link)
        tripped: list[float] = []

        def trip_while_driving() -> None:  # the robot's watchdog trips mid-drive
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                if any(m.v > 0.1 for _, m in robot.accepted):
                    time.sleep(0.3)
                    tripped.append(time.monotonic())
                    robot.authority.require_zero("watchdog trip (test)")
                    return
                time.sleep(0.01)

        tripper = threading.Thread(target=trip_while_driving, daemon=True)
        tripper.start()
        assert loop.run() == 0
        tripper.join(timeout=2)
    assert tripped, "the daemon never drove"
    drove = [m.v for t, m in robot.accepted if t < tripped[0]]
    after = [m.v for t, m in robot.accepted if t > tripped[0] + 0.1]
    assert max(drove) > 0.1  # the lease holder's commands were obeyed
    # the fist is still held, but the robot asked for a zero: the daemon released its
    # clutch and never drove again without a fresh engagement
    assert after and all(v == 0.0 for v in after)
    assert robot.transport.rejects.awaiting_zero <= 3  # at most the cycles in flight
    assert robot.transport.rejects.not_holder == 0


def test_the_arm_starts_where_the_robot_is_and_a_silent_robot_voids_the_held_target(
    tmp_path,
) -> None:
    """Through the loop: the first arm command is the joints the robot reports; while the
    robot is silent the holds carry no arm target (valid=False), and heard again the arm
    target comes back only with a fresh engagement, from what it measures then."""
    from gesture_teleop.protocol.messages import ArmTarget

    at, to = (0.42, 0.55), (0.36, 0.49)
    trace = Trace(fps=30)
    trace.nothing(0.3)
    for _ in range(2):  # a FingerGun: rest (it engages), move, rest; then nothing for 2 s
        trace.hold(0.3, right=HandSpec(Gesture.NONE, at))
        trace.hold(0.7, right=HandSpec(Gesture.FINGER_GUN, at))
        trace.move(0.6, right=HandSpec(Gesture.FINGER_GUN, at, to=to))
        trace.hold(0.3, right=HandSpec(Gesture.FINGER_GUN, to))
        trace.nothing(2.0)
    path = trace.write_jsonl(tmp_path / "arm.jsonl")
    q0 = (0.6, -0.35, 0.45, 0.3, -0.2)

    def away(joints, q) -> float:
        return max(abs(a - b) for a, b in zip(joints[:5], q, strict=True))

    q1 = (-0.5, -0.25, 0.35, -0.2, 0.4)
    bus = uuid.uuid4().hex
    with (
        RobotBridge(bus, joints=q0) as robot,
        open_transport("inproc", bus=bus) as daemon,
        open_transport("inproc", bus=bus) as listener,
    ):
        got: list[tuple[float, ArmTarget]] = []
        listener.subscribe(lambda m: got.append((time.monotonic(), m)), (ArmTarget,))
        loop = _loop(path, daemon, RobotLink(daemon))
        silence: list[float] = []
        done = threading.Event()

        def listen_for(seconds: float) -> None:  # receive times are the poll's
            deadline = time.monotonic() + seconds
            while not done.is_set() and time.monotonic() < deadline:
                listener.poll(0.005)

        def go_silent_after_the_first_drive() -> None:
            deadline = time.monotonic() + 20
            while not done.is_set() and time.monotonic() < deadline:
                listener.poll(0.005)
                moved = [m for _, m in got if m.valid and away(m.joint_positions, q0) > 0.05]
                if moved:
                    listen_for(1.0)  # the first FingerGun ends; the daemon holds its target
                    silence.append(time.monotonic())
                    robot.silent.set()
                    listen_for(1.2)
                    robot.joints = q1  # someone moved the arm meanwhile
                    silence.append(time.monotonic())
                    robot.silent.clear()
                    listen_for(30.0)
                    return

        watcher = threading.Thread(target=go_silent_after_the_first_drive, daemon=True)
        watcher.start()
        assert loop.run() == 0
        done.set()
        watcher.join(timeout=5)
        listener.poll(0.0)
    assert len(silence) == 2, "the daemon never drove the arm"
    valid = [(t, m) for t, m in got if m.valid]
    assert valid[0][1].joint_positions[:5] == pytest.approx(q0, abs=1e-12)
    start, end = silence
    before = [m for t, m in valid if t < start]
    assert away(before[-1].joint_positions, q0) > 0.05  # it held a target it drove to
    during = [m for t, m in got if start + 0.9 < t < end]
    assert during and not any(m.valid for m in during)  # no stale target while silent
    second = [m for t, m in valid if t > end]
    assert second, "the second FingerGun engaged nothing"
    assert second[0].joint_positions[:5] == pytest.approx(q1, abs=1e-12)
