"""Scene registry. Entries are "module:Class" strings, imported only when used,
so one scene's import cost or fault never affects another."""

from __future__ import annotations

import importlib

from gesture_teleop.sim_endpoint.scenes.base import CameraSpec, Scene

SCENES: dict[str, str] = {
    "floor": "gesture_teleop.sim_endpoint.scenes.floor:FloorScene",
    "cubes": "gesture_teleop.sim_endpoint.scenes.cubes:CubesScene",
    "tray": "gesture_teleop.sim_endpoint.scenes.tray:TrayScene",
    "tray_orange": "gesture_teleop.sim_endpoint.scenes.tray:TrayOrangeScene",
}

# The seeds' task for each robot.
DEFAULT_SCENE: dict[str, str] = {
    "husky_vx300": "floor",
    "stretch": "floor",
    "kinova_rh8d": "cubes",
    "kinova_softhand": "tray",
}


def resolve(spec: str) -> type:
    module_name, _, attr = spec.partition(":")
    return getattr(importlib.import_module(module_name), attr)


def make_scene(name: str) -> Scene:
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; known: {', '.join(sorted(SCENES))}")
    return resolve(SCENES[name])()


__all__ = ["DEFAULT_SCENE", "SCENES", "CameraSpec", "Scene", "make_scene", "resolve"]
