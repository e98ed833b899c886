"""What anyone on the bus can read without the key: the robot's current nonce.

The nonce travels in the clear in RobotState (that is its job: every sender must echo it).
An attacker without the key reads it from the raw traffic, skipping the MAC check the
protocol's receivers make. `NonceSniffer` does exactly that, for tests that play such an
attacker (tests.support.script_sender --sniff-nonce).
"""

from __future__ import annotations

import select

from gesture_teleop.protocol.channels import channel_name
from gesture_teleop.protocol.messages import RobotState


class NonceSniffer:
    def __init__(
        self,
        transport: str,
        *,
        lcm_url: str | None,
        can_channel: str,
        prefix: str,
        zenoh_options: dict | None = None,
    ):
        self.nonce = 0
        self.heard = 0
        self._fd: int | None = None
        if transport == "lcm":
            import lcm
            from gesture_teleop.protocol.lcm_codec import LcmCodec
            from gesture_teleop.protocol.transports.lcm_transport import default_lcm_url

            self._lc = lcm.LCM(lcm_url or default_lcm_url())

            def on_state(channel: str, data: bytes) -> None:
                self.nonce = LcmCodec.unpack(data, RobotState).msg.nonce
                self.heard += 1

            self._lc.subscribe(channel_name(RobotState, prefix), on_state)
            self._fd = self._lc.fileno()
            self._read = self._lc.handle
        elif transport == "can":
            import can
            from gesture_teleop.protocol.can_codec import CanCodec
            from gesture_teleop.protocol.transports.can_transport import (
                UDP_MULTICAST_DEFAULT_GROUP,
            )

            codec = CanCodec()
            spec = codec.by_id[codec.frame_ids(RobotState)[10]]  # ROBOT_STATE_10: the nonce
            channel = UDP_MULTICAST_DEFAULT_GROUP if can_channel == "can0" else can_channel
            self._bus = can.Bus(interface="udp_multicast", channel=channel, fd=False)

            def read() -> None:
                frame = self._bus.recv(0.0)
                if frame is not None and frame.arbitration_id == spec.frame_id:
                    self.nonce = int(spec.decode(bytes(frame.data))["Nonce"])
                    self.heard += 1

            self._fd = self._bus.fileno()
            self._read = read
        elif transport == "zenoh":  # anyone the router lets in reads gt/<robot>/robot_state
            import zenoh
            from gesture_teleop.protocol.lcm_codec import LcmCodec
            from gesture_teleop.protocol.transports.zenoh_transport import (
                MESSAGE_KEYS,
                ZenohOptions,
                robot_key,
            )

            options = ZenohOptions(**(zenoh_options or {}))
            self._session = zenoh.open(options.build())

            def on_sample(sample: zenoh.Sample) -> None:
                self.nonce = LcmCodec.unpack(sample.payload.to_bytes(), RobotState).msg.nonce
                self.heard += 1

            self._subscriber = self._session.declare_subscriber(
                robot_key(options.robot_name, MESSAGE_KEYS[RobotState]),
                zenoh.handlers.Callback(on_sample, indirect=False),
            )
        else:
            raise ValueError(f"cannot sniff {transport}")

    def close(self) -> None:
        """Close the zenoh session (an open one keeps the process from exiting)."""
        session = getattr(self, "_session", None)
        if session is not None:
            self._subscriber.undeclare()
            session.close()
            self._session = None

    def poll(self) -> None:
        if self._fd is None:  # zenoh: its callback keeps the nonce current
            return
        while select.select([self._fd], [], [], 0.0)[0]:
            self._read()
