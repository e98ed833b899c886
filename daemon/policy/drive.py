"""Planar base driving from a 2D hand displacement, shared by the mobile-base profiles.

(right, up) in the operator's frame (right = the operator's own right, see
daemon/perception/operator_frame.py) -> v = sign_v * gain_v * up, omega = -sign_omega *
gain_omega * right, each through a deadzone, then acceleration- and speed-limited against
the previous command (speeding up is limited; slowing down is immediate, see
limits.accel_limit). With the default signs (+1) a hand moved up drives forward and a hand
moved to the operator's right turns the robot right (clockwise, omega < 0, REP-103).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from gesture_teleop.daemon.policy.config import check, check_positive, check_range
from gesture_teleop.daemon.policy.limits import accel_limit, clamp, deadzone
from gesture_teleop.protocol.messages import BaseVelocity


@dataclass
class BaseDriveConfig:
    gain_v: float  # m/s per normalized unit of displacement up the image
    gain_omega: float  # rad/s per normalized unit to the right (right -> omega < 0)
    deadzone: float
    v_max: float
    omega_max: float
    accel_v: float
    accel_omega: float
    sign_v: int = 1  # -1: a hand moved up drives backwards
    sign_omega: int = 1  # -1: a hand moved to the operator's right turns left

    max_deadzone: ClassVar[float] = 0.5

    def __post_init__(self) -> None:
        for key in ("gain_v", "gain_omega", "v_max", "omega_max", "accel_v", "accel_omega"):
            check_positive(getattr(self, key), key)
        check_range(self.deadzone, "deadzone", 0.0, self.max_deadzone)
        for key in ("sign_v", "sign_omega"):
            check(getattr(self, key) in (1, -1), key, f"must be 1 or -1, got {getattr(self, key)}")

    def command(self, right: float, up: float, previous: BaseVelocity, dt: float) -> BaseVelocity:
        v = self.sign_v * self.gain_v * deadzone(up, self.deadzone) + 0.0
        omega = -self.sign_omega * self.gain_omega * deadzone(right, self.deadzone) + 0.0
        v = clamp(accel_limit(previous.v, v, self.accel_v, dt), -self.v_max, self.v_max)
        omega = clamp(
            accel_limit(previous.omega, omega, self.accel_omega, dt),
            -self.omega_max,
            self.omega_max,
        )
        return BaseVelocity(v, omega, valid=True)
