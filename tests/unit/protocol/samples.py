"""Fixed sample messages (golden vectors) and hypothesis strategies for every message type.

Regenerate the golden files after an *intended* wire change:
    .venv/bin/python tests/unit/protocol/samples.py --write
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from gesture_teleop.protocol import validation as v
from gesture_teleop.protocol.messages import (
    MAX_STATE_JOINTS,
    REJECT_FIELDS,
    ArmMode,
    ArmTarget,
    BaseVelocity,
    DaemonState,
    EStop,
    EStopReason,
    Gripper,
    GripperAction,
    HandJoints,
    Heartbeat,
    LinkStatus,
    ModelVariant,
    ModeState,
    ProfileId,
    RejectCounters,
    RobotState,
    TeleopMode,
    WatchdogState,
)
from hypothesis import strategies as st

DATA = Path(__file__).resolve().parent / "data"
GOLDEN_LCM = DATA / "golden_lcm.json"
GOLDEN_CAN = DATA / "golden_can.json"
GOLDEN_SESSION = 0x0123456789ABCDEF
GOLDEN_STAMP_US = 1_765_000_000_123_000  # fixed, on a whole millisecond
GOLDEN_KEY = bytes(range(32))
GOLDEN_NONCE = 0x5EED1234
GOLDEN_CAN_SESSION = 0xBEEF


def golden_messages() -> dict[str, object]:
    h = {"seq": 41, "stamp_us": GOLDEN_STAMP_US}
    return {
        "base_velocity": BaseVelocity(v=0.75, omega=-1.25, **h),
        "base_velocity_invalid": BaseVelocity(v=0.0, omega=0.0, valid=False, **h),
        "arm_target": ArmTarget(
            mode=ArmMode.JOINT,
            joint_mask=0b0011111,
            joint_positions=(0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7),
            ee_position=(0.45, -0.1, 0.3),
            **h,
        ),
        "gripper": Gripper(action=GripperAction.CLOSE, opening=0.25, **h),
        "hand_joints": HandJoints(
            n_channels=7, positions=(0.0, 0.25, 0.5, 0.75, 1.0, -0.3, 0.3), **h
        ),
        "mode_state": ModeState(
            profile=ProfileId.STRETCH,
            mode=TeleopMode.MENU,
            subsystems=0b000101,
            selected=0b000001,
            hover_button=2,
            dwell_progress=0.5,
            **h,
        ),
        "estop": EStop(engaged=True, reason=EStopReason.OPERATOR, **h),
        "heartbeat": Heartbeat(
            state=DaemonState.RUNNING,
            profile=ProfileId.KINOVA_RH8D,
            mode=TeleopMode.ACTIVE,
            fps=31.5,
            latency_ms=27.3,
            track_ms=24.1,
            classify_ms=0.4,
            policy_ms=0.2,
            hands_tracked=2,
            camera_ok=True,
            dropped_frames=12,
            errors=1,
            link=LinkStatus.HOLDER,
            keyed=True,
            model_variant=ModelVariant.LITE,
            robot_heard=True,
            robot_age_s=0.25,
            robot_watchdog=WatchdogState.TRIPPED,
            robot_estop=True,
            lease_holder=GOLDEN_CAN_SESSION,
            holds_lease=True,
            task_success=True,
            robot_rejected=RejectCounters(*range(8, 0, -1)),  # bad_crc=8 .. awaiting_zero=1
            **h,
        ),
        "robot_state": RobotState(
            base_x=1.234,
            base_y=-0.5,
            base_yaw=0.75,
            base_v=0.3,
            base_omega=-0.2,
            n_joints=5,
            joint_positions=(0.1, 0.2, 0.3, 0.4, 0.5, 0.0, 0.0, 0.0),
            gripper_opening=0.8,
            hand_positions=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, -0.6),
            watchdog=WatchdogState.OK,
            estop_engaged=False,
            ik_clamped=True,
            task_success=False,
            rejected=RejectCounters(
                bad_crc=1, stale_counter=2, wrong_type=3, malformed=4, bad_mac=5, not_holder=6
            ),
            nonce=GOLDEN_NONCE,
            lease_holder=GOLDEN_CAN_SESSION,
            awaiting_zero=True,
            keyed=True,
            **h,
        ),
    }


# --- hypothesis strategies (values inside the stated ranges) ------------------


def _real(limits: tuple[float, float]) -> st.SearchStrategy[float]:
    return st.floats(limits[0], limits[1], allow_nan=False, allow_infinity=False)


def _tuple(n: int, limits) -> st.SearchStrategy[tuple]:
    if isinstance(limits[0], tuple):
        return st.tuples(*(_real(lim) for lim in limits))
    return st.tuples(*(_real(limits) for _ in range(n)))


HEADER = {
    "valid": st.booleans(),
    "seq": st.integers(0, v.UINT32_MAX),
    "stamp_us": st.integers(1_600_000_000_000_000, 2_000_000_000_000_000),
}
COUNT = st.integers(0, 2**24 - 1)  # what CAN carries unsaturated (heartbeat counters)

STRATEGIES = {
    BaseVelocity: st.builds(
        BaseVelocity, v=_real(v.LINEAR_SPEED), omega=_real(v.ANGULAR_SPEED), **HEADER
    ),
    ArmTarget: st.builds(
        ArmTarget,
        mode=st.sampled_from(ArmMode),
        joint_mask=st.integers(*v.JOINT_MASK),
        joint_positions=_tuple(7, v.JOINT),
        ee_position=_tuple(3, v.EE_POSITION),
        **HEADER,
    ),
    Gripper: st.builds(
        Gripper, action=st.sampled_from(GripperAction), opening=_real(v.UNIT), **HEADER
    ),
    HandJoints: st.builds(
        HandJoints,
        n_channels=st.integers(1, 7),
        positions=_tuple(7, v.HAND_CHANNEL_RANGES),
        **HEADER,
    ),
    ModeState: st.builds(
        ModeState,
        profile=st.sampled_from(ProfileId),
        mode=st.sampled_from(TeleopMode),
        subsystems=st.integers(*v.SUBSYSTEM_BITS),
        selected=st.integers(*v.SUBSYSTEM_BITS),
        hover_button=st.integers(*v.HOVER_BUTTON),
        dwell_progress=_real(v.UNIT),
        **HEADER,
    ),
    EStop: st.builds(EStop, engaged=st.booleans(), reason=st.sampled_from(EStopReason), **HEADER),
    Heartbeat: st.builds(
        Heartbeat,
        state=st.sampled_from(DaemonState),
        profile=st.sampled_from(ProfileId),
        mode=st.sampled_from(TeleopMode),
        fps=_real(v.FPS),
        latency_ms=_real(v.DURATION_MS),
        track_ms=_real(v.DURATION_MS),
        classify_ms=_real(v.DURATION_MS),
        policy_ms=_real(v.DURATION_MS),
        hands_tracked=st.integers(*v.HANDS_TRACKED),
        camera_ok=st.booleans(),
        dropped_frames=COUNT,
        errors=COUNT,
        link=st.sampled_from(LinkStatus),
        keyed=st.booleans(),
        model_variant=st.sampled_from(ModelVariant),
        robot_heard=st.booleans(),
        robot_age_s=_real(v.ROBOT_AGE_S),
        robot_watchdog=st.sampled_from(WatchdogState),
        robot_estop=st.booleans(),
        lease_holder=st.integers(0, 65535),  # what CAN carries (16-bit sessions)
        holds_lease=st.booleans(),
        task_success=st.booleans(),
        robot_rejected=st.builds(
            RejectCounters, **{name: st.integers(0, 65535) for name in REJECT_FIELDS}
        ),
        **HEADER,
    ),
    RobotState: st.builds(
        RobotState,
        base_x=_real(v.ODOMETRY),
        base_y=_real(v.ODOMETRY),
        base_yaw=_real(v.YAW),
        base_v=_real(v.LINEAR_SPEED),
        base_omega=_real(v.ANGULAR_SPEED),
        n_joints=st.integers(0, MAX_STATE_JOINTS),
        joint_positions=_tuple(MAX_STATE_JOINTS, v.JOINT),
        gripper_opening=_real(v.UNIT),
        hand_positions=_tuple(7, v.HAND_CHANNEL_RANGES),
        watchdog=st.sampled_from(WatchdogState),
        estop_engaged=st.booleans(),
        ik_clamped=st.booleans(),
        task_success=st.booleans(),
        rejected=st.builds(
            RejectCounters,
            bad_crc=st.integers(0, 65535),
            stale_counter=st.integers(0, 65535),
            wrong_type=st.integers(0, 65535),
            malformed=st.integers(0, 65535),
            out_of_range=st.integers(0, 65535),
            bad_mac=st.integers(0, 65535),
            not_holder=st.integers(0, 65535),
            awaiting_zero=st.integers(0, 65535),
        ),
        nonce=st.integers(*v.NONCE),
        lease_holder=st.integers(0, 65535),  # what CAN carries (16-bit sessions)
        awaiting_zero=st.booleans(),
        keyed=st.booleans(),
        **HEADER,
    ),
}


def signed_goldens() -> dict[str, object]:
    """The messages of the signed vectors (key GOLDEN_KEY, nonce GOLDEN_NONCE)."""
    m = golden_messages()
    return {"base_velocity": m["base_velocity"], "robot_state": m["robot_state"]}


def encode_goldens() -> tuple[dict, dict]:
    from gesture_teleop.protocol.authority import Mac
    from gesture_teleop.protocol.can_codec import CanCodec, auth_specs, encode_cycle
    from gesture_teleop.protocol.lcm_codec import LcmCodec
    from gesture_teleop.protocol.messages import RobotState

    lcm_codec, can_codec = LcmCodec(GOLDEN_SESSION), CanCodec()
    lcm_out, can_out = {}, {}
    for name, msg in golden_messages().items():
        lcm_out[name] = lcm_codec.encode(msg).hex()
        can_out[name] = [[f"{fid:#05x}", data.hex()] for fid, data in can_codec.encode(msg)]
    signer, auth = LcmCodec(GOLDEN_SESSION, Mac(GOLDEN_KEY)), auth_specs(can_codec)
    for name, msg in signed_goldens().items():
        lcm_out[f"signed_{name}"] = signer.encode(msg, nonce=GOLDEN_NONCE).hex()
        role = "robot" if isinstance(msg, RobotState) else "daemon"
        frames = encode_cycle(
            can_codec,
            [msg],
            mac=Mac(GOLDEN_KEY),
            session=GOLDEN_CAN_SESSION,
            nonce=GOLDEN_NONCE,
            counter=3,
            auth=auth[role],
        )
        can_out[f"signed_{name}"] = [[f"{fid:#05x}", data.hex()] for fid, data in frames]
    return lcm_out, can_out


if __name__ == "__main__" and "--write" in sys.argv:
    lcm_vectors, can_vectors = encode_goldens()
    GOLDEN_LCM.write_text(json.dumps(lcm_vectors, indent=1) + "\n")
    GOLDEN_CAN.write_text(json.dumps(can_vectors, indent=1) + "\n")
    print(f"wrote {GOLDEN_LCM} and {GOLDEN_CAN}")
