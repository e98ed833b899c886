"""Faults in the running chain, each with real processes on a real bus in a private namespace.

The driving input is a landmark trace cut from the husky_drive reel's ground truth (the
MediaPipe landmarks of the real photos, moved as the reel moves them): these tests exercise
the daemon's policy/publisher, the wire and the endpoint's safety, and a trace keeps the
daemon at its full command rate however loaded the machine is.
"""

from __future__ import annotations

import itertools
import json
import signal
import sys
import time

import pytest

from tests.hil.analysis import TICK_S, after, before, drive_of, fmt, sim_time, states_of
from tests.hil.chain import Chain, of_type, read_jsonl

pytestmark = [pytest.mark.netns, pytest.mark.slow]

WATCHDOG_S = 0.25
STATE_PERIOD_S = 1 / 50
AT_REST = 0.03  # m/s: the chassis settles from a small contact bounce after the brake
SCHEDULING_S = 0.05  # wire + scheduling of several processes on a shared 2-core machine
DRIVING_V = 0.3  # m/s; the trace's hold commands ~0.56 m/s


def is_driving(records) -> bool:
    return any(s["base_v"] > DRIVING_V + 0.15 for s in states_of(records))


def start_driving(chain: Chain, trace) -> tuple:
    bus = chain.start_recorder()
    chain.start_sim("husky_vx300", name="sim")
    chain.wait_robot_state(bus)
    daemon = chain.start_daemon(trace, "husky_vx300")
    chain.wait_for(bus, is_driving, 60, "the Husky driving", watch=chain.processes)
    return bus, daemon


@pytest.mark.parametrize("chain", ["lcm", "can"], indirect=True)
def test_kill_9_daemon_mid_drive_stops_the_base(chain, long_drive_trace):
    bus, daemon = start_driving(chain, long_drive_trace)
    daemon.signal(signal.SIGKILL)
    assert daemon.popen.wait(timeout=5) == -signal.SIGKILL
    time.sleep(1.0)
    records = read_jsonl(bus)

    last_cmd = of_type(records, "BaseVelocity")[-1]
    assert last_cmd["valid"] and last_cmd["v"] > DRIVING_V, last_cmd  # it died driving
    t_last = last_cmd["recv_wall"]
    states = states_of(records)
    moving = before(states, t_last)[-1]
    assert moving["watchdog"] == "OK" and moving["base_v"] > DRIVING_V, moving
    later = after(states, t_last)
    tripped = next(s for s in later if s["watchdog"] == "TRIPPED")
    stopped = next(s for s in later if abs(s["base_v"]) < AT_REST)
    # Endpoint stamps: stamp_us is the endpoint's wall clock when it published the state,
    # seq counts 1/50 s of its sim time.
    trip_delay = tripped["stamp_us"] * 1e-6 - t_last
    ramp_sim = sim_time(stopped) - sim_time(tripped)
    stop_delay = stopped["stamp_us"] * 1e-6 - t_last
    v_at_trip = [s for s in states if s["watchdog"] == "OK"][-1]["base_v"]  # last fed state
    print(
        f"\nHIL kill -9[{chain.wire}]: last command v={fmt(last_cmd['v'])} m/s; watchdog "
        f"tripped {1000 * trip_delay:.0f} ms after it (endpoint clock); base 0 after a "
        f"{1000 * ramp_sim:.0f} ms brake (sim time) from {fmt(v_at_trip)} m/s, "
        f"{1000 * stop_delay:.0f} ms after the last command"
    )
    # The endpoint's deadman brake: the base is at rest within 250 ms + one tick of the
    # last command (+ one state period for a RobotState to show it, + scheduling slack of
    # two processes on a shared 2-core machine).
    assert WATCHDOG_S - 0.02 <= trip_delay <= WATCHDOG_S + TICK_S + STATE_PERIOD_S + SCHEDULING_S
    assert ramp_sim <= TICK_S + STATE_PERIOD_S + 1e-6
    assert stop_delay <= WATCHDOG_S + TICK_S + STATE_PERIOD_S + SCHEDULING_S
    rest = [s for s in later if s["seq"] > stopped["seq"]]
    assert len(rest) > 20 and all(abs(s["base_v"]) < AT_REST for s in rest)  # never moves again
    assert all(s["watchdog"] == "TRIPPED" for s in rest)


def test_endpoint_killed_and_restarted_resumes_on_fresh_commands(chain, pulsed_drive_trace):
    """A new endpoint process is a new robot: it publishes its own nonces and waits for a
    zero first, so the daemon's held command from before does not drive it; the daemon
    releases its clutch, and the robot drives again on the operator's next engagement."""
    bus, daemon = start_driving(chain, pulsed_drive_trace)
    daemon_pid = daemon.pid
    sim1 = chain.processes[1]
    sim1.signal(signal.SIGKILL)
    assert sim1.popen.wait(timeout=5) == -signal.SIGKILL
    killed = time.time()
    time.sleep(1.0)
    assert daemon.alive(), chain.logs()
    restarted = time.time()
    chain.start_sim("husky_vx300", name="sim2")

    def sim2_driving(records) -> bool:
        return any(s["base_v"] > DRIVING_V for s in after(states_of(records), restarted))

    chain.wait_for(bus, sim2_driving, 60, "the restarted endpoint driving", watch=[daemon])
    time.sleep(1.0)
    records = read_jsonl(bus)
    assert daemon.alive() and daemon.pid == daemon_pid  # the very same daemon process

    beats = after(of_type(records, "Heartbeat"), killed)
    gaps = [b["recv_wall"] - a["recv_wall"] for a, b in itertools.pairwise(beats)]
    assert beats and all(b["state"] == "RUNNING" for b in beats), {b["state"] for b in beats}
    assert max(gaps) < 0.6, max(gaps)  # 5 Hz heartbeats straight through the endpoint's death

    new_states = after(states_of(records), restarted)
    assert new_states[0]["seq"] < 100  # a new endpoint process: its state counter restarted
    assert abs(new_states[0]["base_x"]) < 0.01  # ... and its Husky starts at the origin
    moving = [s for s in new_states if s["base_v"] > DRIVING_V]
    commands = of_type(records, "BaseVelocity")
    fresh = after(commands, restarted)
    # what the new endpoint moves on: commands captured after it started, never older ones
    assert fresh and all(c["stamp_us"] * 1e-6 > restarted - 0.3 for c in fresh)
    assert fresh[0]["seq"] > before(commands, killed)[-1]["seq"]  # the same stream, going on
    # the first motion of the new robot follows a disengagement and a fresh engagement
    first_move = moving[0]["recv_wall"]
    modes = [
        m for m in after(of_type(records, "ModeState"), restarted) if m["recv_wall"] < first_move
    ]
    released = [i for i, m in enumerate(modes) if m["subsystems"] == 0]
    assert released and any(m["subsystems"] != 0 for m in modes[released[0] :])
    first_state = new_states[0]
    assert first_state["awaiting_zero"] and first_state["lease_holder"] == 0
    drive = drive_of(new_states)
    print(
        f"\nHIL endpoint restart: daemon pid {daemon_pid} kept running, {len(beats)} heartbeats"
        f" after the kill (max gap {max(gaps):.2f} s); new endpoint moving "
        f"{moving[0]['stamp_us'] * 1e-6 - restarted:.2f} s after its start (after a fresh "
        f"engagement), drove {fmt(drive.along)} m"
    )
    assert drive.along > 0.2 and abs(drive.lateral) < 0.02
    daemon.signal(signal.SIGTERM)
    assert daemon.popen.wait(timeout=10) == 0


def run_short_drive(chain: Chain, trace, name: str, flood_rate: float = 0.0) -> tuple:
    """One run of the short drive; with a flooder process when ``flood_rate``."""
    bus = chain.start_recorder(name=name)
    sim = chain.start_sim("husky_vx300", name=f"sim_{name}")
    chain.wait_robot_state(bus)
    daemon = chain.start_daemon(trace, "husky_vx300", name=f"daemon_{name}")
    flood = None
    if flood_rate:
        chain.wait_for(bus, lambda r: bool(of_type(r, "BaseVelocity")), 60, "commands")
        argv = [sys.executable, "-m", "gesture_teleop.tools.flood", *chain.wire_args]
        flood = chain.start(
            f"flood_{name}", [*argv, "--duration", "7", "--rate", str(flood_rate), "--seed", "7"]
        )
    assert daemon.popen.wait(timeout=90) == 0, chain.logs()
    summary = {}
    if flood is not None:
        assert flood.popen.wait(timeout=30) == 0, flood.log()
        summary = json.loads(flood.log().strip().splitlines()[-1])
    time.sleep(0.4)
    records = read_jsonl(bus)
    sim.stop()
    for p in chain.processes:
        if p.name.startswith(name) and p.alive():
            p.stop()
    return records, summary


@pytest.mark.parametrize("chain", ["lcm", "can"], indirect=True)
def test_flood_of_bad_frames_changes_nothing(chain, short_drive_trace):
    clean, _ = run_short_drive(chain, short_drive_trace, "clean")
    flooded, summary = run_short_drive(chain, short_drive_trace, "flooded", flood_rate=500)

    def outcome(records):
        first = of_type(records, "BaseVelocity")[0]["recv_wall"]
        states = after(states_of(records), first)
        return drive_of(states), states[-1]

    (drive_a, last_a), (drive_b, last_b) = outcome(clean), outcome(flooded)
    rejected_a, rejected_b = last_a["rejected"], last_b["rejected"]
    print(
        f"\nHIL flood[{chain.wire}]: flooder sent {summary.get('sent')} bad frames "
        f"{summary.get('by_category')}; endpoint rejected {rejected_b} (clean run "
        f"{rejected_a}); drove {fmt(drive_a.along)} m clean vs {fmt(drive_b.along)} m "
        f"flooded, peak v {fmt(drive_a.peak_v)} vs {fmt(drive_b.peak_v)} m/s, gripper "
        f"{last_a['gripper_opening']:.3f} vs {last_b['gripper_opening']:.3f}"
    )
    # the clean run refuses nothing but the daemon's holds sent before it heard the first
    # nonce (bad_mac, all of them before the robot first names the daemon as its holder)
    assert {k: v for k, v in rejected_a.items() if k != "bad_mac"} == dict.fromkeys(
        (k for k in rejected_a if k != "bad_mac"), 0
    )
    held = next(s for s in states_of(clean) if s["lease_holder"])
    assert rejected_a["bad_mac"] == held["rejected"]["bad_mac"] <= 60, rejected_a
    assert summary["sent"] > 1000, summary
    assert sum(rejected_b.values()) > 300, rejected_b  # the endpoint saw and refused them
    assert drive_a.along > 0.2  # the clean run really drove
    # same motion within 5 cm + 10 % (frames the daemon drops under load differ run to run)
    assert abs(drive_b.along - drive_a.along) <= 0.05 + 0.1 * drive_a.along
    assert abs(drive_b.peak_v - drive_a.peak_v) <= 0.05
    assert abs(drive_b.lateral) < 0.01 and abs(drive_b.yaw_change) < 0.01
    assert last_a["gripper_opening"] < 0.1 and last_b["gripper_opening"] < 0.1
    assert not last_b["estop_engaged"]


def test_dead_camera_daemon_publishes_stop_and_keeps_retrying(chain):
    """The daemon's live sources are V4L2 devices; this machine has none, so the camera is a
    device node that is not there (unplugged). The daemon must keep running, command a valid
    stop at its command rate (so the endpoint's watchdog stays fed and the base still), say
    DEGRADED / camera_ok=false, and keep trying to reopen it."""
    bus = chain.start_recorder()
    chain.start_sim("husky_vx300")
    chain.wait_robot_state(bus)
    daemon = chain.start_daemon("/dev/video97", "husky_vx300")
    chain.wait_for(
        bus, lambda r: len(of_type(r, "Heartbeat")) >= 20, 60, "4 s of heartbeats", [daemon]
    )
    records = read_jsonl(bus)
    assert daemon.alive()
    daemon.signal(signal.SIGTERM)
    assert daemon.popen.wait(timeout=10) == 0

    commands = of_type(records, "BaseVelocity")
    span = commands[-1]["recv_wall"] - commands[0]["recv_wall"]
    assert all(c["valid"] and c["v"] == 0.0 and c["omega"] == 0.0 for c in commands)
    assert len(commands) / span > 20, len(commands) / span  # stop at the command rate
    beats = of_type(records, "Heartbeat")
    running = [b for b in beats if b["state"] != "STARTING"]
    assert running and all(b["state"] == "DEGRADED" and not b["camera_ok"] for b in running)
    assert running[-1]["errors"] > running[0]["errors"]  # reopen attempts go on
    states = after(states_of(records), commands[0]["recv_wall"] + 0.1)
    assert states and all(s["watchdog"] == "OK" for s in states)  # fed by the valid stop
    assert all(abs(s["base_v"]) < 1e-3 for s in states)
    attempts = daemon.log().count("cannot open camera")
    print(
        f"\nHIL dead camera: {len(commands) / span:.1f} Hz of valid stop, heartbeat errors "
        f"{running[0]['errors']} -> {running[-1]['errors']}, {attempts} logged open failures"
    )
