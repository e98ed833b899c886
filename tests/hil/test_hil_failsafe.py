"""Fail safe on every error path (issue 12 §5), with real processes on a real bus.

Before, a trace line ``{"t_ms":0,"frame":1e999,"hands":[]}``, ``"stamp_us": 1e999`` or
``"[" * 100000`` killed the daemon with a 40-line traceback while the Husky was driving:
the last message on the wire was ``BaseVelocity v=0.56 valid`` and only the endpoint's
watchdog stopped the robot. A fatal signal (systemd's ``WatchdogSignal=SIGABRT``, SIGQUIT)
did the same. Now a bad line is skipped and counted, and whatever ends the daemon, its
stop is on the wire before it exits: the base comes to rest on that command, before the
endpoint's watchdog would have tripped.
"""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest

from tests.hil import inputs
from tests.hil.analysis import after, fmt, states_of
from tests.hil.chain import Chain, of_type, read_jsonl

pytestmark = [pytest.mark.netns, pytest.mark.slow]

DRIVING_V = 0.3  # m/s; the trace's hold commands ~0.56 m/s
AT_REST = 0.03  # m/s
CRASH_LINES = {
    "frame_1e999": '{"t_ms":%(t).1f,"frame":1e999,"hands":[]}',
    "stamp_us_1e999": '{"t_ms": %(t).1f, "hands": [], "stamp_us": 1e999}',
    "nested_100000": "[" * 100000,
}


def drive_with_a_bad_line(truth: Path, out: Path, bad: str) -> tuple[Path, int]:
    """The husky reel's left fist: onset, up, held 0.4 s; the bad line; held 0.4 s more
    (the Husky is still short of the floor scene's stand at ~0.9 m when the trace ends).
    (the trace, the bad line's number)"""
    hold = inputs.hold_frame(truth, "left_fist", 2.0)
    inputs.write_trace(truth, [*range(hold), *[hold] * 12], out)
    lines = out.read_text().splitlines()
    t_last = json.loads(lines[-1])["t_ms"]
    tail = []
    for n in range(1, 13):
        line = json.loads(lines[-1])
        line.update(t_ms=t_last + n * 1000 / 30, frame=len(lines) + n)
        tail.append(json.dumps(line))
    out.write_text("\n".join([*lines, bad % {"t": t_last + 16}, *tail]) + "\n")
    return out, len(lines) + 1


def stopped_by_the_command(records, chain: Chain) -> tuple[dict, dict, dict]:
    """The last commands are the stop, and the base comes to rest on it: before the
    watchdog (250 ms after the last command) trips."""
    base = of_type(records, "BaseVelocity")
    assert any(b["v"] > DRIVING_V for b in base), "it never drove"
    last_driving = max(i for i, b in enumerate(base) if b["v"] > DRIVING_V)
    stops = base[last_driving + 1 :]
    assert len(stops) >= 3 and all(s["valid"] and s["v"] == 0.0 for s in stops), stops[:4]
    beats = of_type(records, "Heartbeat")
    assert beats[-1]["state"] == "STOPPING", beats[-1]
    assert beats[-1]["recv_wall"] >= stops[-1]["recv_wall"] - 0.05
    states = after(states_of(records), base[last_driving]["recv_wall"])
    assert states[0]["base_v"] > DRIVING_V, states[0]  # moving when the stop went out
    rest = next(s for s in states if abs(s["base_v"]) < AT_REST)
    assert rest["watchdog"] == "OK", (rest, chain.logs())  # the stop did it, not the watchdog
    later = after(states, rest["recv_wall"])
    assert later and all(abs(s["base_v"]) < AT_REST for s in later)
    return base[last_driving], states[0], rest


@pytest.mark.parametrize("crash", list(CRASH_LINES), ids=list(CRASH_LINES))
def test_a_crash_line_mid_drive_is_skipped_and_the_stop_goes_out(
    chain, husky_reel, tmp_path, crash
) -> None:
    _, truth = husky_reel
    trace, line_no = drive_with_a_bad_line(truth, tmp_path / "drive.jsonl", CRASH_LINES[crash])
    bus = chain.start_recorder()
    chain.start_sim("husky_vx300")
    chain.wait_robot_state(bus)
    daemon = chain.start_daemon(trace, "husky_vx300")
    assert daemon.popen.wait(timeout=90) == 0, chain.logs()
    time.sleep(0.6)
    records = read_jsonl(bus)
    log = daemon.log()
    assert "Traceback" not in log, log[-3000:]
    skipped = [line for line in log.splitlines() if "bad trace line" in line]
    assert len(skipped) == 1 and f":{line_no}: bad trace line" in skipped[0], log[-2000:]
    beats = of_type(records, "Heartbeat")
    assert max(b["errors"] for b in beats) >= 1  # counted, and said on the bus
    # it went on driving after the bad line: the trace's last second is driving too
    base = of_type(records, "BaseVelocity")
    driving = [b for b in base if b["v"] > DRIVING_V]
    errored = next(b["recv_wall"] for b in beats if b["errors"] >= 1)
    assert driving[-1]["recv_wall"] - errored > 0.15
    last, moving, rest = stopped_by_the_command(records, chain)
    print(
        f"\nHIL crash line {crash}: skipped (1 error in the heartbeat), drove on at "
        f"v={fmt(last['v'])} m/s, then the stop; base from {fmt(moving['base_v'])} m/s to rest "
        f"{rest['recv_wall'] - last['recv_wall']:.2f} s after the last driving command, "
        f"watchdog {rest['watchdog']}"
    )


@pytest.mark.parametrize("chain", ["lcm", "can"], indirect=True)
@pytest.mark.parametrize("signum", [signal.SIGABRT, signal.SIGQUIT], ids=["SIGABRT", "SIGQUIT"])
def test_a_fatal_signal_mid_drive_sends_the_stop_before_the_exit(
    chain, long_drive_trace, signum
) -> None:
    bus = chain.start_recorder()
    chain.start_sim("husky_vx300")
    chain.wait_robot_state(bus)
    daemon = chain.start_daemon(long_drive_trace, "husky_vx300")

    def driving(records) -> bool:
        return any(s["base_v"] > DRIVING_V + 0.15 for s in states_of(records))

    chain.wait_for(bus, driving, 60, "the Husky driving", watch=chain.processes)
    daemon.signal(signum)
    assert daemon.popen.wait(timeout=5) == -signum  # it still dies of the signal
    time.sleep(1.0)
    records = read_jsonl(bus)
    assert "Traceback" not in daemon.log(), daemon.log()[-2000:]
    last, moving, rest = stopped_by_the_command(records, chain)
    print(
        f"\nHIL {signal.Signals(signum).name}[{chain.wire}]: stop on the wire before the "
        f"exit; base from {fmt(moving['base_v'])} m/s to rest "
        f"{rest['recv_wall'] - last['recv_wall']:.2f} s after the last "
        f"driving command (v={fmt(last['v'])}), watchdog {rest['watchdog']}"
    )
