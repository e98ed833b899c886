"""Cartesian targets -> joint targets for the Gen3, with PyBullet's null-space IK.

The solver runs on a private DIRECT PyBullet client holding a copy of the robot
(a "ghost"), so solving never disturbs the simulated world and every solve is
checked by forward kinematics before it is used.

The tool point (grasp centre of the hand) is the controlled point; the flange is
kept pointing straight down (the seeds never command orientation). The 7th DOF is
resolved in the null space toward the home posture.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as p

# Flange z axis = world -z, flange x = world +x: a rotation of pi about x.
DOWN = (1.0, 0.0, 0.0, 0.0)
DOWN_MATRIX = np.array(p.getMatrixFromQuaternion(DOWN)).reshape(3, 3)
CONTINUOUS_RANGE = 2.0 * math.pi  # the null-space solver needs finite bounds


@dataclass(frozen=True, slots=True)
class IKResult:
    joints: tuple[float, ...]  # the 7 arm joints
    reached: tuple[float, float, float]  # tool point at `joints` (arm base frame)
    error: float  # m, |reached - target|


class GhostIK:
    def __init__(
        self,
        urdf_path: str,
        arm_joints: tuple[str, ...],
        flange_link: str,
        tool_link: str,
        limits: tuple[tuple[float | None, float | None], ...],
    ) -> None:
        self.client = p.connect(p.DIRECT)
        self.body = p.loadURDF(urdf_path, useFixedBase=True, physicsClientId=self.client)
        index = {}
        lower, upper, ranges = [], [], []
        for j in range(p.getNumJoints(self.body, physicsClientId=self.client)):
            info = p.getJointInfo(self.body, j, physicsClientId=self.client)
            index[info[1].decode()] = j
            index["link:" + info[12].decode()] = j
            if info[2] != p.JOINT_FIXED:
                lo, hi = float(info[8]), float(info[9])
                if hi < lo:  # continuous
                    lo, hi = -CONTINUOUS_RANGE, CONTINUOUS_RANGE
                lower.append(lo)
                upper.append(hi)
                ranges.append(hi - lo)
        self.arm = tuple(index[name] for name in arm_joints)
        self.movable = tuple(
            j
            for j in range(p.getNumJoints(self.body, physicsClientId=self.client))
            if p.getJointInfo(self.body, j, physicsClientId=self.client)[2] != p.JOINT_FIXED
        )
        self.index = index
        self.flange = index["link:" + flange_link]
        self.tool = index["link:" + tool_link]
        self.lower, self.upper, self.ranges = lower, upper, ranges
        self.arm_limits = limits
        self._hand_q: dict[str, float] | None = None
        self.arm_columns = [self.movable.index(j) for j in self.arm]

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)

    def _set(self, joints: dict[int, float]) -> None:
        p.resetJointStatesMultiDof(
            self.body,
            list(joints),
            [[float(q)] for q in joints.values()],
            physicsClientId=self.client,
        )

    def _set_hand(self, hand_q: dict[str, float]) -> None:
        if hand_q != self._hand_q:
            self._set({self.index[name]: q for name, q in hand_q.items()})
            self._hand_q = dict(hand_q)

    def _link(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        state = p.getLinkState(
            self.body, link, computeForwardKinematics=True, physicsClientId=self.client
        )
        rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]), rot

    def tool_position(self, arm_q, hand_q: dict[str, float]) -> np.ndarray:
        self._set(dict(zip(self.arm, arm_q, strict=True)))
        self._set_hand(hand_q)
        return self._link(self.tool)[0]

    def solve(
        self,
        target: tuple[float, float, float],
        seed: tuple[float, ...],
        rest: tuple[float, ...],
        hand_q: dict[str, float],
        iterations: int = 4,
        inner_iterations: int = 15,
        tolerance: float = 3e-4,
    ) -> IKResult:
        """Joints that put the tool point at `target` (arm base frame), flange down."""
        self._set(dict(zip(self.arm, seed, strict=True)))
        flange_target = self._flange_target(target, hand_q)
        tool_pos = self._link(self.tool)[0]
        down = DOWN_MATRIX
        states = p.getJointStates(self.body, self.movable, physicsClientId=self.client)
        rest_all = [st[0] for st in states]
        arm_slot = [self.movable.index(j) for j in self.arm]
        for slot, q in zip(arm_slot, rest, strict=True):
            rest_all[slot] = q
        best = IKResult(tuple(seed), tuple(tool_pos), float(np.linalg.norm(tool_pos - target)))
        for _ in range(iterations):
            solution = p.calculateInverseKinematics(
                self.body,
                self.flange,
                flange_target.tolist(),
                DOWN,
                lowerLimits=self.lower,
                upperLimits=self.upper,
                jointRanges=self.ranges,
                restPoses=rest_all,
                maxNumIterations=inner_iterations,
                residualThreshold=1e-6,
                physicsClientId=self.client,
            )
            arm_q = tuple(self._clip(i, solution[s]) for i, s in enumerate(arm_slot))
            arm_q = self._refine(arm_q, flange_target, down)
            reached = self._link(self.tool)[0]
            error = float(np.linalg.norm(reached - np.asarray(target)))
            if error < best.error:
                best = IKResult(arm_q, as_xyz(reached), error)
            if error < tolerance:
                break
        return best

    def _flange_target(self, target, hand_q: dict[str, float]) -> np.ndarray:
        self._set_hand(hand_q)
        flange_pos, flange_rot = self._link(self.flange)
        tool_pos, _ = self._link(self.tool)
        offset = flange_rot.T @ (tool_pos - flange_pos)
        return np.asarray(target) - DOWN_MATRIX @ offset

    def track(
        self, target, seed: tuple[float, ...], rest: tuple[float, ...], hand_q: dict[str, float]
    ) -> IKResult:
        """Cheap update for a target close to `seed` (Cartesian tracking): damped
        least-squares steps with a null-space pull toward `rest`."""
        self._set(dict(zip(self.arm, seed, strict=True)))
        flange_target = self._flange_target(target, hand_q)
        q = self._refine(seed, flange_target, DOWN_MATRIX, steps=2, rest=rest)
        reached = self._link(self.tool)[0]
        return IKResult(q, as_xyz(reached), float(np.linalg.norm(reached - target)))

    def _refine(self, arm_q, flange_target, down, steps: int = 3, rest=None, null_gain=0.1):
        """Damped least-squares steps on the flange pose (position and the down
        orientation), optionally pulling the redundant DOF toward `rest` in the null space.
        PyBullet's null-space solver stops a few mm short; this closes the gap."""
        q = np.array(arm_q, dtype=float)
        for _ in range(steps):
            self._set(dict(zip(self.arm, q, strict=True)))
            pos, rot = self._link(self.flange)
            err_pos = flange_target - pos
            # Orientation error as a rotation vector (small-angle form).
            r_err = down @ rot.T
            err_rot = 0.5 * np.array(
                [r_err[2, 1] - r_err[1, 2], r_err[0, 2] - r_err[2, 0], r_err[1, 0] - r_err[0, 1]]
            )
            err = np.concatenate([err_pos, err_rot])
            if rest is None and np.linalg.norm(err_pos) < 1e-5 and np.linalg.norm(err_rot) < 1e-4:
                break
            states = p.getJointStates(self.body, self.movable, physicsClientId=self.client)
            all_q = [st[0] for st in states]
            zeros = [0.0] * len(all_q)
            lin, ang = p.calculateJacobian(
                self.body, self.flange, (0.0, 0.0, 0.0), all_q, zeros, zeros,
                physicsClientId=self.client,
            )  # fmt: skip
            cols = self.arm_columns
            jac = np.vstack([np.array(lin)[:, cols], np.array(ang)[:, cols]])
            damping = 1e-4
            pinv = jac.T @ np.linalg.inv(jac @ jac.T + damping * np.eye(6))
            dq = pinv @ err
            if rest is not None:
                dq += (np.eye(7) - pinv @ jac) @ (null_gain * (np.asarray(rest) - q))
            q = np.array([self._clip(i, v) for i, v in enumerate(q + dq)])
        self._set(dict(zip(self.arm, q, strict=True)))
        return tuple(float(v) for v in q)

    def _clip(self, i: int, q: float) -> float:
        lo, hi = self.arm_limits[i]
        if lo is None or hi is None:
            return float(q)
        return float(min(max(q, lo), hi))


def as_xyz(point: Sequence[float] | np.ndarray) -> tuple[float, float, float]:
    """A 3-vector as a tuple of three floats."""
    x, y, z = (float(v) for v in point)
    return x, y, z
