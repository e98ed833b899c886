"""Scene registry (common/registry.py): each scene class is imported only when used, so one
scene's import cost or fault never affects another."""

from __future__ import annotations

from gesture_teleop.common.registry import Registry
from gesture_teleop.sim_endpoint.scenes.base import CameraSpec, Scene

SCENES: Registry[Scene] = Registry(
    "scene",
    {
        "floor": "gesture_teleop.sim_endpoint.scenes.floor:FloorScene",
        "cubes": "gesture_teleop.sim_endpoint.scenes.cubes:CubesScene",
        "tray": "gesture_teleop.sim_endpoint.scenes.tray:TrayScene",
        "tray_orange": "gesture_teleop.sim_endpoint.scenes.tray:TrayOrangeScene",
    },
    base=Scene,
)

# The seeds' task for each robot.
DEFAULT_SCENE: dict[str, str] = {
    "husky_vx300": "floor",
    "stretch": "floor",
    "kinova_rh8d": "cubes",
    "kinova_softhand": "tray",
}


def make_scene(name: str) -> Scene:
    return SCENES.load(name)()


__all__ = ["DEFAULT_SCENE", "SCENES", "CameraSpec", "Scene", "make_scene"]
