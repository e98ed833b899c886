"""Property test: random traces never produce a command beyond the limits, or a NaN."""

from __future__ import annotations

import math

import numpy as np
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Observation
from gesture_teleop.daemon.perception.types import Gesture as G
from gesture_teleop.daemon.policy import build_policy
from gesture_teleop.tools.tracegen import HandSpec, PoseSpec, blend, make_hand
from gesture_teleop.tools.tracegen.script import make_pose
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

# Onsets need "something else, then the gesture": weight the clutch gestures up.
KEEP = "keep"  # the same gesture as the previous segment (a held clutch)
WEIGHTED_GESTURES = (KEEP,) * 6 + (G.CLOSED_FIST, G.NONE, G.OPEN_PALM) + GESTURE_CLASSES
PREFIX = {  # every trace starts by engaging the profile's clutches, then goes random
    "Left": (G.NONE, G.CLOSED_FIST),
    "Right": (G.NONE, G.FINGER_GUN),
}
# A hand per segment: absent, or a gesture moving by (dx, dy) from where it was (a random
# walk, so clutches engage and drive), sometimes with a blended finger shape.
hand_st = st.one_of(
    st.none(),
    present := st.tuples(
        st.sampled_from(WEIGHTED_GESTURES), st.floats(-0.6, 0.6), st.floats(-0.6, 0.6),
        st.floats(-1.5, 1.5), st.floats(0.0, 1.0), st.booleans(),
        st.one_of(st.just(0.95), st.floats(0.2, 1.0)),
    ),
    present,
    present,
)  # fmt: skip
segment_st = st.tuples(
    st.integers(1, 30),  # frames
    st.one_of(st.just(1 / 30), st.floats(0.0, 0.25)),  # dt between frames (beyond dt_max too)
    hand_st,
    hand_st,
    st.one_of(st.none(), st.tuples(st.floats(0, 180), st.floats(20, 180), st.floats(0, 180))),
)
trace_st = st.lists(segment_st, min_size=1, max_size=10)


def build_observations(segments, engage=PREFIX) -> list[Observation]:
    observations, t = [], 0.0
    where = {"Left": (0.3, 0.5), "Right": (0.7, 0.5)}
    gestures = {side: engage[side][1] for side in where}
    prefix = [
        (3, 1 / 30, *((engage[side][i], 0.0, 0.0, 0.0, 0.0, False, 0.95) for side in where), None)
        for i in range(2)
    ]
    for frames, dt, left, right, pose in prefix + list(segments):
        specs = {}
        for side, h in (("Left", left), ("Right", right)):
            if h is None:
                continue
            gesture, dx, dy, roll, closure, shaped, score = h
            gesture = gestures[side] if gesture == KEEP else gesture
            gestures[side] = gesture
            x0, y0 = where[side]
            x1, y1 = min(1.2, max(-0.2, x0 + dx)), min(1.2, max(-0.2, y0 + dy))
            where[side] = (x1, y1)
            specs[side] = HandSpec(gesture, (x0, y0), (x1, y1), roll=roll, score=score,
                                   shape=blend(closure) if shaped else None)  # fmt: skip
        for k in range(frames):
            u = (k + 1) / frames
            hands = [make_hand(side, spec, u, (640, 480)) for side, spec in specs.items()]
            body = None
            if pose is not None:
                body = make_pose(PoseSpec(pose[0], pose[1], raise_to=pose[2]), u, (640, 480))
            observations.append(Observation(t, int(t * 1e6), len(observations), (640, 480),
                                            hands, body))  # fmt: skip
            t += dt
    return observations


def check_limits(policy, observations) -> None:
    cfg = policy.config
    prev = None
    t_last = None
    for obs in observations:
        c = policy.step(obs)
        dt = 0.0 if t_last is None else min(max(obs.t - t_last, 0.0), cfg.safety.dt_max)
        t_last = obs.t if t_last is None else max(t_last, obs.t)
        values = [c.mode.dwell_progress]
        if c.base is not None:
            values += [c.base.v, c.base.omega]
            assert c.base.valid
            assert abs(c.base.v) <= cfg.base.v_max + 1e-9
            assert abs(c.base.omega) <= cfg.base.omega_max + 1e-9
            if prev is not None:
                for now, before, accel in (
                    (c.base.v, prev.base.v, cfg.base.accel_v),
                    (c.base.omega, prev.base.omega, cfg.base.accel_omega),
                ):
                    if abs(now) > abs(before) or now * before < 0:
                        start = before if now * before > 0 else 0.0
                        assert abs(now - start) <= accel * dt + 1e-9
        if c.arm is not None:
            values += [*c.arm.joint_positions, *c.arm.ee_position]
        if c.hand is not None:
            values += list(c.hand.positions)
            assert all(0.0 <= p <= 1.0 for p in c.hand.positions[:5])
        if c.gripper is not None:
            values.append(c.gripper.opening)
            assert 0.0 <= c.gripper.opening <= 1.0
        assert all(math.isfinite(v) for v in values)
        assert 0.0 <= c.mode.dwell_progress <= 1.0
        profile_limits(policy, c, prev, dt)
        prev = c


def profile_limits(policy, c, prev, dt) -> None:
    cfg = policy.config
    name = cfg.profile
    if name == "husky_vx300" and c.arm.valid:
        q = np.array(c.arm.joint_positions[:5])
        assert np.all(q >= np.array(cfg.kinematics.joint_lower) - 1e-9)
        assert np.all(q <= np.array(cfg.kinematics.joint_upper) + 1e-9)
        if prev is not None and prev.arm.valid:
            step = np.abs(q - np.array(prev.arm.joint_positions[:5]))
            assert np.all(step <= cfg.arm.joint_speed * dt + 1e-9)
    if name.startswith("kinova") and c.arm.valid:
        ee = np.array(c.arm.ee_position)
        assert np.all(ee >= np.array(cfg.arm.workspace_min) - 1e-9)
        assert np.all(ee <= np.array(cfg.arm.workspace_max) + 1e-9)
        if prev is not None and prev.arm.valid:
            step = np.linalg.norm(ee - np.array(prev.arm.ee_position))
            assert step <= cfg.arm.ee_speed * dt + 1e-9
        if c.hand.valid and prev is not None and prev.hand.valid:
            step = np.abs(np.array(c.hand.positions[:5]) - prev.hand.positions[:5])
            assert np.all(step <= cfg.fingers.closure_rate * dt + 1e-9)
    if name == "stretch" and c.arm.valid:
        lift, ext = c.arm.joint_positions[:2]
        assert cfg.lift.lower - 1e-9 <= lift <= cfg.lift.upper + 1e-9
        assert cfg.extension.lower - 1e-9 <= ext <= cfg.extension.upper + 1e-9
        if prev is not None and prev.arm.valid:
            assert abs(lift - prev.arm.joint_positions[0]) <= cfg.lift.speed * dt + 1e-9
            assert abs(ext - prev.arm.joint_positions[1]) <= cfg.extension.speed * dt + 1e-9


SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))


@SETTINGS
@given(trace_st)
def test_husky_random_traces_stay_in_limits(segments):
    check_limits(build_policy("husky_vx300"), build_observations(segments))


@SETTINGS
@given(trace_st)
def test_kinova_random_traces_stay_in_limits(segments):
    engage = {"Left": (G.NONE, G.OPEN_PALM), "Right": (G.NONE, G.OPEN_PALM)}
    check_limits(build_policy("kinova_rh8d"), build_observations(segments, engage))


@SETTINGS
@given(trace_st, st.integers(0, 1))
def test_stretch_random_traces_stay_in_limits(segments, preselect):
    policy = build_policy("stretch", {"menu.dwell_s": 0.1})  # short dwell: menus get used
    if preselect:  # also start active with everything selected
        policy.selected = policy.active = 0b1111
    check_limits(policy, build_observations(segments))
