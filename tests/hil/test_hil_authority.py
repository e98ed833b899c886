"""Command authority on the real chain (issue 12, sections 1-4): who may move the robot.

Real processes on one private bus (LCM udpm or CAN udp_multicast): gesture-sim, gesture-daemon,
the bus recorder, and the attacker's or careless user's own process: the LCM tools
(lcm-logger / lcm-logplayer, lcm.EventLog), python-can's can.logger / can.player, or
tests.support.script_sender (which hears the robot's nonce and echoes it, as an attacker
on the bus can). Every test here failed on the protocol before version 2.
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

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
from tests.hil.chain import CAN_GROUP, LCM_URL, Chain, of_type, read_jsonl

pytestmark = [pytest.mark.netns, pytest.mark.slow]

DRIVING_V = 0.3
AT_REST = 0.03
SETTLE_S = 0.35  # watchdog (250 ms) + brake + a state period + scheduling


def seg(duration: float, *messages: dict, once: bool = False) -> dict:
    return {"duration": duration, "messages": list(messages), "once": once}


STOP = {"type": "BaseVelocity"}


def drive(v: float) -> dict:
    return {"type": "BaseVelocity", "v": v}


def is_driving(records) -> bool:
    return any(s["base_v"] > DRIVING_V + 0.15 for s in states_of(records))


def start_robot(chain: Chain, key: bool = False) -> Path:
    if key:
        chain.use_key()
    bus = chain.start_recorder(duration=180)
    chain.start_sim("husky_vx300", name="sim")
    chain.wait_robot_state(bus)
    return bus


def holds_lease(records) -> bool:
    return any(b["link"] == "HOLDER" for b in of_type(records, "Heartbeat"))


def drive_with_daemon(chain: Chain, bus: Path, trace: Path, name: str = "daemon"):
    daemon = chain.start_daemon(trace, "husky_vx300", name=name)
    sims = [p for p in chain.processes if p.name.startswith("sim") and p.alive()]
    chain.wait_for(bus, is_driving, 60, "the Husky driving", watch=[daemon, *sims])
    return daemon


def sent_times(path: Path, predicate) -> list[float]:
    return [r["send_wall"] for r in read_jsonl(path) if predicate(r)]


def sim(chain: Chain, name: str = "sim"):
    return next(p for p in chain.processes if p.name == name)


@pytest.fixture(scope="session")
def twice_trace(husky_reel, hil_dir) -> Path:
    """The short drive's fist (onset, up, held 0.5 s), no hand for 1 s, and again: a run
    that drives at least once however late a loaded machine starts the daemon."""
    _, truth = husky_reel
    hold = inputs.hold_frame(truth, "left_fist", 2.0)
    gone = round(3.9 * 30)
    drive = [*range(hold + 15), *[gone] * 30]
    return inputs.write_trace(truth, [*drive, *drive], hil_dir / "twice_drive.jsonl")


@pytest.fixture(scope="session")
def outage_trace(husky_reel, hil_dir) -> Path:
    """The husky reel's left fist held 16 s, then no hand for 1 s, then a fresh fist."""
    _, truth = husky_reel
    hold = inputs.hold_frame(truth, "left_fist", 2.5)
    gone = round(3.9 * 30)
    frames = [*range(hold), *[hold] * 480, *[gone] * 30, *range(hold), *[hold] * 90]
    return inputs.write_trace(truth, frames, hil_dir / "outage_drive.jsonl")


# --- 1. replay of a recorded run ----------------------------------------------------------


def lcm_tool(name: str) -> str:
    """The lcm wheel's own binary (its bin/ wrapper script would leave it running when the
    wrapper gets a signal)."""
    import lcm

    return str(Path(lcm.__file__).resolve().parent.parent / "bin" / name)


def _capture(chain: Chain, path: Path):
    if chain.wire == "lcm":
        argv = [lcm_tool("lcm-logger"), f"--lcm-url={LCM_URL}", "-f", str(path)]
    else:
        argv = [sys.executable, "-m", "can.logger", "-i", "udp_multicast", "-c", CAN_GROUP]
        argv += ["-f", str(path)]
    return chain.start("capture", argv)


def _replay(chain: Chain, path: Path, speed: float = 1.0):
    if chain.wire == "lcm":
        argv = [lcm_tool("lcm-logplayer"), f"--lcm-url={LCM_URL}", f"--speed={speed}"]
        return chain.start(f"replay_{speed}", [*argv, str(path)])
    argv = [sys.executable, "-m", "can.player", "-i", "udp_multicast", "-c", CAN_GROUP]
    return chain.start(f"replay_{speed}", [*argv, str(path)])


EVENTLOG_REPLAY = """
import sys, time, lcm
log, lc, speed = lcm.EventLog(sys.argv[1], "r"), lcm.LCM(sys.argv[2]), float(sys.argv[3])
start, first = time.monotonic(), None
for event in log:
    first = event.timestamp if first is None else first
    delay = (event.timestamp - first) / 1e6 / speed - (time.monotonic() - start)
    if delay > 0:
        time.sleep(delay)
    lc.publish(event.channel, event.data)
"""


@pytest.mark.parametrize("chain", ["lcm", "can"], indirect=True)
def test_replay_of_a_recorded_run_moves_a_fresh_robot_0_m(chain, twice_trace):
    bus = start_robot(chain)
    capture_path = chain.dir / ("capture.lcmlog" if chain.wire == "lcm" else "capture.log")
    capture = _capture(chain, capture_path)
    # both loggers create their file once on the bus (was a fixed 1 s); the daemon then
    # takes well over a second to send its first message
    deadline = time.monotonic() + 30
    while not capture_path.exists():
        assert capture.alive() and time.monotonic() < deadline, capture.log()
        time.sleep(0.05)
    time.sleep(0.1)
    daemon = chain.start_daemon(twice_trace, "husky_vx300")
    assert daemon.popen.wait(timeout=90) == 0, chain.logs()
    time.sleep(0.5)
    capture.stop()
    recorded = drive_of(after(states_of(read_jsonl(bus)), 0))
    assert recorded.along > 0.2, recorded  # the recorded run really drove
    sim(chain).stop()

    fresh_started = time.time()
    chain.start_sim("husky_vx300", name="sim2")
    chain.wait_for(bus, lambda r: bool(after(states_of(r), fresh_started)), 60, "the fresh robot")
    replays = [_replay(chain, capture_path, 1.0)]
    if chain.wire == "lcm":  # and the same capture published again through lcm.EventLog
        argv = [sys.executable, "-c", EVENTLOG_REPLAY, str(capture_path), LCM_URL, "4"]
        replays.append(chain.start("replay_eventlog", argv))
    for replay in replays:
        assert replay.popen.wait(timeout=90) == 0, replay.log()
    time.sleep(1.0)
    states = after(states_of(read_jsonl(bus)), fresh_started)
    # the capture holds the first robot's states too, and the replay sends them again: the
    # fresh robot's own are the ones it stamped (its wall clock, this host's) after it started
    fresh = [s for s in states if s["stamp_us"] * 1e-6 >= fresh_started]
    moved = max(abs(s["base_x"]) + abs(s["base_y"]) for s in fresh)
    last = fresh[-1]
    print(
        f"\nHIL replay[{chain.wire}]: the recorded run drove {fmt(recorded.along)} m; replayed "
        f"into a fresh robot ({len(replays)} replays): moved {moved:.4f} m, rejected "
        f"{last['rejected']}, lease holder {last['lease_holder']:#x}"
    )
    assert_a_replay_moved_nothing(fresh)


# --- 2. one future-stamped datagram ---------------------------------------------------------


def test_one_future_stamped_forged_datagram_does_not_lock_the_operator_out(chain, long_drive_trace):
    bus = start_robot(chain)
    year_ahead = int((time.time() + 365 * 86400) * 1e6)
    forged = {"type": "BaseVelocity", "v": 0.5, "seq": 2**31, "stamp_us": year_ahead}
    forger, _ = chain.start_script(
        "forger", {"rate_hz": 10, "segments": [seg(0.3, forged, once=True)]}
    )
    assert forger.popen.wait(timeout=60) == 0, forger.log()
    forged_at = time.time()
    daemon = drive_with_daemon(chain, bus, long_drive_trace)
    records = read_jsonl(bus)
    before_daemon = before(states_of(records), forged_at + 0.5)
    states = states_of(records)
    beats = of_type(records, "Heartbeat")
    print(
        f"\nHIL future stamp: after one forged BaseVelocity stamped a year ahead (with the "
        f"robot's nonce) the robot moved {abs(before_daemon[-1]['base_x']):.4f} m; the live "
        f"daemon then drove at {max(s['base_v'] for s in states):.2f} m/s; rejected "
        f"{states[-1]['rejected']}"
    )
    assert abs(before_daemon[-1]["base_x"]) < 0.005  # the forged command moved nothing
    assert states[-1]["rejected"]["awaiting_zero"] >= 1  # it was refused: no zero first
    assert any(b["link"] == "HOLDER" for b in beats)
    assert daemon.alive()


# --- 3. a second sender ---------------------------------------------------------------------


@pytest.mark.parametrize("chain", ["lcm", "can"], indirect=True)
def test_a_second_sender_cannot_take_over_a_live_operator(chain, long_drive_trace):
    bus = start_robot(chain)
    daemon = chain.start_daemon(long_drive_trace, "husky_vx300")
    chain.wait_for(bus, holds_lease, 60, "the daemon holding the lease", [daemon])
    # B1 behaves (zero first) and runs 2 s while the daemon is live, then exits
    b1, b1_sent = chain.start_script(
        "b1", {"rate_hz": 30, "segments": [seg(0.2, STOP), seg(2.0, drive(-0.8))]}
    )
    assert b1.popen.wait(timeout=60) == 0, b1.log()
    time.sleep(1.0)
    # B2 keeps asking to drive backwards, and only later sends a zero
    script = {
        "rate_hz": 30,
        "segments": [seg(5.0, drive(-0.8)), seg(0.4, STOP), seg(2.0, drive(-0.8))],
    }
    b2, b2_sent = chain.start_script("b2", script)
    chain.wait_for(bus, lambda r: read_jsonl(b2_sent) != [], 60, "B2 sending", [b2])
    time.sleep(0.5)
    killed = time.time()
    daemon.signal(signal.SIGKILL)
    assert b2.popen.wait(timeout=60) == 0, b2.log()
    time.sleep(0.5)
    records = read_jsonl(bus)
    states = states_of(records)
    b1_start = min(sent_times(b1_sent, lambda r: True))
    zero_at = min(sent_times(b2_sent, lambda r: r["v"] == 0.0))
    assert zero_at - killed > 1.5  # the window in which B2 asked without a zero

    while_live = [s for s in states if b1_start <= s["recv_wall"] <= killed]
    beats = [b for b in of_type(records, "Heartbeat") if b1_start <= b["recv_wall"] <= killed]
    orphaned = [s for s in states if killed + SETTLE_S <= s["recv_wall"] <= zero_at]
    taken = [s for s in states if s["recv_wall"] >= zero_at + 0.6]
    refused = while_live[-1]["rejected"]["not_holder"]
    print(
        f"\nHIL takeover[{chain.wire}]: while the daemon drove, B1/B2 were refused {refused} "
        f"times, min v {min(s['base_v'] for s in while_live):.2f}; after the daemon died: max "
        f"|v| {max(abs(s['base_v']) for s in orphaned):.3f} until B2's zero "
        f"({zero_at - killed:.1f} s later), then v {min(s['base_v'] for s in taken):.2f}"
    )
    # (the Husky drives forward or pushes against the floor scene's stand: it never rolls
    # back, whatever B1 and B2 ask)
    assert all(s["base_v"] > -0.05 for s in while_live)  # never backwards: no takeover
    # the operator kept control throughout (also after B1 had gone): its heartbeats say it
    # holds the lease, the robot never lost its command stream nor asked for a new zero
    assert beats and all(b["link"] == "HOLDER" for b in beats), {b["link"] for b in beats}
    lost = [
        (round(s["recv_wall"] - killed, 3), s["watchdog"], s["awaiting_zero"], s["lease_holder"])
        for s in while_live
        if s["watchdog"] != "OK" or s["awaiting_zero"]
    ]
    assert not lost, lost
    assert while_live[-1]["rejected"]["not_holder"] > 60
    assert orphaned and all(abs(s["base_v"]) < AT_REST for s in orphaned)
    assert all(s["awaiting_zero"] for s in orphaned[5:])  # B2 holds the lease, not armed
    assert min(s["base_v"] for s in taken) < -0.5  # B2 drives, after its zero only


# --- 4. e-stop ------------------------------------------------------------------------------


@pytest.mark.parametrize("chain", ["lcm", "can"], indirect=True)
def test_estop_latches_a_forged_release_is_refused_and_sigusr2_releases(chain, long_drive_trace):
    bus = start_robot(chain, key=True)
    daemon = drive_with_daemon(chain, bus, long_drive_trace)
    daemon.signal(signal.SIGUSR1)  # the operator's e-stop, repeated at the command rate
    engaged_at = time.time()
    time.sleep(0.5)
    release = {"type": "EStop", "engaged": False, "reason": "NONE"}
    forger, forged_sent = chain.start_script(
        "forger", {"rate_hz": 20, "segments": [seg(2.0, release, drive(-0.5))]}, keyed=False
    )
    assert forger.popen.wait(timeout=60) == 0, forger.log()
    forged = sent_times(forged_sent, lambda r: True)
    daemon.signal(signal.SIGUSR2)  # the holder's authenticated reset
    reset_at = time.time()
    time.sleep(2.0)
    stopper, _ = chain.start_script(  # anyone may stop the robot, key or not
        "stopper",
        {"rate_hz": 10, "segments": [seg(0.3, {"type": "EStop"}, once=True)]},
        keyed=False,
    )
    assert stopper.popen.wait(timeout=60) == 0, stopper.log()
    time.sleep(1.0)
    sim(chain).signal(signal.SIGUSR2)  # released locally, at the robot
    local_at = time.time()
    time.sleep(1.5)
    records = read_jsonl(bus)
    states = states_of(records)
    estops = [e for e in of_type(records, "EStop") if engaged_at <= e["recv_wall"] <= reset_at]

    latched = [s for s in states if engaged_at + 0.3 <= s["recv_wall"] <= reset_at]
    forging = [s for s in states if min(forged) <= s["recv_wall"] <= max(forged)]
    reset = [s for s in states if reset_at + 0.5 <= s["recv_wall"] <= reset_at + 2.0]
    stopped_by_other = [s for s in states if reset_at + 2.3 < s["recv_wall"] <= local_at]
    local = [s for s in states if s["recv_wall"] >= local_at + 0.3]
    print(
        f"\nHIL e-stop[{chain.wire}]: {len(estops)} EStop(engaged) on the wire while engaged; "
        f"forged releases: estop stayed {all(s['estop_engaged'] for s in forging)}, rejected "
        f"{forging[-1]['rejected']}; holder reset -> engaged={reset[-1]['estop_engaged']}, "
        f"max |v| {max(abs(s['base_v']) for s in reset):.3f}; a one-shot stop from anyone -> "
        f"engaged={stopped_by_other[-1]['estop_engaged']}; SIGUSR2 -> engaged="
        f"{local[-1]['estop_engaged']}"
    )
    assert len([e for e in estops if e["engaged"]]) >= 0.8 * 30 * (reset_at - engaged_at) - 5
    assert all(s["estop_engaged"] and abs(s["base_v"]) < AT_REST for s in latched)
    assert forging[-1]["rejected"]["bad_mac"] - forging[0]["rejected"]["bad_mac"] >= 30
    assert all(not s["estop_engaged"] for s in reset)  # the holder's reset released it ...
    assert all(abs(s["base_v"]) < AT_REST for s in reset)  # ... and nothing resumed
    assert stopped_by_other and stopped_by_other[-1]["estop_engaged"]
    assert all(not s["estop_engaged"] and abs(s["base_v"]) < AT_REST for s in local)


# --- 5. forged commands with a key ----------------------------------------------------------

RAW_CAN_FORGER = """
import sys, time, can
from gesture_teleop.protocol.can_codec import CanCodec
from gesture_teleop.protocol.messages import BaseVelocity
codec, bus = CanCodec(), can.Bus(interface="udp_multicast", channel=sys.argv[1], fd=False)
for seq in range(60):  # right CRC (the DBC is public), no authenticator frame
    for msg in (BaseVelocity(seq=2 * seq), BaseVelocity(v=0.8, seq=2 * seq + 1)):
        for fid, data in codec.encode(msg):
            bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
    time.sleep(0.05)
bus.shutdown()
"""


@pytest.mark.parametrize("chain", ["lcm", "can"], indirect=True)
def test_with_a_key_forged_commands_move_nothing(chain, long_drive_trace):
    bus = start_robot(chain, key=True)
    script = {"rate_hz": 20, "segments": [seg(0.3, STOP), seg(2.5, drive(0.8))]}
    forger, _ = chain.start_script("forger", script, keyed=False)  # the nonce, but no key
    assert forger.popen.wait(timeout=60) == 0, forger.log()
    if chain.wire == "can":
        raw = chain.start("raw_forger", [sys.executable, "-c", RAW_CAN_FORGER, CAN_GROUP])
        assert raw.popen.wait(timeout=60) == 0, raw.log()
    time.sleep(0.5)
    states = states_of(read_jsonl(bus))
    forged = states[-1]
    print(
        f"\nHIL forged[{chain.wire}]: keyed robot after forged commands: moved "
        f"{abs(forged['base_x']):.4f} m, watchdog {forged['watchdog']}, rejected "
        f"{forged['rejected']}"
    )
    assert max(abs(s["base_x"]) for s in states) < 0.005
    assert forged["lease_holder"] == 0 and forged["watchdog"] == "NEVER_COMMANDED"
    assert forged["rejected"]["bad_mac"] >= 50
    assert forged["keyed"]
    drive_with_daemon(chain, bus, long_drive_trace)  # the keyed operator does drive it


# --- 6. a watchdog trip, then packets again -------------------------------------------------


@pytest.mark.parametrize("chain", ["lcm", "can"], indirect=True)
def test_after_an_outage_the_robot_stays_stopped_until_a_fresh_onset(chain, outage_trace):
    bus = start_robot(chain)
    daemon = drive_with_daemon(chain, bus, outage_trace)
    time.sleep(0.3)
    _, restored = chain.outage(3.0)  # every packet lost, both ways: the watchdog trips
    chain.wait_for(
        bus,
        lambda r: any(s["base_v"] > DRIVING_V for s in after(states_of(r), restored + 4.0)),
        60,
        "a drive after the fresh onset",
        [daemon],
    )
    records = read_jsonl(bus)
    states = states_of(records)
    held = [s for s in states if restored + 0.3 <= s["recv_wall"] <= restored + 4.0]
    moved_again = next(s for s in after(states, restored + 4.0) if s["base_v"] > DRIVING_V)
    modes = [m for m in of_type(records, "ModeState") if restored <= m["recv_wall"]]
    first_after = after(states, restored)[:3]  # before the daemon's hold re-armed it
    print(
        f"\nHIL outage[{chain.wire}]: 3 s without packets; with the fist still held, max |v| "
        f"{max(abs(s['base_v']) for s in held):.3f} m/s over the 3.7 s after; moved again "
        f"{moved_again['recv_wall'] - restored:.1f} s after the outage (fresh onset)"
    )
    assert held and all(abs(s["base_v"]) < AT_REST for s in held)  # the held fist: no resume
    # the daemon released its clutch; motion came back only with a new engagement
    first_move = moved_again["recv_wall"]
    quiet = [m for m in modes if m["recv_wall"] < first_move]
    assert any(m["subsystems"] == 0 for m in quiet)
    assert any(s["watchdog"] == "TRIPPED" or s["awaiting_zero"] for s in first_after)
    assert "robot link: no robot heard" in daemon.log().split("publish failed", 1)[-1]
