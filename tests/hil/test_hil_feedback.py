"""Robot feedback in the daemon on the real chain (issue 14): the daemon seeds its held
targets from the robot's measured joints, so the first arm command is where the arm is,
and a target from before another operator moved the arm is never applied again.

Real processes on one private bus (LCM udpm, CAN udp_multicast): gesture-sim,
gesture-daemon on a landmark trace (the shipped classifier, filter, debounce, operator
frame and policy: no gesture labels used), the bus recorder, and "first sessions"
(tests.support.script_sender, echoing the robot's nonce) that move the arm away from the
profile's start pose before the daemon drives it. Every test here failed before the
daemon listened to RobotState: its first arm command was the TOML start pose (the arm
jumped there), and the holds it sent to take the lease back dragged the arm to its old
target.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from gesture_teleop.daemon.perception.types import Gesture as G
from gesture_teleop.tools.tracegen import HandSpec, Trace
from mcap.reader import make_reader

from tests.hil.analysis import states_of
from tests.hil.chain import Chain, of_type, read_jsonl

pytestmark = [pytest.mark.netns, pytest.mark.slow]

# ArmTarget and RobotState joints: exact doubles on LCM, 0.0001 rad (m) steps on CAN
WIRE_RESOLUTION = {"lcm": 1e-9, "can": 1e-4}
REST_NOISE = 5e-5  # rad: an arm at rest on its position motors, one state to the next
COMMAND_RATE_HZ = 30.0
HUSKY_JOINT_SPEED = 1.0  # rad/s, husky_vx300.toml arm.joint_speed
Q1 = (0.6, -0.35, 0.45, 0.3, -0.2)  # where the first session leaves the ViperX
Q2 = (-0.5, -0.25, 0.35, -0.2, 0.4)  # where the other operator leaves it
SECOND_ENGAGE_S = 12.0  # trace time of the daemon's second FingerGun


def seg(duration: float, *messages: dict) -> dict:
    return {"duration": duration, "messages": list(messages)}


STOP = {"type": "BaseVelocity"}


def arm_script(joints, mask: int, seconds: float = 1.6) -> dict:
    """A first session: zero first (it takes the lease and arms the robot), then the arm to
    `joints`, then it ends (its lease times out)."""
    target = {"type": "ArmTarget", "mode": "JOINT", "joint_mask": mask,
              "joint_positions": [*joints, *[0.0] * (7 - len(joints))]}  # fmt: skip
    return {"rate_hz": 30, "segments": [seg(0.3, STOP), seg(seconds, STOP, target), seg(0.2, STOP)]}


def finger_gun(trace: Trace, at: tuple[float, float], to: tuple[float, float]) -> Trace:
    """The right hand appears, rests in a finger gun (the FingerGun mode engages there),
    moves (reach out and up), rests, leaves."""
    trace.hold(0.3, right=HandSpec(G.NONE, at))
    trace.hold(0.7, right=HandSpec(G.FINGER_GUN, at))
    trace.move(0.8, right=HandSpec(G.FINGER_GUN, at, to=to))
    trace.hold(0.4, right=HandSpec(G.FINGER_GUN, to))
    return trace


@pytest.fixture(scope="session")
def husky_arm_trace(hil_dir) -> Path:
    """Nothing for 1 s; a FingerGun (t 1-3.2 s); nothing until t 12 s; a FingerGun again."""
    at, to = (0.42, 0.55), (0.36, 0.49)  # camera x: the operator's right is the image's left
    trace = Trace(fps=30)
    trace.nothing(1.0)
    finger_gun(trace, at, to)
    trace.nothing(SECOND_ENGAGE_S - 3.2)
    finger_gun(trace, at, to)
    trace.nothing(0.5)
    return trace.write_jsonl(hil_dir / "husky_arm.jsonl")


def joints_of(record, n: int) -> np.ndarray:
    return np.array(record["joint_positions"][:n])


def valid_arm(records, since: float = -math.inf, until: float = math.inf):
    return [
        r for r in of_type(records, "ArmTarget") if r["valid"] and since < r["recv_wall"] < until
    ]


def state_before(records, wall: float):
    return [s for s in states_of(records) if s["recv_wall"] < wall][-1]


def trace_time(records, daemon_at: float) -> float:
    """How far into its trace the daemon is: the trace is paced in wall time (frames a
    frozen daemon missed are dropped) from its first ModeState on. Wall clocks, not
    stamps: CAN carries no absolute stamp."""
    walls = [r["recv_wall"] for r in of_type(records, "ModeState") if r["recv_wall"] > daemon_at]
    return time.time() - min(walls) if walls else 0.0


def lease_free(records) -> bool:
    states = states_of(records)
    return bool(states) and states[-1]["lease_holder"] == 0


# The robot's state as the daemon's Heartbeat relays it: (RobotState field, Heartbeat field)
RELAYED = (
    ("estop_engaged", "robot_estop"),
    ("lease_holder", "lease_holder"),
    ("watchdog", "robot_watchdog"),
)
FOLLOW_S = 1.0  # heartbeats at 5 Hz, states at 50 Hz: slack for a loaded machine


def heartbeats_follow_the_robot(records, since: float, until: float) -> list[tuple]:
    """The daemon's Heartbeat, decoded from the bus as any listener would, says what the
    robot says (e-stop, lease holder, watchdog): each heartbeat with the robot heard shows
    a state the robot reported in the FOLLOW_S before it, and each state the robot held
    for FOLLOW_S shows in a heartbeat meanwhile. Returns the relayed states, in order."""
    states = [s for s in states_of(records) if since - FOLLOW_S < s["recv_wall"] < until]
    beats = [
        b
        for b in of_type(records, "Heartbeat")
        if since < b["recv_wall"] < until and b["robot_heard"] and b["link"] != "NO_ROBOT"
    ]
    assert states and beats, (len(states), len(beats))
    for beat in beats:
        shown = tuple(beat[h] for _, h in RELAYED)
        recent = {
            tuple(s[r] for r, _ in RELAYED)
            for s in states
            if beat["recv_wall"] - FOLLOW_S < s["recv_wall"] < beat["recv_wall"] + 0.05
        }
        assert shown in recent, (beat, recent)
        assert beat["robot_age_s"] < FOLLOW_S, beat
        assert beat["holds_lease"] == (beat["link"] in ("HOLDER", "AWAITING_ZERO")), beat
    runs: list[list] = []  # [relayed state, first seen, last seen]
    for s in states:
        value = tuple(s[r] for r, _ in RELAYED)
        if runs and runs[-1][0] == value:
            runs[-1][2] = s["recv_wall"]
        else:
            runs.append([value, s["recv_wall"], s["recv_wall"]])
    first_beat = beats[0]["recv_wall"]
    for value, start, end in runs:
        start = max(start, first_beat)  # a state from before the daemon spoke: from then on
        if end - start >= FOLLOW_S:
            shown = [b for b in beats if start <= b["recv_wall"] <= end + 0.05]
            assert any(tuple(b[h] for _, h in RELAYED) == value for b in shown), value
    relayed = [tuple(b[h] for _, h in RELAYED) for b in beats]
    return [v for i, v in enumerate(relayed) if i == 0 or relayed[i - 1] != v]


@pytest.mark.parametrize("chain", ["lcm", "can"], indirect=True)
def test_first_arm_command_is_the_measured_pose_and_a_lease_taken_back_moves_nothing(
    chain: Chain, husky_arm_trace: Path
) -> None:
    wire = chain.wire
    bus = chain.start_recorder(duration=180)
    sim = chain.start_sim("husky_vx300")
    chain.wait_robot_state(bus)

    # 1. a first session moves the arm away from the TOML start pose (all zeros), ends
    first, _ = chain.start_script("first", arm_script(Q1, 0b11111))
    assert first.popen.wait(timeout=60) == 0, chain.logs()
    chain.wait_for(bus, lease_free, 10, "the first session's lease to time out")
    at_q1 = joints_of(states_of(read_jsonl(bus))[-1], 5)
    assert np.allclose(at_q1, Q1, atol=0.02), at_q1

    # 2. the daemon engages a FingerGun: its first arm command is the measured pose
    daemon_at = time.time()  # the first session's targets are all older
    daemon = chain.start_daemon(husky_arm_trace, "husky_vx300")
    records = chain.wait_for(
        bus,
        lambda r: len(valid_arm(r, since=daemon_at)) > 20,
        60,
        "the daemon's arm commands",
        [daemon, sim],
    )
    first_cmd = valid_arm(records, since=daemon_at)[0]
    seen = joints_of(state_before(records, first_cmd["recv_wall"]), 5)
    tolerance = WIRE_RESOLUTION[wire] + REST_NOISE
    assert np.max(np.abs(joints_of(first_cmd, 5) - seen)) <= tolerance, (first_cmd, seen)
    assert np.max(np.abs(seen - at_q1)) <= 0.002  # the arm had not moved before it

    # 3. the first engagement ends; the daemon freezes (SIGSTOP): its lease times out and
    #    another operator moves the arm elsewhere, then lets go
    records = chain.wait_for(
        bus,
        lambda r: any(m["subsystems"] == 0 and m["recv_wall"] > first_cmd["recv_wall"] + 1.0
                      for m in of_type(r, "ModeState")),
        30, "the first engagement to end", [daemon],
    )  # fmt: skip
    engaged_end = valid_arm(records)[-1]
    daemon.signal(signal.SIGSTOP)
    stopped_at = time.time()
    try:
        chain.wait_for(bus, lease_free, 10, "the frozen daemon's lease to time out", [sim])
        other, _ = chain.start_script("other", arm_script(Q2, 0b11111))
        assert other.popen.wait(timeout=60) == 0, chain.logs()
        chain.wait_for(bus, lease_free, 10, "the other operator's lease to time out", [sim])
    finally:
        daemon.signal(signal.SIGCONT)
    resumed_at = time.time()
    records = read_jsonl(bus)
    assert trace_time(records, daemon_at) < SECOND_ENGAGE_S - 1.0, (
        "too slow: resumed after the re-engage"
    )
    moved_to = joints_of(state_before(records, resumed_at), 5)
    assert np.allclose(moved_to, Q2, atol=0.02), moved_to
    assert np.max(np.abs(joints_of(engaged_end, 5) - moved_to)) > 0.5  # a stale target
    # until it froze, the daemon's heartbeat said who held the lease: this daemon
    relayed = heartbeats_follow_the_robot(records, daemon_at, stopped_at)
    my_lease = {lease for estop, lease, watchdog in relayed if lease and watchdog == "OK"}
    assert len(my_lease) == 1 and not any(estop for estop, _, _ in relayed), relayed

    # 4. it takes the lease back with holds (nothing moves), then engages again from Q2
    assert daemon.popen.wait(timeout=60) == 0, chain.logs()
    time.sleep(0.3)
    records = read_jsonl(bus)
    beats = [b for b in of_type(records, "Heartbeat") if b["recv_wall"] > resumed_at]
    assert any(b["link"] == "HOLDER" for b in beats), "the daemon never took the lease back"
    second = valid_arm(records, since=resumed_at)
    assert second, "the second FingerGun engaged nothing"
    idle = [s for s in states_of(records) if resumed_at < s["recv_wall"] < second[0]["recv_wall"]]
    # (no state between them on a loaded machine: the check below still catches a stale
    # target, which is more than 0.5 rad from the measured pose)
    drift = max((np.max(np.abs(joints_of(s, 5) - moved_to)) for s in idle), default=0.0)
    assert drift < 0.005, f"the arm moved by {drift:.3f} rad before the daemon re-engaged"
    seen = joints_of(state_before(records, second[0]["recv_wall"]), 5)
    assert np.max(np.abs(joints_of(second[0], 5) - seen)) <= tolerance, (second[0], seen)

    # nothing the daemon sent ever jumped: one command period of joint speed at most
    # (plus the wire's rounding), across both engagements and the lease change
    mine = valid_arm(records, since=first_cmd["recv_wall"] - 0.01, until=stopped_at)
    mine += second
    q = np.array([joints_of(r, 5) for r in mine])
    steps = np.abs(np.diff(q, axis=0))
    gap = int(np.argmax(np.max(steps, axis=1)))
    allowed = HUSKY_JOINT_SPEED / COMMAND_RATE_HZ * 1.05 + 2 * WIRE_RESOLUTION[wire]
    assert np.max(steps[: len(mine) - len(second) - 1]) <= allowed, gap
    assert np.max(steps[len(mine) - len(second) :]) <= allowed
    # the lease change in between is the measured pose, not a jump of the daemon's own
    assert np.max(np.abs(q[len(mine) - len(second)] - moved_to)) <= tolerance + REST_NOISE
    # resumed, its heartbeat follows the robot again: the same session holds the lease
    # (the other operator's, held while it was frozen, never shows as this daemon's)
    after = heartbeats_follow_the_robot(records, resumed_at + FOLLOW_S, time.time())
    assert {lease for _, lease, _ in after if lease} == my_lease, (after, my_lease)


def fetch_status(chain: Chain, port: int) -> dict:
    """The daemon's /status.json, fetched inside the namespace."""
    code = (
        "import sys, urllib.request; sys.stdout.write(urllib.request.urlopen("
        f"'http://127.0.0.1:{port}/status.json', timeout=5).read().decode())"
    )
    out = chain.netns.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def wait_status(chain: Chain, port: int, predicate, timeout: float, what: str) -> dict:
    deadline = time.monotonic() + timeout
    status: dict = {}
    while time.monotonic() < deadline:
        try:
            status = fetch_status(chain, port)
        except (AssertionError, json.JSONDecodeError):  # the preview is not up yet
            status = {}
        if status and predicate(status):
            return status
        time.sleep(0.2)
    raise AssertionError(f"waiting for {what}: /status.json says {status}\n{chain.logs()}")


@pytest.mark.parametrize("chain", ["lcm"], indirect=True)
def test_the_operator_sees_the_robot_and_a_silent_robot_voids_the_held_target(
    chain: Chain, husky_arm_trace: Path
) -> None:
    """/status.json robot_state (the preview's robot panel) is what the robot says: this
    daemon has control, the watchdog, the measured joints. When the robot falls silent
    (the sim frozen) the page says so, the heartbeat says NO_ROBOT, and the holds the
    daemon sends carry no arm target from before (the arm may be moved meanwhile)."""
    port = 8093
    bus = chain.start_recorder(duration=120)
    sim = chain.start_sim("husky_vx300")
    chain.wait_robot_state(bus)
    daemon_at = time.time()
    session_log = chain.dir / "session.mcap"
    daemon = chain.start_daemon(
        husky_arm_trace, "husky_vx300", "--preview-port", str(port),
        "--record-mcap", str(session_log),
    )  # fmt: skip

    # the first FingerGun drove the arm; it lets go, the daemon holds the target in force
    def engaged_and_released(records) -> bool:
        mine = [m for m in of_type(records, "ModeState") if m["recv_wall"] > daemon_at]
        driving = [m for m in mine if m["subsystems"]]
        return bool(driving) and mine[-1]["subsystems"] == 0

    records = chain.wait_for(bus, engaged_and_released, 60, "the first FingerGun", [daemon, sim])
    status = wait_status(
        chain, port, lambda s: (s.get("robot_state") or {}).get("lease") == "this daemon",
        10, "the daemon in control",
    )  # fmt: skip
    robot = status["robot_state"]
    assert robot["heard"] and robot["silent_s"] is None and robot["watchdog"] == "OK"
    assert "robot: you have control" in robot["lines"] and status["hold_reason"] == ""
    measured = joints_of(states_of(read_jsonl(bus))[-1], 5)
    assert np.allclose(robot["joints"][:5], measured, atol=2e-3), (robot["joints"], measured)
    assert np.max(np.abs(measured)) > 0.02  # the arm did move: these are not the zeros
    held = valid_arm(records, since=daemon_at)[-1]
    assert np.allclose(joints_of(held, 5), measured, atol=0.05)  # it holds the target in force

    # the operator e-stops (SIGUSR1) and resets (SIGUSR2): the heartbeat shows the robot's
    # e-stop latch come and go
    def estop_shown(engaged: bool, after: float):
        return lambda r: any(
            b["robot_estop"] is engaged and b["recv_wall"] > after for b in of_type(r, "Heartbeat")
        )

    estop_at = time.time()
    daemon.signal(signal.SIGUSR1)
    chain.wait_for(bus, estop_shown(True, estop_at), 10, "the heartbeat's e-stop", [daemon])
    reset_at = time.time()
    daemon.signal(signal.SIGUSR2)
    chain.wait_for(bus, estop_shown(False, reset_at), 10, "the e-stop reset", [daemon])
    wait_status(
        chain, port, lambda s: (s.get("robot_state") or {}).get("lease") == "this daemon",
        10, "the daemon in control after the reset",
    )  # fmt: skip

    # the robot falls silent: the page says so and the holds carry no target
    sim.signal(signal.SIGSTOP)
    frozen_at = time.time()
    try:
        status = wait_status(
            chain, port, lambda s: (s["robot_state"] or {}).get("silent_s") is not None,
            10, "the page to say the robot is silent",
        )  # fmt: skip
        assert status["robot_state"]["lines"][0].startswith("ROBOT SILENT for")
        assert status["robot_state"]["lease"] == ""  # not known any more
        time.sleep(1.0)
    finally:
        sim.signal(signal.SIGCONT)
    resumed_at = time.time()
    records = read_jsonl(bus)
    silent = frozen_at + 0.9  # the link calls a robot silent after 0.8 s
    beats = [b for b in of_type(records, "Heartbeat") if silent < b["recv_wall"] < resumed_at]
    assert beats and all(b["link"] == "NO_ROBOT" for b in beats), beats
    assert all(b["robot_heard"] and b["robot_age_s"] >= 0.8 for b in beats), beats
    # before the silence the heartbeat followed the robot: this daemon's lease, the
    # e-stop latched and released
    relayed = heartbeats_follow_the_robot(records, daemon_at, frozen_at)
    estops = [estop for estop, _, _ in relayed]
    assert True in estops and estops.index(True) < len(estops) - 1 - estops[::-1].index(False)
    assert {lease for _, lease, _ in relayed if lease} == {
        s["lease_holder"] for s in states_of(records) if daemon_at < s["recv_wall"] < frozen_at
    } - {0}, relayed
    during = [r for r in of_type(records, "ArmTarget") if silent < r["recv_wall"] < resumed_at]
    assert during, "the daemon sent no holds while the robot was silent"
    assert not any(r["valid"] for r in during), "a held target from before the silence"
    assert "robot link: no robot heard for 0.8 s (the robot fell silent)" in daemon.log()

    # heard again: it takes control back; the second FingerGun starts where the arm is
    wait_status(
        chain, port, lambda s: (s["robot_state"] or {}).get("lease") == "this daemon",
        10, "the daemon in control again",
    )  # fmt: skip
    assert daemon.popen.wait(timeout=60) == 0, chain.logs()
    records = read_jsonl(bus)
    second = valid_arm(records, since=resumed_at)
    assert second, "the second FingerGun engaged nothing"
    seen = joints_of(state_before(records, second[0]["recv_wall"]), 5)
    assert np.max(np.abs(joints_of(second[0], 5) - seen)) <= WIRE_RESOLUTION["lcm"] + REST_NOISE

    # the session log has what the robot said: every state heard, and the silence
    by_topic: dict[str, list] = {}
    with session_log.open("rb") as handle:
        for _, channel, message in make_reader(handle).iter_messages():
            by_topic.setdefault(channel.topic, []).append(json.loads(message.data))
    logged = by_topic["/daemon/robot_state"]
    on_bus = [s for s in states_of(records) if s["recv_wall"] > daemon_at]
    assert 0.5 * len(on_bus) < len(logged) <= len(on_bus)  # its states, while it ran
    assert {s["nonce"] for s in logged} <= {s["nonce"] for s in on_bus}
    status = by_topic["/daemon/status"]
    assert any(s["lease"] == "this daemon" and s["link"] == "HOLDER" for s in status)
    silent = [s for s in status if s["robot_silent_s"] is not None]
    assert silent and all(s["link"] == "NO_ROBOT" for s in silent)
