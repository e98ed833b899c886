"""teleop.dbc: classic frames, E2E signals, cycle times, and ranges equal to validation.py."""

from __future__ import annotations

import cantools
from gesture_teleop.protocol import validation as v
from gesture_teleop.protocol.can_codec import AUTH_FRAME_NAMES, DBC_PATH, FRAME_NAMES
from gesture_teleop.protocol.messages import PROTOCOL_VERSION

DB = cantools.database.load_file(str(DBC_PATH))

# DBC signal -> the semantic range it must declare (saturating counters excluded).
EXPECTED_RANGES = {
    "V": v.LINEAR_SPEED,
    "Omega": v.ANGULAR_SPEED,
    "BaseV": v.LINEAR_SPEED,
    "BaseOmega": v.ANGULAR_SPEED,
    "BaseX": v.ODOMETRY,
    "BaseY": v.ODOMETRY,
    "BaseYaw": v.YAW,
    "EeX": v.EE_POSITION,
    "EeY": v.EE_POSITION,
    "EeZ": v.EE_POSITION,
    "Opening": v.UNIT,
    "GripperOpening": v.UNIT,
    "DwellProgress": v.UNIT,
    "Fps": v.FPS,
    "LatencyMs": v.DURATION_MS,
    "TrackMs": v.DURATION_MS,
    "ClassifyMs": v.DURATION_MS,
    "PolicyMs": v.DURATION_MS,
    "RobotAge": v.ROBOT_AGE_S,
    "JointMask": v.JOINT_MASK,
    "Subsystems": v.SUBSYSTEM_BITS,
    "Selected": v.SUBSYSTEM_BITS,
    "HoverButton": v.HOVER_BUTTON,
    "HandsTracked": v.HANDS_TRACKED,
    "NChannels": (1, 7),
    "NJoints": (0, 8),
    **{f"Joint{i}": v.JOINT for i in range(8)},
    **{k: v.UNIT for k in ("Thumb", "Index", "Middle", "Ring", "Little")},
    **{f"Hand{k}": v.UNIT for k in ("Thumb", "Index", "Middle", "Ring", "Little")},
    **{k: v.JOINT for k in ("WristPitch", "WristYaw", "HandWristPitch", "HandWristYaw")},
}


def test_every_frame_is_classic_with_crc_counter_and_cycle_time() -> None:
    names = {name for names in FRAME_NAMES.values() for name in names}
    assert names | set(AUTH_FRAME_NAMES.values()) == {m.name for m in DB.messages}
    data_ids = set()
    for message in DB.messages:
        assert message.length == 8 and not message.is_extended_frame and not message.is_fd
        crc, counter = message.get_signal_by_name("Crc"), message.get_signal_by_name("Counter")
        assert (crc.start, crc.length, counter.start, counter.length) == (0, 8, 8, 4)
        assert message.cycle_time and message.cycle_time > 0
        data_ids.add(message.dbc.attributes["E2EDataId"].value)
    assert len(data_ids) == len(DB.messages)  # one E2E data id per frame


def test_first_frame_of_each_message_carries_valid_and_stamp() -> None:
    for names in FRAME_NAMES.values():
        first = DB.get_message_by_name(names[0])
        assert {"Valid", "Stamp"} <= {s.name for s in first.signals}


def test_signal_ranges_equal_the_semantic_ranges() -> None:
    seen = set()
    for message in DB.messages:
        for signal in message.signals:
            if signal.name in EXPECTED_RANGES:
                low, high = EXPECTED_RANGES[signal.name]
                assert (signal.minimum, signal.maximum) == (low, high), signal.name
                seen.add(signal.name)
                # the raw integer range leaves room to detect out-of-range values
                bits = signal.length - (1 if signal.is_signed else 0)
                assert high / signal.scale <= 2**bits - 1, signal.name
    assert seen == set(EXPECTED_RANGES)


def test_the_dbc_carries_the_protocol_version() -> None:
    assert DB.version == f"gesture-teleop {PROTOCOL_VERSION}"
