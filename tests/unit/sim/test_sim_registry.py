from __future__ import annotations

import pytest
from gesture_teleop.protocol.messages import ARM_JOINT_ORDER
from gesture_teleop.sim_endpoint.config import EndpointConfig
from gesture_teleop.sim_endpoint.robots import ROBOTS, robot_config
from gesture_teleop.sim_endpoint.robots.husky_vx300.config import HuskyVX300Config
from gesture_teleop.sim_endpoint.scenes import DEFAULT_SCENE, SCENES, make_scene
from gesture_teleop.sim_endpoint.scenes.base import CameraSpec, Scene


def test_registries_name_every_robot_and_scene():
    assert set(ROBOTS) == {"husky_vx300", "stretch", "kinova_rh8d", "kinova_softhand"}
    assert set(SCENES) == {"floor", "cubes", "tray", "tray_orange"}
    assert set(DEFAULT_SCENE) == set(ROBOTS)
    assert set(DEFAULT_SCENE.values()) <= set(SCENES)


@pytest.mark.parametrize("name", ["husky_vx300", "stretch"])
def test_configs_resolve_and_follow_the_joint_order(name):
    spec = robot_config(name).spec()
    assert tuple(j.name for j in spec.arm) == ARM_JOINT_ORDER[name]


def test_floor_scene_is_a_scene_with_a_camera():
    scene = make_scene("floor")
    assert isinstance(scene, Scene)
    assert isinstance(scene.camera(), CameraSpec)


def test_unknown_names_and_bad_settings_are_refused():
    with pytest.raises(ValueError, match="unknown robot"):
        robot_config("r2d2")
    with pytest.raises(ValueError, match="unknown scene"):
        make_scene("moon")
    with pytest.raises(ValueError, match="unknown scene"):
        EndpointConfig(robot="stretch", scene="moon")
    with pytest.raises(ValueError, match="watchdog"):
        EndpointConfig(robot="stretch", watchdog_ms=0)
    with pytest.raises(ValueError, match="state_rate_hz"):
        EndpointConfig(robot="stretch", state_rate_hz=1000)
    with pytest.raises(ValueError, match="limits"):
        HuskyVX300Config(max_accel=-1.0)
    with pytest.raises(ValueError):
        CameraSpec(target=(0, 0, 0), distance=0, yaw=0, pitch=0)


def test_defaults():
    cfg = EndpointConfig(robot="husky_vx300")
    assert cfg.scene_name == "floor" and cfg.realtime and not cfg.gui
    assert (cfg.physics_hz, cfg.state_rate_hz, cfg.watchdog_ms) == (240, 50.0, 250.0)
