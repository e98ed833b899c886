"""RobotState assembly: the controller's readout plus the endpoint's safety status."""

from __future__ import annotations

import math

from gesture_teleop.protocol.authority import AuthorityState
from gesture_teleop.protocol.messages import (
    MAX_HAND_CHANNELS,
    MAX_STATE_JOINTS,
    RejectCounters,
    RobotState,
    WatchdogState,
)
from gesture_teleop.sim_endpoint.robots.base import RobotReadout


def _padded(values: tuple[float, ...], size: int) -> tuple[float, ...]:
    values = tuple(float(v) if math.isfinite(v) else 0.0 for v in values[:size])
    return values + (0.0,) * (size - len(values))


def build_state(
    readout: RobotReadout,
    *,
    watchdog: WatchdogState,
    estop_engaged: bool,
    task_success: bool,
    rejected: RejectCounters,
    authority: AuthorityState | None = None,
    seq: int,
    stamp_us: int,
) -> RobotState:
    authority = authority or AuthorityState(
        nonce=0, lease_holder=0, awaiting_zero=False, keyed=False
    )
    return RobotState(
        base_x=readout.base_x,
        base_y=readout.base_y,
        base_yaw=readout.base_yaw,
        base_v=readout.base_v,
        base_omega=readout.base_omega,
        n_joints=min(len(readout.joint_positions), MAX_STATE_JOINTS),
        joint_positions=_padded(readout.joint_positions, MAX_STATE_JOINTS),
        gripper_opening=min(1.0, max(0.0, readout.gripper_opening)),
        hand_positions=_padded(readout.hand_positions, MAX_HAND_CHANNELS),
        watchdog=watchdog,
        estop_engaged=estop_engaged,
        ik_clamped=readout.ik_clamped,
        task_success=task_success,
        rejected=rejected,
        nonce=authority.nonce,
        lease_holder=authority.lease_holder,
        awaiting_zero=authority.awaiting_zero,
        keyed=authority.keyed,
        seq=seq & 0xFFFFFFFF,
        stamp_us=stamp_us,
    )
