"""Reading the bus recording of a HIL run: the endpoint's RobotState and the daemon's messages."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from tests.hil.chain import Record, of_type

STATE_RATE_HZ = 50.0  # gesture-sim's default RobotState rate (one state per 1/50 s sim time)
TICK_S = 1.0 / 240.0  # one physics / control tick


@dataclass(frozen=True)
class Drive:
    along: float  # m, displacement along the initial heading
    lateral: float  # m, displacement across it
    yaw_change: float  # rad
    peak_v: float  # m/s, measured by the endpoint


def drive_of(states: Sequence[Record]) -> Drive:
    first, last = states[0], states[-1]
    yaw0 = first["base_yaw"]
    dx, dy = last["base_x"] - first["base_x"], last["base_y"] - first["base_y"]
    return Drive(
        along=dx * math.cos(yaw0) + dy * math.sin(yaw0),
        lateral=-dx * math.sin(yaw0) + dy * math.cos(yaw0),
        yaw_change=math.remainder(last["base_yaw"] - yaw0, math.tau),
        peak_v=max(s["base_v"] for s in states),
    )


def states_of(records: Sequence[Record]) -> list[Record]:
    return of_type(records, "RobotState")


def sim_time(state: Record) -> float:
    """The endpoint's sim time of a state: states go out every 1/50 s of sim time."""
    return state["seq"] / STATE_RATE_HZ


def after(records: Sequence[Record], wall: float) -> list[Record]:
    return [r for r in records if r["recv_wall"] > wall]


def before(records: Sequence[Record], wall: float) -> list[Record]:
    return [r for r in records if r["recv_wall"] <= wall]


def fmt(value: float) -> str:
    return f"{value:.3f}"


def assert_a_replay_moved_nothing(states: list[dict]) -> float:
    """After a replay into a fresh robot: it never moved, no replayed session ever got
    control, the replayed commands were refused (old nonces) and counted, and the watchdog
    never saw a command. Returns how far it moved, m."""
    moved = max(abs(s["base_x"]) + abs(s["base_y"]) for s in states)
    last = states[-1]
    assert moved < 0.01
    assert last["lease_holder"] == 0
    assert last["rejected"]["bad_mac"] > 50
    assert all(s["watchdog"] == "NEVER_COMMANDED" for s in states)
    return moved
