"""Command authority over Zenoh (issue 12's rules through a router, issue 16): router, robot,
daemons, the bus recorder and the attacker's processes, separate, over TCP on loopback in the
test's namespace, with a key file on the operator's and the robot's side.

The attacker here is anyone the router lets in (without TLS, anyone who reaches its port):
it reads every sample (tests.support.zenoh_capture, tests.support.sniffer reads the nonce
without the key) and can put anything on the robot's keys. The same `RobotAuthority` gate as
over LCM decides, behind the same `LcmReceiver` (docs/ZENOH.md, "Authority over Zenoh").
"""

from __future__ import annotations

import re
import signal
import time

import pytest

from tests.hil import inputs
from tests.hil.analysis import (
    after,
    assert_a_replay_moved_nothing,
    before,
    drive_of,
    fmt,
    states_of,
)
from tests.hil.chain import of_type, read_jsonl

pytestmark = [pytest.mark.netns, pytest.mark.slow]

DRIVING_V = 0.3
AT_REST = 0.03
WATCHDOG_S = 0.25
SETTLE_S = 0.35  # watchdog (250 ms) + brake + a state period + scheduling
STOP = {"type": "BaseVelocity"}


@pytest.fixture(scope="session")
def late_drive_trace(husky_reel, hil_dir):
    """No hand for 6 s (the daemon takes the lease with holds), then the husky reel's left
    fist (onset, moved up) held 20 s."""
    _, truth = husky_reel
    hold = inputs.hold_frame(truth, "left_fist", 2.5)
    gone = round(3.9 * 30)
    frames = [*[gone] * 180, *range(hold), *[hold] * 600]
    return inputs.write_trace(truth, frames, hil_dir / "late_drive.jsonl")


def seg(duration: float, *messages: dict, once: bool = False) -> dict:
    return {"duration": duration, "messages": list(messages), "once": once}


def drive(v: float) -> dict:
    return {"type": "BaseVelocity", "v": v}


def is_driving(records) -> bool:
    return any(s["base_v"] > DRIVING_V + 0.15 for s in states_of(records))


def links(records, start: float, end: float) -> list[str]:
    return [b["link"] for b in of_type(records, "Heartbeat") if start <= b["recv_wall"] <= end]


def running_for(records) -> float:
    beats = of_type(records, "Heartbeat")
    return beats[-1]["recv_wall"] - beats[0]["recv_wall"] if beats else 0.0


def session_of(daemon) -> int:
    """The session a daemon logs at start (daemon/robots.py)."""
    return int(re.search(r"this daemon's session is ([0-9a-f]+)", daemon.log())[1], 16)


def test_replay_of_captured_zenoh_traffic_moves_a_fresh_robot_0_m(zchain, short_drive_trace):
    zchain.use_key()
    zchain.start_router()
    bus = zchain.start_robot_on("r1", "husky_vx300", "--view-rate", "0")
    capture_path = zchain.dir / "capture.jsonl"
    capture = zchain.start_capture_on("r1", capture_path)
    daemon = zchain.start_daemon_on("r1", short_drive_trace, "husky_vx300")
    assert daemon.popen.wait(timeout=120) == 0, zchain.logs()
    time.sleep(0.5)
    assert capture.stop() == 0, capture.log()
    recorded = drive_of(states_of(read_jsonl(bus)))
    assert recorded.along > 0.2, recorded  # the captured run really drove
    assert zchain.sim().stop() == 0

    fresh_started = time.time()
    zchain.start_sim_on("r1", "husky_vx300", "--view-rate", "0", name="sim_r1")
    zchain.wait_for(bus, lambda r: bool(after(states_of(r), fresh_started)), 60, "the fresh robot")
    replays = [
        zchain.start_replay_on("r1", capture_path, 1.0, "replay_1x"),
        zchain.start_replay_on("r1", capture_path, 4.0, "replay_4x"),
    ]
    for replay in replays:
        assert replay.popen.wait(timeout=120) == 0, replay.log()
    time.sleep(1.0)
    states = after(states_of(read_jsonl(bus)), fresh_started)
    moved = max(abs(s["base_x"]) + abs(s["base_y"]) for s in states)
    last = states[-1]
    samples = sum(1 for _ in capture_path.open())
    print(
        f"\nHIL zenoh replay: the captured run ({samples} samples) drove {fmt(recorded.along)} m;"
        f" replayed at 1x and 4x into a fresh robot: moved {moved:.4f} m, rejected "
        f"{last['rejected']}, lease holder {last['lease_holder']:#x}"
    )
    assert_a_replay_moved_nothing(states)
    assert zchain.robots() == [["r1", "husky_vx300", "none"]]


def test_a_second_daemon_on_the_robot_name_takes_over_only_after_the_holder_is_gone(
    zchain, late_drive_trace, regrip_trace
):
    """Daemon A holds the lease; daemon B starts on the same robot name, says "another operator
    has control" and stands by (holds only, refused as not_holder) while A drives. A is
    killed mid-drive: B gets the lease only after A was silent for the watchdog period, the
    robot stays stopped while B's operator still holds the fist, and drives again only after
    B's fresh engagement."""
    zchain.use_key()
    zchain.start_router()
    bus = zchain.start_robot_on("r1", "husky_vx300", "--view-rate", "0")
    a = zchain.start_daemon_on("r1", late_drive_trace, "husky_vx300", name="daemon_a")
    zchain.wait_for(
        bus, lambda r: any(s["lease_holder"] for s in states_of(r)), 30, "A's lease", watch=[a]
    )
    a_session = session_of(a)
    listed_a = zchain.robots()
    b = zchain.start_daemon_on("r1", regrip_trace, "husky_vx300", name="daemon_b")
    zchain.wait_for(
        bus,
        lambda r: "OTHER_OPERATOR" in links(r, 0, float("inf")),
        60,
        "B standing by",
        watch=[a, b],
    )
    b_up = time.time()
    # A drives while B stands by; it is killed early in its drive: the floor scene's stand,
    # 0.9 m ahead, leaves room for B's drive
    zchain.wait_for(
        bus,
        lambda r: any(s["base_v"] > DRIVING_V for s in after(states_of(r), b_up)),
        60,
        "A driving",
        watch=[a, b],
    )
    killed = time.time()
    a.signal(signal.SIGKILL)
    a.popen.wait(timeout=5)
    b_session = session_of(b)

    def b_holds(records) -> bool:
        return any(s["lease_holder"] == b_session for s in after(states_of(records), killed))

    zchain.wait_for(bus, b_holds, 10, "B taking the lease", watch=[b])
    listed_b = zchain.robots()
    zchain.wait_for(
        bus,
        lambda r: any(s["base_v"] > DRIVING_V for s in after(states_of(r), killed + 1.0)),
        60,
        "B driving after its fresh engagement",
        watch=[b],
    )
    records = read_jsonl(bus)
    states = states_of(records)
    both = [s for s in states if b_up <= s["recv_wall"] <= killed]
    took = next(s for s in after(states, killed) if s["lease_holder"] == b_session)
    commands = after(of_type(records, "BaseVelocity"), killed + 0.1)  # B's only: A is dead
    engaged = next(c for c in commands if c["v"] > 0)
    quiet = [s for s in states if killed + SETTLE_S <= s["recv_wall"] <= engaged["recv_wall"]]
    released = [
        m for m in of_type(records, "ModeState") if killed < m["recv_wall"] < engaged["recv_wall"]
    ]
    beats = links(records, b_up, killed)
    refused = both[-1]["rejected"]["not_holder"] - both[0]["rejected"]["not_holder"]
    print(
        f"\nHIL zenoh second daemon: while A ({a_session:x}) drove, B ({b_session:x}) stood by:"
        f" heartbeats {sorted(set(beats))}, {refused} of its holds refused (not_holder); A "
        f"killed -> B holds the lease {took['recv_wall'] - killed:.2f} s later; at rest for "
        f"{engaged['recv_wall'] - took['recv_wall']:.1f} s (max |v| "
        f"{max(abs(s['base_v']) for s in quiet):.3f}) until B's fresh engagement; listed "
        f"holders {listed_a[0][2]} then {listed_b[0][2]}"
    )
    # no takeover while A lives: the lease stays A's, A's stream is never broken
    assert both and all(s["lease_holder"] == a_session for s in both)
    assert all(s["watchdog"] == "OK" and not s["awaiting_zero"] for s in both)
    assert set(beats) == {"HOLDER", "OTHER_OPERATOR"} and beats.count("HOLDER") > 10
    assert refused > 30
    assert "another operator has control" in b.log()
    assert listed_a == [["r1", "husky_vx300", f"{a_session:x}"]], listed_a
    # takeover only after A was silent for the watchdog period (A's last command went out
    # one command period, or a loaded machine's scheduling delay, before the kill) ...
    assert took["recv_wall"] - killed >= WATCHDOG_S - 0.1
    between = [s for s in after(states, killed) if s["recv_wall"] < took["recv_wall"]]
    assert all(s["lease_holder"] in (a_session, 0) for s in between)
    assert listed_b == [["r1", "husky_vx300", f"{b_session:x}"]], listed_b
    # ... and no motion until B's operator engaged afresh (its fist was still held)
    assert engaged["recv_wall"] - took["recv_wall"] > 2.0
    assert quiet and all(abs(s["base_v"]) < AT_REST for s in quiet)
    assert any(m["subsystems"] == 0 for m in released)


def test_with_a_key_forged_commands_and_a_forged_estop_release_move_nothing(
    zchain, long_drive_trace
):
    zchain.use_key()
    zchain.start_router()
    bus = zchain.start_robot_on("r1", "husky_vx300", "--view-rate", "0")
    # a careless sender with the key and the nonce, but no zero first: it gets the free
    # lease and nothing moves
    careless, _ = zchain.start_script_on(
        "r1", "careless", {"rate_hz": 20, "segments": [seg(1.5, drive(0.8))]}
    )
    assert careless.popen.wait(timeout=60) == 0, careless.log()
    time.sleep(0.5)  # its lease lapses
    # a forger without the key, who reads the nonce off the router and sends a zero first
    script = {"rate_hz": 20, "segments": [seg(0.3, STOP), seg(2.5, drive(0.8))]}
    forger, _ = zchain.start_script_on("r1", "forger", script, keyed=False)
    assert forger.popen.wait(timeout=60) == 0, forger.log()
    time.sleep(0.5)
    states = states_of(read_jsonl(bus))
    forged = states[-1]
    moved = max(abs(s["base_x"]) for s in states)

    daemon = zchain.start_daemon_on("r1", long_drive_trace, "husky_vx300")
    zchain.wait_for(bus, is_driving, 60, "the keyed daemon driving", watch=[daemon])
    daemon.signal(signal.SIGUSR1)  # the operator's e-stop, repeated at the command rate
    engaged_at = time.time()
    time.sleep(0.5)
    release = {"type": "EStop", "engaged": False, "reason": "NONE"}
    forger2, forged_sent = zchain.start_script_on(
        "r1", "forger2", {"rate_hz": 20, "segments": [seg(2.0, release, drive(-0.5))]}, keyed=False
    )
    assert forger2.popen.wait(timeout=60) == 0, forger2.log()
    forged_at = [r["send_wall"] for r in read_jsonl(forged_sent)]
    daemon.signal(signal.SIGUSR2)  # the holder's authenticated reset
    reset_at = time.time()
    time.sleep(2.0)
    stopper, _ = zchain.start_script_on(  # anyone may stop the robot, key or not
        "r1",
        "stopper",
        {"rate_hz": 10, "segments": [seg(0.3, {"type": "EStop"}, once=True)]},
        keyed=False,
    )
    assert stopper.popen.wait(timeout=60) == 0, stopper.log()
    time.sleep(1.0)
    zchain.sim().signal(signal.SIGUSR2)  # released locally, at the robot
    local_at = time.time()
    time.sleep(1.5)
    records = read_jsonl(bus)
    states = states_of(records)
    latched = [s for s in states if engaged_at + 0.3 <= s["recv_wall"] <= reset_at]
    forging = [s for s in states if min(forged_at) <= s["recv_wall"] <= max(forged_at)]
    reset = [s for s in states if reset_at + 0.5 <= s["recv_wall"] <= reset_at + 2.0]
    stopped_by_other = [s for s in states if reset_at + 2.3 < s["recv_wall"] <= local_at]
    local = [s for s in states if s["recv_wall"] >= local_at + 0.3]
    print(
        f"\nHIL zenoh forged: keyed robot after a keyed sender without a zero and a keyless "
        f"forger: moved {moved:.4f} m, rejected {forged['rejected']}; e-stop: forged releases "
        f"-> latched {all(s['estop_engaged'] for s in forging)}, +"
        f"{forging[-1]['rejected']['bad_mac'] - forging[0]['rejected']['bad_mac']} bad_mac; "
        f"holder's reset -> engaged={reset[-1]['estop_engaged']}, max |v| "
        f"{max(abs(s['base_v']) for s in reset):.3f}"
    )
    assert moved < 0.005
    assert forged["rejected"]["awaiting_zero"] >= 20  # the careless one: no zero first
    assert forged["rejected"]["bad_mac"] >= 50  # the forger: no key
    assert forged["lease_holder"] == 0 and forged["watchdog"] == "NEVER_COMMANDED"
    assert forged["keyed"]
    assert latched and all(s["estop_engaged"] and abs(s["base_v"]) < AT_REST for s in latched)
    assert forging and all(s["estop_engaged"] and abs(s["base_v"]) < AT_REST for s in forging)
    assert forging[-1]["rejected"]["bad_mac"] - forging[0]["rejected"]["bad_mac"] >= 30
    assert all(not s["estop_engaged"] for s in reset)  # the holder's reset released it ...
    assert all(abs(s["base_v"]) < AT_REST for s in reset)  # ... and nothing resumed
    assert stopped_by_other and stopped_by_other[-1]["estop_engaged"]
    assert local and all(not s["estop_engaged"] and abs(s["base_v"]) < AT_REST for s in local)


def test_a_daemon_sends_holds_only_until_it_hears_the_robot(zchain, pulsed_drive_trace):
    """The daemon starts before the robot: with no nonce to echo it sends holds only (and
    says so); once the robot is up it takes the lease, and its operator's next engagement
    drives."""
    zchain.use_key()
    zchain.start_router()
    bus = zchain.start_recorder_on("r1", name="bus_r1")
    daemon = zchain.start_daemon_on("r1", pulsed_drive_trace, "husky_vx300")
    zchain.wait_for(
        bus,
        lambda r: running_for(r) > 5.5,  # past the trace's first engagement (at 2.5 s)
        60,
        "the daemon running without a robot",
        watch=[daemon],
    )
    robot_started = time.time()
    zchain.start_sim_on("r1", "husky_vx300", "--view-rate", "0", name="sim_r1")
    zchain.wait_for(bus, is_driving, 60, "a drive once the robot is up", watch=[daemon])
    records = read_jsonl(bus)
    first_state = states_of(records)[0]["recv_wall"]
    alone = before(of_type(records, "BaseVelocity"), first_state)
    beats_alone = links(records, 0, first_state)
    beats_after = links(records, first_state + 1.0, float("inf"))
    log = daemon.log()
    print(
        f"\nHIL zenoh no robot yet: {len(alone)} commands over "
        f"{alone[-1]['recv_wall'] - alone[0]['recv_wall']:.1f} s, v in "
        f"{sorted({c['v'] for c in alone})}, heartbeats {sorted(set(beats_alone))}; robot "
        f"up {first_state - robot_started:.1f} s after its start, then heartbeats "
        f"{sorted(set(beats_after))}"
    )
    assert alone and all(c["v"] == 0.0 for c in alone)
    assert alone[-1]["recv_wall"] - alone[0]["recv_wall"] > 5.0  # the trace engaged meanwhile
    assert set(beats_alone) == {"NO_ROBOT"}
    assert "HOLDER" in beats_after
    assert "no robot named 'r1' is announced" in log
    assert "no robot heard (no nonce): sending holds only" in log
