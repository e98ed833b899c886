"""The PyBullet world: one client, a scene, a robot, a deterministic fixed step."""

from __future__ import annotations

import pybullet as p
from gesture_teleop.sim_endpoint.config import PHYSICS_HZ
from gesture_teleop.sim_endpoint.robots.base import RobotController
from gesture_teleop.sim_endpoint.scenes.base import Scene


class World:
    """Owns the physics client. `step()` advances exactly one fixed tick."""

    def __init__(
        self,
        robot: RobotController,
        scene: Scene,
        *,
        gui: bool = False,
        physics_hz: int = PHYSICS_HZ,
    ) -> None:
        self.robot = robot
        self.scene = scene
        self.dt = 1.0 / physics_hz
        self.tick = 0
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise RuntimeError("could not connect to PyBullet" + (" GUI" if gui else ""))
        try:
            if gui:
                p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=self.client)
            p.resetSimulation(physicsClientId=self.client)
            p.setPhysicsEngineParameter(
                fixedTimeStep=self.dt,
                numSubSteps=0,
                deterministicOverlappingPairs=1,
                physicsClientId=self.client,
            )
            p.setGravity(0, 0, -9.81, physicsClientId=self.client)
            scene.build(self.client)
            robot.base_pose = scene.robot_base_pose(robot.name)
            robot.load(self.client)
        except Exception:
            self.close()
            raise

    @property
    def sim_time(self) -> float:
        return self.tick * self.dt

    def step(self) -> None:
        self.robot.pre_step(self.dt)
        p.stepSimulation(physicsClientId=self.client)
        self.tick += 1

    def task_success(self) -> bool:
        return bool(self.scene.success(self.client))

    def close(self) -> None:
        self.robot.close()
        if self.client >= 0 and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = -1
