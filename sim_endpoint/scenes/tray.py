"""`tray`: an orange, a can and a meat can on a table, to be put in a tray (seed 001,
SoftHand). Positions are in the arm base frame (see cubes.py for the table).

`tray_orange`: the same table, the task is the orange alone (the demo's one pick and place).
"""

from __future__ import annotations

import pybullet as p
from gesture_teleop.sim_endpoint.pose import Pose
from gesture_teleop.sim_endpoint.scenes.base import CameraSpec, Scene
from gesture_teleop.sim_endpoint.scenes.cubes import (
    ARM_BASE,
    OBJECT_FRICTION,
    TABLE_TOP,
    build_table,
    linear_speed,
    make_box,
    to_world,
)

# pybullet_data/tray/traybox.urdf is 0.6 m square with 0.15 m slanted walls; at half
# scale it is a 0.3 m kitchen tray, walls centred at +-0.125 m.
TRAY_SCALE = 0.5
TRAY_XY = (0.42, 0.33)
TRAY_INNER_HALF = 0.115  # m: an object's centre inside this square is in the tray
TRAY_RIM = 0.08  # m above the table: an object centre below it is not perched on a wall

# Household objects (YCB-like sizes), masses reduced to what the sim hands hold reliably.
ORANGE_RADIUS, ORANGE_MASS, ORANGE_XY = 0.036, 0.12, (0.40, -0.22)
CAN_RADIUS, CAN_HEIGHT, CAN_MASS, CAN_XY = 0.033, 0.12, 0.15, (0.56, -0.05)
MEAT_SIZE, MEAT_MASS, MEAT_XY = (0.05, 0.10, 0.08), 0.15, (0.36, 0.05)


class TrayScene(Scene):
    name = "tray"
    goal: tuple[str, ...] = ("orange", "can", "meat_can")  # objects that must end in the tray

    def __init__(self) -> None:
        self.table: int | None = None
        self.tray: int | None = None
        self.objects: dict[str, int] = {}

    def build(self, client: int) -> None:
        self.table = build_table(client)
        self.tray = p.loadURDF(
            "tray/traybox.urdf",
            to_world((*TRAY_XY, 0.0)),
            useFixedBase=True,
            globalScaling=TRAY_SCALE,
            physicsClientId=client,
        )
        p.changeDynamics(self.tray, -1, lateralFriction=OBJECT_FRICTION, physicsClientId=client)
        col = p.createCollisionShape(p.GEOM_SPHERE, radius=ORANGE_RADIUS, physicsClientId=client)
        vis = p.createVisualShape(
            p.GEOM_SPHERE, radius=ORANGE_RADIUS, rgbaColor=(1.0, 0.55, 0.05, 1),
            physicsClientId=client,
        )  # fmt: skip
        orange = p.createMultiBody(
            ORANGE_MASS, col, vis, to_world((*ORANGE_XY, ORANGE_RADIUS)), physicsClientId=client
        )
        col = p.createCollisionShape(
            p.GEOM_CYLINDER, radius=CAN_RADIUS, height=CAN_HEIGHT, physicsClientId=client
        )
        vis = p.createVisualShape(
            p.GEOM_CYLINDER, radius=CAN_RADIUS, length=CAN_HEIGHT, rgbaColor=(0.8, 0.05, 0.05, 1),
            physicsClientId=client,
        )  # fmt: skip
        can = p.createMultiBody(
            CAN_MASS, col, vis, to_world((*CAN_XY, CAN_HEIGHT / 2)), physicsClientId=client
        )
        meat = make_box(
            client, MEAT_SIZE, MEAT_MASS, (*MEAT_XY, MEAT_SIZE[2] / 2), (0.1, 0.25, 0.7, 1)
        )
        self.objects = {"orange": orange, "can": can, "meat_can": meat}
        for body in (orange, can):
            p.changeDynamics(
                body, -1, lateralFriction=OBJECT_FRICTION, spinningFriction=0.002,
                rollingFriction=0.0005, physicsClientId=client,
            )  # fmt: skip

    def robot_base_pose(self, robot: str) -> Pose:
        return Pose(ARM_BASE)

    def in_tray(self, client: int, body: int) -> bool:
        x, y, z = p.getBasePositionAndOrientation(body, physicsClientId=client)[0]
        tx, ty, _ = to_world((*TRAY_XY, 0.0))
        return (
            abs(x - tx) < TRAY_INNER_HALF
            and abs(y - ty) < TRAY_INNER_HALF
            and z < TABLE_TOP + TRAY_RIM
            and linear_speed(client, body) < 0.05
        )

    def success(self, client: int) -> bool:
        """Every goal object's centre inside the tray, resting, and touching only the tray
        or the other objects (not held by the hand)."""
        if not self.objects:
            return False
        allowed = {self.tray, *self.objects.values()}
        for body in (self.objects[name] for name in self.goal):
            if not self.in_tray(client, body):
                return False
            contacts = p.getContactPoints(bodyA=body, physicsClientId=client)
            if any(c[2] not in allowed for c in contacts):
                return False
        return True

    def camera(self) -> CameraSpec:
        return CameraSpec(target=to_world((0.42, 0.08, 0.15)), distance=1.35, yaw=50.0, pitch=-38.0)


class TrayOrangeScene(TrayScene):
    name = "tray_orange"
    goal = ("orange",)


__all__ = ["ARM_BASE", "TrayOrangeScene", "TrayScene"]
