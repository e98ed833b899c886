"""Inverse kinematics on a private kinematic copy of the robot.

The solver loads the robot with a fixed base at the origin into its own
PyBullet DIRECT client, so targets are in the robot base frame, the
simulation is never disturbed, and every solution is checked by forward
kinematics: an out-of-reach target gives the closest reachable pose plus a
"clamped" flag.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import pybullet as p


@dataclass(frozen=True, slots=True)
class IKResult:
    joint_positions: tuple[float, ...]  # the arm joints, in the solver's arm order
    error_m: float  # distance from the target to the reached end-effector position
    clamped: bool


class ShadowIK:
    def __init__(
        self,
        urdf_path: str,
        ee_link: str,
        arm_joints: Sequence[str],
        *,
        tolerance_m: float = 0.01,
        rest_pose: dict[str, float] | None = None,
        base_position: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        """`urdf_path` may be the whole robot or just its arm; `base_position` places that
        URDF's root in the robot base frame (e.g. the arm's mount point)."""
        self.client = p.connect(p.DIRECT)
        self.body = p.loadURDF(
            urdf_path, base_position, useFixedBase=True, physicsClientId=self.client
        )
        self.tolerance_m = tolerance_m
        names: dict[str, int] = {}
        links: dict[str, int] = {}
        self.dof_joints: list[int] = []  # non-fixed joints, in PyBullet's IK order
        self.lower: list[float] = []
        self.upper: list[float] = []
        for j in range(p.getNumJoints(self.body, physicsClientId=self.client)):
            info = p.getJointInfo(self.body, j, physicsClientId=self.client)
            names[info[1].decode()] = j
            links[info[12].decode()] = j
            if info[2] != p.JOINT_FIXED:
                self.dof_joints.append(j)
                lo, hi = info[8], info[9]
                if hi < lo:  # continuous joint
                    lo, hi = -10.0, 10.0
                self.lower.append(lo)
                self.upper.append(hi)
        self.ee_link = links[ee_link]
        self.arm_joints = [names[n] for n in arm_joints]
        self.joint_index = names
        rest_pose = rest_pose or {}
        self.rest = [
            rest_pose.get(self._name(j), 0.5 * (lo + hi) if hi - lo < 19 else 0.0)
            for j, lo, hi in zip(self.dof_joints, self.lower, self.upper, strict=True)
        ]
        self.ranges = [hi - lo for lo, hi in zip(self.lower, self.upper, strict=True)]

    def _name(self, j: int) -> str:
        return p.getJointInfo(self.body, j, physicsClientId=self.client)[1].decode()

    def _set(self, q: dict[int, float]) -> None:
        for j, v in q.items():
            p.resetJointState(self.body, j, v, physicsClientId=self.client)

    def ee_position(self) -> tuple[float, float, float]:
        state = p.getLinkState(
            self.body, self.ee_link, computeForwardKinematics=True, physicsClientId=self.client
        )
        return tuple(state[4])

    def forward(self, arm_q: Sequence[float]) -> tuple[float, float, float]:
        self._set(dict(zip(self.arm_joints, arm_q, strict=True)))
        return self.ee_position()

    def _attempt(
        self,
        target: Sequence[float],
        start: dict[int, float],
        orientation: Sequence[float] | None,
        rounds: int,
    ) -> tuple[dict[int, float], float]:
        """Damped-least-squares IK from `start`, restarted from its own result up to
        `rounds` times. The null space (limits, ranges, rest pose) is used only for a
        position-only target on a redundant arm: with a full pose there is none left, and
        PyBullet's null-space solver then converges poorly."""
        self._set(start)
        kwargs: dict[str, Any] = {"maxNumIterations": 100, "residualThreshold": 1e-5}
        if orientation is not None:
            kwargs["targetOrientation"] = orientation
        elif len(self.arm_joints) > 3:
            kwargs.update(
                lowerLimits=self.lower,
                upperLimits=self.upper,
                jointRanges=self.ranges,
                restPoses=self.rest,
            )
        best_q, best_err = dict(start), math.inf
        for _ in range(rounds):
            sol = p.calculateInverseKinematics(
                self.body, self.ee_link, target, physicsClientId=self.client, **kwargs
            )
            q = {
                j: min(hi, max(lo, v))
                for j, v, lo, hi in zip(self.dof_joints, sol, self.lower, self.upper, strict=True)
            }
            self._set(q)
            err = math.dist(self.ee_position(), target)
            improved = err < best_err - 1e-5
            if err < best_err:
                best_q, best_err = q, err
            if best_err < 1e-4 or not improved:
                break
        return best_q, best_err

    def solve(
        self,
        target: Sequence[float],
        current: Sequence[float],
        orientations: Sequence[Sequence[float] | None] = (None,),
        rounds: int = 3,
    ) -> IKResult:
        """Solve for `target` (m, robot base frame) starting from the current arm joints.

        Each orientation in `orientations` is tried in turn (None = position only,
        the redundant DOFs pulled toward the rest pose in the null space); the first
        one within tolerance wins, otherwise the closest one is returned, clamped.
        """
        start = {j: 0.0 for j in self.dof_joints}
        start.update(zip(self.arm_joints, current, strict=True))
        best: tuple[dict[int, float], float] | None = None
        for orientation in orientations:
            q, err = self._attempt(target, start, orientation, rounds)
            if best is None or err < best[1]:
                best = (q, err)
            if err <= self.tolerance_m:
                break
        assert best is not None
        q, err = best
        return IKResult(tuple(q[j] for j in self.arm_joints), err, err > self.tolerance_m)

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)
