"""The pictures are rendered away from the physics loop, in the recorder's worker process.

TinyRenderer takes 10-35 ms of CPU for one small frame (docs/BENCHMARKS.md), and PyBullet
holds the GIL while it renders, so rendering in the endpoint's process would stall physics.
Instead the endpoint reads every moving body's pose and joint angles (`PoseReader`, ~0.05 ms) and
the worker sets them on its own copy of the world, built from the same robot and scene
classes in the same order (same body ids), then renders that: the same picture, since a
picture depends on the link poses alone.
"""

from __future__ import annotations

import numpy as np
import pybullet as p
from gesture_teleop.sim_endpoint.recorder.layout import Camera
from gesture_teleop.sim_endpoint.snapshot import render

# body id -> (base position, base orientation, joint positions)
Poses = list[tuple[int, tuple[float, ...], tuple[float, ...], tuple[float, ...]]]


class PoseReader:
    """Reads the pose of every body that can move. Bodies with a fixed, massless base and no
    joints (the ground, tables, markers) never move, and the mirror has them in place."""

    def __init__(self, client: int) -> None:
        self.client = client
        self.bodies: list[tuple[int, tuple[int, ...]]] = []
        for i in range(p.getNumBodies(physicsClientId=client)):
            body = p.getBodyUniqueId(i, physicsClientId=client)
            n = p.getNumJoints(body, physicsClientId=client)
            static = n == 0 and p.getDynamicsInfo(body, -1, physicsClientId=client)[0] == 0
            if not static:
                self.bodies.append((body, tuple(range(n))))

    def read(self) -> Poses:
        client = self.client
        out: Poses = []
        for body, joints in self.bodies:
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
            angles = (
                tuple(s[0] for s in p.getJointStates(body, joints, physicsClientId=client))
                if joints
                else ()
            )
            out.append((body, pos, orn, angles))
        return out


class MirrorWorld:
    """A world of the same robot and scene, posed from `Poses`, for rendering only."""

    def __init__(self, robot_name: str, scene_name: str) -> None:
        from gesture_teleop.sim_endpoint.robots import make_robot
        from gesture_teleop.sim_endpoint.scenes import make_scene
        from gesture_teleop.sim_endpoint.world import World

        self.robot = make_robot(robot_name)
        self.world = World(self.robot, make_scene(scene_name))
        self.client = self.world.client
        self._links: dict[str, tuple[int, int]] = {}

    def apply(self, poses: Poses) -> None:
        client = self.client
        for body, pos, orn, joints in poses:
            p.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=client)
            for j, q in enumerate(joints):
                p.resetJointState(body, j, q, physicsClientId=client)

    def _link(self, name: str) -> tuple[int, int]:
        if name not in self._links:
            for i in range(p.getNumBodies(physicsClientId=self.client)):
                body = p.getBodyUniqueId(i, physicsClientId=self.client)
                for j in range(p.getNumJoints(body, physicsClientId=self.client)):
                    info = p.getJointInfo(body, j, physicsClientId=self.client)
                    if info[12].decode() == name:
                        self._links[name] = (body, j)
            if name not in self._links:
                raise KeyError(f"no link {name!r} in the mirrored world")
        return self._links[name]

    def render(self, camera: Camera) -> np.ndarray:
        if camera.fixed is not None:
            return render(self.client, camera.fixed)
        wrist = camera.wrist
        assert wrist is not None
        body, link = self._link(wrist.link)
        state = p.getLinkState(
            body, link, computeForwardKinematics=True, physicsClientId=self.client
        )
        pos, orn = state[4], state[5]
        rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        eye = np.array(pos) + rot @ np.array(wrist.offset)
        forward = rot @ np.array([0.0, 0.0, 1.0])
        up = rot @ np.array(wrist.up)
        view = p.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), up.tolist())
        proj = p.computeProjectionMatrixFOV(
            wrist.fov_deg, camera.width / camera.height, wrist.near, wrist.far
        )
        _, _, rgba, _, _ = p.getCameraImage(
            camera.width,
            camera.height,
            viewMatrix=view,
            projectionMatrix=proj,
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.client,
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(camera.height, camera.width, 4)
        return np.ascontiguousarray(rgba[:, :, :3])

    def close(self) -> None:
        self.world.close()
