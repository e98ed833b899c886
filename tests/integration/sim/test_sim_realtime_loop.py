"""The realtime endpoint loop: it keeps real time and its rates (240 Hz physics, RobotState
at 50 Hz, commands acted on within a tick) while waking only when something is due."""

from __future__ import annotations

import statistics
import threading
import time

import pytest
from gesture_teleop.protocol.messages import BaseVelocity, Gripper, RobotState
from gesture_teleop.protocol.transports import open_transport
from gesture_teleop.sim_endpoint.config import EndpointConfig
from gesture_teleop.sim_endpoint.endpoint import Endpoint

SECONDS = 2.0
TICK = 1 / 240


def test_the_paced_loop_keeps_real_time_and_its_rates() -> None:
    """In-process (inproc transport): a sender thread streams at 30 Hz, as the daemon does:
    echoing the robot's latest nonce, a zero first (protocol v2 authority)."""
    endpoint_side = open_transport("inproc", bus="realtime-loop")
    sender_side = open_transport("inproc", bus="realtime-loop")
    endpoint = Endpoint(EndpointConfig(robot="husky_vx300", duration_s=SECONDS), endpoint_side)
    waits = 0  # every time the loop blocks: in a wait or in a poll with a timeout
    wait, poll = endpoint._wait, endpoint_side.poll

    def counted_wait(timeout: float) -> None:
        nonlocal waits
        waits += 1
        wait(timeout)

    def counted_poll(timeout: float = 0.0) -> int:
        nonlocal waits
        waits += timeout > 0
        return poll(timeout)

    endpoint._wait, endpoint_side.poll = counted_wait, counted_poll
    sent = 0
    stop = threading.Event()

    nonces: list[int] = []
    sender_side.subscribe(lambda state: nonces.append(state.nonce), (RobotState,))

    def stream() -> None:
        nonlocal sent
        seq = 0
        while not stop.wait(1 / 30):
            sender_side.poll(0.0)
            if not nonces:
                continue  # no state yet: nothing to echo
            seq += 1
            now_us = time.time_ns() // 1000
            v = 0.3 if seq > 1 else 0.0  # the zero that arms the robot
            sender_side.publish(BaseVelocity(v=v, seq=seq, stamp_us=now_us), nonce=nonces[-1])
            sender_side.publish(Gripper(opening=0.5, seq=seq, stamp_us=now_us), nonce=nonces[-1])
            sent += 2

    thread = threading.Thread(target=stream, daemon=True)
    began = time.monotonic()
    thread.start()
    try:
        stats = endpoint.run()
    finally:
        stop.set()
        thread.join()
        endpoint.close()
    wall = time.monotonic() - began
    # physics and states by sim time: exact
    assert stats.ticks == round(SECONDS * 240)
    assert stats.states_published == round(SECONDS * 50)
    # real time: the sim seconds took about as many wall seconds (lenient: a shared machine)
    assert 0.95 * SECONDS <= wall <= 1.5 * SECONDS, wall
    # every command that arrived was acted on, typically within a tick
    assert stats.applied >= sent - 4 > 0
    assert statistics.median(stats.apply_latency_s) < 2 * TICK
    # it slept between the ticks that must happen on time: far fewer waits than ticks
    assert waits < 0.75 * stats.ticks, (waits, stats.ticks)


@pytest.mark.netns
def test_gesture_sim_keeps_the_state_rate_over_lcm(sim_run) -> None:
    """The real process under a 30 Hz command stream: states go out every 1/50 s of sim
    time and are stamped with the wall time, so a 50 Hz rate by their stamps says that sim
    time keeps up with wall time."""
    sim_run.start_sim("husky_vx300")
    zero = [{"type": "BaseVelocity", "v": 0.0}, {"type": "ModeState", "mode": "IDLE"}]
    stream = [
        {"type": "BaseVelocity", "v": 0.2},
        {"type": "ArmTarget", "joint_mask": 1, "joint_positions": [0.1, 0, 0, 0, 0, 0, 0]},
        {"type": "Gripper", "opening": 0.5},
        {"type": "ModeState", "mode": "ACTIVE"},
    ]
    segments = [{"duration": 0.1, "messages": zero}, {"duration": 3.0, "messages": stream}]
    script = {"rate_hz": 30, "segments": segments}
    states, _ = sim_run.send(script)
    stamps = [s["stamp_us"] / 1e6 for s in states]
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert 45 <= rate <= 55, rate
    assert states[-1]["watchdog"] == "OK" and states[-1]["base_x"] > 0.3
    assert len(states) >= 0.8 * 50 * 3.0
    assert sim_run.stop() == 0
