"""Teleoperation through a Zenoh router: router, endpoint, daemon and a recorder as separate
processes over real TCP (and mutual TLS) on loopback in a private namespace, with an
impairment relay between the daemon and the router for the bad-network cases.

The driving input is the husky_drive landmark trace (see test_hil_faults.py). The recorder
connects to the router directly, so it sees what reaches the robot's side of the network.
The bad-network cases run with a key on every process (the command authority of issue 12:
robot nonces, lease, MAC, zero first); test_hil_zenoh_authority.py plays the attacker.
"""

from __future__ import annotations

import itertools
import signal
import time

import pytest

from tests.hil import inputs
from tests.hil.analysis import TICK_S, after, before, drive_of, fmt, states_of
from tests.hil.chain import VENV_BIN, of_type, read_jsonl
from tests.hil.zenoh_chain import RELAY_PORT, Tls, ZenohChain, fetch_json, sim_summary

pytestmark = [pytest.mark.netns, pytest.mark.slow]

WATCHDOG_S = 0.25
STATE_PERIOD_S = 1 / 50
AT_REST = 0.03
SCHEDULING_S = 0.05
DRIVING_V = 0.3
# The robot takes a nonce until 1 s after it replaced it (it rotates every 0.2 s), and the
# daemon echoes nonces it heard in the last 0.8 s: no command older than this is applied.
FRESHNESS_WINDOW_S = 1.0
RECONNECT_S = 2.0


@pytest.fixture(scope="session")
def idle_trace(husky_reel, hil_dir):
    """No hand in view for 60 s: the policy sends a valid stop at the command rate."""
    _, truth = husky_reel
    return inputs.write_trace(truth, [round(3.9 * 30)] * (30 * 60), hil_dir / "idle.jsonl")


def is_driving(records) -> bool:
    return any(s["base_v"] > DRIVING_V + 0.15 for s in states_of(records))


def start_robot(chain: ZenohChain, robot: str = "husky_vx300", name: str = "r1", *extra):
    return chain.start_robot_on(name, robot, *extra)


@pytest.mark.parametrize("zchain", ["tcp", "tls"], indirect=True)
def test_drive_through_a_router_with_the_robot_view(zchain, long_drive_trace):
    zchain.start_router()
    bus = start_robot(zchain)
    assert zchain.robots() == [["r1", "husky_vx300", "none"]]
    daemon = zchain.start_daemon_on("r1", long_drive_trace, "husky_vx300", "--preview-port", "8081")
    zchain.wait_for(bus, is_driving, 60, "the Husky driving", watch=zchain.processes)
    deadline = time.monotonic() + 40
    view = {}
    while time.monotonic() < deadline:
        view = fetch_json(zchain.netns, "http://127.0.0.1:8081/robot.json")
        if view["frames"] >= 2 and view["rtt_ms"] is not None:
            break
        time.sleep(0.5)

    def far(records) -> bool:
        return any(s["base_x"] > 0.35 for s in states_of(records))

    zchain.wait_for(bus, far, 30, "the Husky 0.35 m out", watch=[daemon])
    holder = states_of(read_jsonl(bus))[-1]["lease_holder"]
    listed = zchain.robots()  # the liveliness token names the lease holder
    daemon.signal(signal.SIGTERM)
    assert daemon.popen.wait(timeout=10) == 0, zchain.logs()
    time.sleep(0.3)
    released = zchain.robots()  # a STOPPING heartbeat released the lease
    records = read_jsonl(bus)
    states = after(states_of(records), of_type(records, "BaseVelocity")[0]["recv_wall"])
    drive = drive_of(states)
    print(
        f"\nHIL zenoh[{zchain.wire}]: drove {fmt(drive.along)} m, peak {fmt(drive.peak_v)} m/s;"
        f" robot view {view.get('frames')} frames at {view.get('fps')} fps, round trip "
        f"{view.get('rtt_ms')} ms (max {view.get('rtt_max_ms')})"
    )
    assert drive.along > 0.3 and abs(drive.lateral) < 0.02 and drive.peak_v > 0.45
    assert sum(states[-1]["rejected"].values()) == 0
    assert holder != 0 and f"session is {holder:x}" in daemon.log()
    assert listed == [["r1", "husky_vx300", f"{holder:x}"]], listed
    assert released == [["r1", "husky_vx300", "none"]], released
    assert view["frames"] >= 2 and (view["width"], view["height"]) == (320, 240)
    assert 0 < view["rtt_ms"] < 1000
    if zchain.tls is not None:  # a board whose certificate another CA signed cannot join
        rogue_ca = Tls.make(zchain.dir / "rogue", ("rogue",))
        rogue = rogue_ca.member_config("rogue", ca=zchain.tls.folder / "ca.pem")
        refused = zchain.netns.run(
            [str(VENV_BIN / "gesture-daemon"), "robots", "--zenoh-config", str(rogue)],
            capture_output=True,
            text=True,
            check=False,
        )
        assert refused.returncode == 1 and "cannot open a Zenoh session" in refused.stderr
        plain = zchain.netns.run(
            [str(VENV_BIN / "gesture-daemon"), "robots", "--zenoh-mode", "client",
             "--zenoh-connect", "tcp/127.0.0.1:7447"],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        assert plain.returncode == 1  # no plain TCP into a TLS-only router


def test_two_robots_and_two_operators_never_see_each_others_commands(
    zchain, long_drive_trace, idle_trace
):
    zchain.start_router()
    bus1 = start_robot(zchain, name="r1")
    bus2 = start_robot(zchain, "husky_vx300", "r2", "--view-rate", "0")
    zchain.start_daemon_on("r1", long_drive_trace, "husky_vx300", name="d1")
    zchain.start_daemon_on("r2", idle_trace, "husky_vx300", name="d2")
    zchain.wait_for(bus1, is_driving, 60, "r1 driving", watch=zchain.processes)
    zchain.wait_for(bus2, lambda r: len(of_type(r, "BaseVelocity")) > 30, 30, "d2's commands")
    time.sleep(1.0)
    one, two = read_jsonl(bus1), read_jsonl(bus2)
    v1 = [c["v"] for c in of_type(one, "BaseVelocity")]
    v2 = [c["v"] for c in of_type(two, "BaseVelocity")]
    states2 = after(states_of(two), of_type(two, "BaseVelocity")[0]["recv_wall"] + 0.2)
    print(
        f"\nHIL zenoh two robots: r1 commanded up to {max(v1):.2f} m/s, r2 only {set(v2)}; "
        f"r2 moved at most {max(abs(s['base_v']) for s in states2):.4f} m/s"
    )
    assert max(v1) > DRIVING_V and set(v2) == {0.0}  # each key space has its own operator
    assert all(abs(s["base_v"]) < 1e-3 and s["watchdog"] == "OK" for s in states2)
    for records in (one, two):
        assert sum(states_of(records)[-1]["rejected"].values()) == 0  # nothing foreign arrived


def test_daemon_refuses_a_robot_of_another_profile(zchain, long_drive_trace):
    zchain.start_router()
    bus = start_robot(zchain, "stretch", "r1", "--view-rate", "0")
    daemon = zchain.start_daemon_on("r1", long_drive_trace, "husky_vx300")
    assert daemon.popen.wait(timeout=60) == 2, zchain.logs()
    log = daemon.log()
    errors = [line for line in log.splitlines() if line.startswith("gesture-daemon:")]
    assert errors == [
        "gesture-daemon: robot 'r1' runs profile stretch, this daemon husky_vx300: refusing "
        "to drive it (use --profile stretch or the name of a husky_vx300 robot)"
    ], log
    assert "Traceback" not in log
    time.sleep(0.5)
    assert not [r for r in read_jsonl(bus) if r["type"] != "RobotState"]  # nothing was sent


@pytest.mark.parametrize("delay_ms", [50, 150])
def test_added_delay_the_robot_follows_and_no_command_is_older_than_the_window(
    zchain, long_drive_trace, delay_ms
):
    zchain.start_router()
    bus = start_robot(zchain, "husky_vx300", "r1", "--view-rate", "0")
    relay = zchain.start_relay(delay_ms, 20)
    try:
        daemon = zchain.start_daemon_on("r1", long_drive_trace, "husky_vx300", port=RELAY_PORT)
        zchain.wait_for(bus, is_driving, 60, "the Husky driving", watch=zchain.processes)
        time.sleep(1.0)
        daemon.signal(signal.SIGTERM)
        assert daemon.popen.wait(timeout=10) == 0
    finally:
        relay.close()
    sim = next(p for p in zchain.processes if p.name == "sim_r1")
    assert sim.stop() == 0
    summary = sim_summary(sim.log())
    records = read_jsonl(bus)
    states = after(states_of(records), of_type(records, "BaseVelocity")[0]["recv_wall"])
    drive = drive_of(states)
    print(
        f"\nHIL zenoh +{delay_ms}±20 ms: drove {fmt(drive.along)} m, peak {fmt(drive.peak_v)}"
        f" m/s; command age at the robot median {summary['age_median_ms']:.0f} ms, p99 "
        f"{summary['age_p99_ms']:.0f} ms, max {summary['age_max_ms']:.0f} ms"
    )
    assert drive.peak_v > 0.45 and drive.along > 0.3  # it follows, delayed
    assert summary["age_median_ms"] >= delay_ms - 20  # the relay's delay is really there
    assert summary["age_max_ms"] < 1000 * FRESHNESS_WINDOW_S


def test_a_stalled_link_never_delivers_commands_older_than_the_window(zchain, long_drive_trace):
    """A 1.5 s outage that TCP rides out: the backlog arrives in one burst afterwards, with
    nonces the robot replaced more than a second ago (or none: the daemon stopped echoing
    after 0.8 s without a RobotState). The robot refuses all of it."""
    zchain.use_key()
    zchain.start_router()
    bus = start_robot(zchain, "husky_vx300", "r1", "--view-rate", "0")
    relay = zchain.start_relay()
    try:
        daemon = zchain.start_daemon_on("r1", long_drive_trace, "husky_vx300", port=RELAY_PORT)
        zchain.wait_for(bus, is_driving, 60, "the Husky driving", watch=zchain.processes)
        relay.send("stall")
        stalled = time.time()
        time.sleep(1.5)
        relay.send("restore")
        restored = time.time()
        time.sleep(1.0)
        daemon.signal(signal.SIGTERM)
        assert daemon.popen.wait(timeout=10) == 0
    finally:
        relay.close()
    sim = zchain.sim()
    assert sim.stop() == 0
    summary = sim_summary(sim.log())
    states = states_of(read_jsonl(bus))
    during = [s for s in states if stalled + 0.4 <= s["recv_wall"] <= restored]
    refused = before(states, restored + 0.5)[-1]["rejected"]["bad_mac"]
    refused -= before(states, restored)[-1]["rejected"]["bad_mac"]
    print(
        f"\nHIL zenoh stall 1.5 s: oldest command the robot took {summary['age_max_ms']:.0f} ms;"
        f" the backlog: {refused} refused (old or no nonce)"
    )
    assert during and all(s["watchdog"] == "TRIPPED" for s in during)  # it was really cut off
    assert summary["age_max_ms"] < 1000 * FRESHNESS_WINDOW_S
    assert refused >= 20  # the backlog did arrive, and the nonce window refused it


def test_link_cut_mid_drive_stops_the_base_until_a_fresh_engagement(zchain, regrip_trace):
    """The base stops within the watchdog; when the link is back the daemon (fist still
    held) and the robot (zero first after the trip) keep it stopped; it drives again only
    after the operator lets go and engages afresh."""
    zchain.use_key()
    zchain.start_router()
    bus = start_robot(zchain, "husky_vx300", "r1", "--view-rate", "0")
    relay = zchain.start_relay()
    try:
        daemon = zchain.start_daemon_on("r1", regrip_trace, "husky_vx300", port=RELAY_PORT)
        zchain.wait_for(bus, is_driving, 60, "the Husky driving", watch=zchain.processes)
        relay.send("cut")
        cut = time.time()
        time.sleep(1.5)
        relay.send("restore")
        restored = time.time()
        zchain.wait_for(
            bus,
            lambda r: bool(after(of_type(r, "BaseVelocity"), restored)),
            15,
            "the daemon back through the relay",
        )
        back = time.time()
        zchain.wait_for(
            bus,
            lambda r: any(s["base_v"] > DRIVING_V for s in after(states_of(r), back)),
            40,
            "a drive after the operator's fresh engagement",
            watch=[daemon],
        )
    finally:
        relay.close()
    records = read_jsonl(bus)
    commands = of_type(records, "BaseVelocity")
    last = before(commands, cut + 0.05)[-1]
    assert last["v"] > DRIVING_V  # it was cut while driving
    later = after(states_of(records), last["recv_wall"])
    tripped = next(s for s in later if s["watchdog"] == "TRIPPED")
    stopped = next(s for s in later if abs(s["base_v"]) < AT_REST)
    trip_delay = tripped["stamp_us"] * 1e-6 - last["recv_wall"]
    stop_delay = stopped["stamp_us"] * 1e-6 - last["recv_wall"]
    engaged = next(c for c in after(commands, back) if c["v"] > 0)  # the fresh engagement
    held = [c for c in after(commands, back) if c["recv_wall"] < engaged["recv_wall"]]
    quiet = [s for s in after(states_of(records), back) if s["recv_wall"] <= engaged["recv_wall"]]
    released = [
        m for m in of_type(records, "ModeState") if back < m["recv_wall"] < engaged["recv_wall"]
    ]
    first_cmd_back = after(commands, restored)[0]["recv_wall"]
    outage = [s for s in states_of(records) if cut + 0.4 <= s["recv_wall"] < first_cmd_back]
    print(
        f"\nHIL zenoh link cut: watchdog tripped {1000 * trip_delay:.0f} ms, base at rest "
        f"{1000 * stop_delay:.0f} ms after the last command; link back after "
        f"{back - restored:.2f} s; then {len(held)} holds over "
        f"{engaged['recv_wall'] - back:.1f} s (max |v| at the robot "
        f"{max(abs(s['base_v']) for s in quiet):.3f}) until the fresh engagement"
    )
    assert trip_delay <= WATCHDOG_S + TICK_S + STATE_PERIOD_S + SCHEDULING_S
    assert stop_delay <= WATCHDOG_S + TICK_S + STATE_PERIOD_S + SCHEDULING_S
    # cut off, the robot tripped, freed the lease and waits for a zero before any motion
    assert outage and all(
        s["watchdog"] == "TRIPPED" and s["awaiting_zero"] and not s["lease_holder"] for s in outage
    )
    assert held and all(c["v"] == 0.0 for c in held)  # the clutch released, fist still held
    assert engaged["recv_wall"] - back > 2.0  # the trace's fist was held for seconds more
    assert quiet and all(abs(s["base_v"]) < AT_REST for s in quiet)
    # the daemon's zero re-armed the robot (fed, no longer awaiting zero) before the drive:
    # the held command was never resumed, and the fresh one needed no further outage rule
    rearmed = [s for s in quiet if s["watchdog"] == "OK" and not s["awaiting_zero"]]
    assert rearmed and rearmed[0]["recv_wall"] < engaged["recv_wall"] - 1.0
    assert any(m["subsystems"] == 0 for m in released)  # the operator let go in between


def test_router_restart_both_sides_reconnect_and_nothing_is_applied_twice(zchain, long_drive_trace):
    zchain.use_key()
    router = zchain.start_router()
    bus = start_robot(zchain, "husky_vx300", "r1", "--view-rate", "0")
    zchain.start_daemon_on("r1", long_drive_trace, "husky_vx300")
    zchain.wait_for(bus, is_driving, 60, "the Husky driving", watch=zchain.processes)
    router.signal(signal.SIGKILL)
    router.popen.wait(timeout=5)
    killed = time.time()
    time.sleep(0.5)
    up = zchain.wait_log(zchain.start_router("router2"), "listening on", 20)

    def both_back(records) -> bool:
        return bool(after(of_type(records, "BaseVelocity"), up)) and bool(
            after(states_of(records), up)
        )

    zchain.wait_for(bus, both_back, 10, "commands and states through the new router")
    time.sleep(2.0)
    records = read_jsonl(bus)
    first_cmd = after(of_type(records, "BaseVelocity"), up)[0]["recv_wall"] - up
    first_state = after(states_of(records), up)[0]["recv_wall"] - up
    back = after(states_of(records), up + first_state)
    print(
        f"\nHIL zenoh router restart: down {up - killed:.2f} s; commands back "
        f"{first_cmd:.2f} s and robot state back {first_state:.2f} s after it was up; then "
        f"max |v| {max(abs(s['base_v']) for s in back):.3f} (the fist still held)"
    )
    assert first_cmd <= RECONNECT_S and first_state <= RECONNECT_S
    for kind in ("BaseVelocity", "Gripper", "ModeState", "Heartbeat", "RobotState"):
        seqs = [r["seq"] for r in of_type(records, kind)]
        assert all(b > a for a, b in itertools.pairwise(seqs)), kind  # no repeats, in order
    last = states_of(records)[-1]
    assert last["rejected"]["stale_counter"] == 0  # nothing arrived twice at the robot
    assert last["watchdog"] == "OK"  # the daemon's holds feed it again, through the new router
    # the held fist does not resume the drive: the daemon released its clutch and the
    # robot waited for a zero after its watchdog trip
    assert all(abs(s["base_v"]) < AT_REST for s in back)
    assert last["lease_holder"] != 0 and not last["awaiting_zero"]


def test_gesture_router_refuses_bad_flags_in_one_line(netns):
    result = netns.run(
        [str(VENV_BIN / "gesture-router"), "--listen", "127.0.0.1:7447"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert result.stderr.startswith("gesture-router: --listen '127.0.0.1:7447'")
    busy = netns.popen([str(VENV_BIN / "gesture-router"), "--listen", "tcp/127.0.0.1:7447"])
    try:
        time.sleep(2.0)
        second = netns.run(
            [str(VENV_BIN / "gesture-router"), "--listen", "tcp/127.0.0.1:7447"],
            capture_output=True,
            text=True,
            check=False,
            timeout=30,
        )
        assert second.returncode == 1 and "cannot start" in second.stderr
    finally:
        busy.send_signal(signal.SIGTERM)
        assert busy.wait(timeout=10) == 0
