"""`cubes`: three coloured cubes on a table, to be stacked three high (seed 001, RH8D).

The Kinova arm stands on the table top (world z = TABLE_TOP); scene positions below
are given in the arm base frame, which is the frame of the daemon's Cartesian targets.
Also holds the table shared with the `tray` scene.
"""

from __future__ import annotations

import itertools

import pybullet as p
import pybullet_data
from gesture_teleop.sim_endpoint.pose import Pose
from gesture_teleop.sim_endpoint.scenes.base import CameraSpec, Scene

TABLE_TOP = 0.70  # m, world z of the table surface (a typical lab bench)
TABLE_SIZE = (1.10, 1.30, 0.04)  # m
TABLE_CENTER_X = 0.35  # the arm base sits near the table's back edge
ARM_BASE = (0.0, 0.0, TABLE_TOP)

CUBE_SIZE = 0.05  # m (5 cm wooden toy blocks)
CUBE_MASS = 0.08  # kg (5 cm cube of beech wood, ~650 kg/m^3)
OBJECT_FRICTION = 1.0
# Arm base frame (x, y) of each cube's centre.
CUBES: dict[str, tuple[tuple[float, float], tuple[float, float, float, float]]] = {
    "red": ((0.40, -0.15), (0.85, 0.15, 0.15, 1.0)),
    "green": ((0.40, 0.15), (0.15, 0.7, 0.2, 1.0)),
    "blue": ((0.55, 0.0), (0.15, 0.3, 0.85, 1.0)),
}
STACK_XY_TOLERANCE = 0.6 * CUBE_SIZE  # centre offset still counted as "on top"
STACK_Z_TOLERANCE = 0.012
REST_SPEED = 0.05  # m/s: a cube moving faster than this is not resting


def to_world(xyz: tuple[float, float, float]) -> tuple[float, float, float]:
    return (xyz[0] + ARM_BASE[0], xyz[1] + ARM_BASE[1], xyz[2] + ARM_BASE[2])


def build_table(client: int) -> int:
    """Ground plane + a static table; returns the table's body id."""
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
    p.loadURDF("plane.urdf", physicsClientId=client)
    half = [s / 2 for s in TABLE_SIZE]
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = p.createVisualShape(
        p.GEOM_BOX, halfExtents=half, rgbaColor=(0.55, 0.42, 0.3, 1), physicsClientId=client
    )
    table = p.createMultiBody(
        0.0, col, vis, (TABLE_CENTER_X, 0.0, TABLE_TOP - half[2]), physicsClientId=client
    )
    p.changeDynamics(table, -1, lateralFriction=OBJECT_FRICTION, physicsClientId=client)
    return table


def make_box(client: int, size, mass: float, xyz, rgba, friction: float = OBJECT_FRICTION) -> int:
    half = [s / 2 for s in size]
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=client)
    body = p.createMultiBody(mass, col, vis, to_world(xyz), physicsClientId=client)
    p.changeDynamics(
        body, -1, lateralFriction=friction, spinningFriction=0.002, physicsClientId=client
    )
    return body


def touches_other_than(client: int, body: int, allowed: set[int | None]) -> bool:
    return any(c[2] not in allowed for c in p.getContactPoints(bodyA=body, physicsClientId=client))


def linear_speed(client: int, body: int) -> float:
    v = p.getBaseVelocity(body, physicsClientId=client)[0]
    return (v[0] ** 2 + v[1] ** 2 + v[2] ** 2) ** 0.5


class CubesScene(Scene):
    name = "cubes"

    def __init__(self) -> None:
        self.table: int | None = None
        self.cubes: dict[str, int] = {}

    def build(self, client: int) -> None:
        self.table = build_table(client)
        for name, ((x, y), rgba) in CUBES.items():
            size = (CUBE_SIZE,) * 3
            self.cubes[name] = make_box(client, size, CUBE_MASS, (x, y, CUBE_SIZE / 2), rgba)

    def robot_base_pose(self, robot: str) -> Pose:
        return Pose(ARM_BASE)

    def success(self, client: int) -> bool:
        """Three cubes in one column, each resting on the one below, the bottom one on the
        table, none held by anything else (the hand must have let go)."""
        if len(self.cubes) != 3:
            return False
        ids = list(self.cubes.values())
        pos = {b: p.getBasePositionAndOrientation(b, physicsClientId=client)[0] for b in ids}
        order = sorted(ids, key=lambda b: pos[b][2])
        for level, body in enumerate(order):
            expected_z = TABLE_TOP + CUBE_SIZE * (level + 0.5)
            if abs(pos[body][2] - expected_z) > STACK_Z_TOLERANCE:
                return False
            if linear_speed(client, body) > REST_SPEED:
                return False
            neighbours = {b for b in order if abs(order.index(b) - level) == 1}
            allowed = neighbours | ({self.table} if level == 0 else set())
            if touches_other_than(client, body, allowed):
                return False
        for lower, upper in itertools.pairwise(order):
            dx = pos[upper][0] - pos[lower][0]
            dy = pos[upper][1] - pos[lower][1]
            if (dx * dx + dy * dy) ** 0.5 > STACK_XY_TOLERANCE:
                return False
            if not p.getContactPoints(bodyA=lower, bodyB=upper, physicsClientId=client):
                return False
        return True

    def camera(self) -> CameraSpec:
        return CameraSpec(target=to_world((0.40, 0.0, 0.15)), distance=1.35, yaw=60.0, pitch=-32.0)
