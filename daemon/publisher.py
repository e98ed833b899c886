"""The loop's last stage: stamp a policy's ``Commands``, sign them and put them on the wire.

The publisher (not the policy) owns ``seq`` (one counter per message type, uint32,
wrapping) and ``stamp_us`` (the capture time of the frame the command came from). Every
message echoes the robot's current nonce from the `RobotLink` (0 when none was heard);
the transport signs it (protocol/authority.py). A command set goes out as one cycle
(on CAN: one authenticator frame for all of it). While an e-stop is latched every set
carries ``EStop(engaged=True)`` again, so a robot that missed it (or restarted) stops too.
"""

from __future__ import annotations

import dataclasses
import logging
from collections import defaultdict

from gesture_teleop.daemon.policy.base import Commands
from gesture_teleop.daemon.robotlink import RobotLink
from gesture_teleop.protocol.messages import EStop, Message
from gesture_teleop.protocol.transports.base import Transport

log = logging.getLogger(__name__)


class Publisher:
    def __init__(self, transport: Transport, link: RobotLink | None = None) -> None:
        self.transport = transport
        self.link = link
        self._seq: dict[type, int] = defaultdict(int)
        self._stamp: dict[type, int] = defaultdict(int)
        self.latched: EStop | None = None  # the engage to repeat until a reset
        self.errors = 0
        self.published = 0

    def nonce(self) -> int:
        return self.link.nonce() if self.link is not None else 0

    def stamp(self, msg: Message, stamp_us: int) -> Message:
        """Next seq; the stamp never goes backwards per type (it is the latency reference):
        a frame captured before a stop that was sent while it was being tracked carries
        the stop's stamp."""
        kind = type(msg)
        seq = self._seq[kind]
        self._seq[kind] = (seq + 1) & 0xFFFFFFFF
        stamp_us = max(stamp_us, self._stamp[kind])
        self._stamp[kind] = stamp_us
        return dataclasses.replace(msg, seq=seq, stamp_us=stamp_us)

    def _failed(self, exc: Exception) -> None:
        self.errors += 1
        if self.errors == 1 or self.errors % 100 == 0:
            log.warning("publish failed (%d so far): %s", self.errors, exc)

    def publish(self, msg: Message, stamp_us: int) -> bool:
        try:
            self.transport.publish(self.stamp(msg, stamp_us), nonce=self.nonce())
        except Exception as exc:  # a full socket buffer or a bus-off must not kill the loop
            self._failed(exc)
            return False
        self.published += 1
        return True

    def publish_commands(self, commands: Commands, stamp_us: int) -> None:
        """One cycle: e-stop first (it must never wait behind motion), then the actuators,
        then mode. A latched e-stop is repeated in every cycle until it is reset."""
        estop = commands.estop
        if estop is not None:
            self.latched = estop if estop.engaged and estop.valid else None
        elif self.latched is not None:
            estop = self.latched
        msgs = [
            self.stamp(msg, stamp_us)
            for msg in (
                estop,
                commands.base,
                commands.arm,
                commands.gripper,
                commands.hand,
                commands.mode,
            )
            if msg is not None
        ]
        try:
            self.transport.publish_cycle(msgs, nonce=self.nonce())
        except Exception as exc:
            self._failed(exc)
            return
        self.published += len(msgs)
