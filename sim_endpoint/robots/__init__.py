"""Robot registry (common/registry.py): each entry is a config dataclass, imported only
when that robot is made.

Each config is a validated dataclass whose ``.build()`` returns a
`RobotController` (robots/base.py); default-constructed configs are the
published robot.
"""

from __future__ import annotations

from gesture_teleop.common.registry import Registry
from gesture_teleop.sim_endpoint.robots.base import RobotConfig, RobotController, RobotReadout

ROBOTS: Registry[RobotConfig] = Registry(
    "robot",
    {
        "husky_vx300": "gesture_teleop.sim_endpoint.robots.husky_vx300.config:HuskyVX300Config",
        "stretch": "gesture_teleop.sim_endpoint.robots.stretch.config:StretchConfig",
        "kinova_rh8d": "gesture_teleop.sim_endpoint.robots.kinova_gen3.config:KinovaRH8DConfig",
        "kinova_softhand": (
            "gesture_teleop.sim_endpoint.robots.kinova_gen3.config:KinovaSoftHandConfig"
        ),
    },
)


def robot_config(name: str) -> RobotConfig:
    """The default config dataclass instance of robot `name`."""
    return ROBOTS.load(name)()


def make_robot(name: str) -> RobotController:
    return robot_config(name).build()


__all__ = ["ROBOTS", "RobotConfig", "RobotController", "RobotReadout", "make_robot", "robot_config"]
