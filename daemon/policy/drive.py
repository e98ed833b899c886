"""Planar base driving from a 2D hand displacement, shared by the mobile-base profiles.

(right, up) in the operator's frame (right = the operator's own right, see
daemon/perception/operator_frame.py) -> v = sign_v * gain_v * up, omega = -sign_omega *
gain_omega * right, each through a deadzone, then acceleration- and speed-limited against
the previous command (speeding up is limited; slowing down is immediate, see
limits.accel_limit). With the default signs (+1) a hand moved up drives forward and a hand
moved to the operator's right turns the robot right (clockwise, omega < 0, REP-103).

``v_max`` and ``omega_max`` are bounded at validation by the robot's own limits
(``robot_v_max``/``robot_omega_max``, set per profile from the robot's published figures)
and by what the wire can carry (protocol/validation.py): a limit the robot or the
BaseVelocity message cannot take is refused when the config is read, not dropped at
publish time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from gesture_teleop.common.config import check, check_positive, check_range
from gesture_teleop.daemon.policy.limits import accel_limit, clamp, deadzone
from gesture_teleop.protocol.messages import BaseVelocity
from gesture_teleop.protocol.validation import ANGULAR_SPEED, LINEAR_SPEED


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
    robot_v_max: ClassVar[float] = LINEAR_SPEED[1]  # m/s, the robot's limit (per profile)
    robot_omega_max: ClassVar[float] = ANGULAR_SPEED[1]  # rad/s

    def __post_init__(self) -> None:
        for key in ("gain_v", "gain_omega", "v_max", "omega_max", "accel_v", "accel_omega"):
            check_positive(getattr(self, key), key)
        check_range(self.deadzone, "deadzone", 0.0, self.max_deadzone)
        for key, robot, wire in (
            ("v_max", self.robot_v_max, LINEAR_SPEED[1]),
            ("omega_max", self.robot_omega_max, ANGULAR_SPEED[1]),
        ):
            limit = min(robot, wire)
            why = "the robot's limit" if robot <= wire else "the wire's BaseVelocity range"
            value = getattr(self, key)
            check(value <= limit, key, f"must be <= {limit:g} ({why}), got {value:g}")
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
