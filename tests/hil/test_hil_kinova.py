"""kinova_rh8d end to end: the real finger-flexing video through gesture-daemon over LCM into
the PyBullet Kinova Gen3 + RH8D hand; the robot's finger joints must follow the operator's
finger angles, measured independently (MediaPipe Tasks called directly, own angle code)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.hil.analysis import states_of
from tests.hil.chain import of_type, read_jsonl
from tests.hil.inputs import FINGERS, best_lag_correlation, operator_finger_angles

pytestmark = [pytest.mark.netns, pytest.mark.slow]

# The robot may lag the operator by the pipeline (frame -> wire), the policy's 3.0 /s
# closure rate limit and the RH8D's own 1.5 /s tendon rate; search lags in this window.
LAGS = np.arange(-0.2, 0.6 + 1e-9, 1 / 30)
MIN_R_COMMAND = 0.85  # Pearson r, daemon's HandJoints vs the operator, per finger
# The robot's fingers, per finger (index..little) and on average. Measured 0.86-0.93 when
# the endpoint keeps realtime; 0.68-0.77 in a run where, on this shared machine, the endpoint
# lost 7 % of realtime (a rate-limited hand then lags further behind in wall time).
MIN_R_ROBOT, MIN_MEAN_R_ROBOT = 0.65, 0.7
MIN_R_THUMB = 0.5  # the thumb's flexion range in this video is small and noisier


def correlations(t_ref, angles, t_sig, signal) -> np.ndarray:
    """r[i, j]: operator finger i vs signal channel j, each at its best lag."""
    return np.array(
        [
            [
                best_lag_correlation(t_ref, angles[:, i], t_sig, signal[:, j], LAGS)[0]
                for j in range(5)
            ]
            for i in range(5)
        ]
    )


def test_rh8d_fingers_follow_the_finger_video(chain, finger_video, models):
    bus = chain.start_recorder(duration=300)
    chain.start_sim("kinova_rh8d")
    chain.wait_robot_state(bus)
    daemon = chain.start_daemon(finger_video, "kinova_rh8d")
    assert daemon.popen.wait(timeout=180) == 0, chain.logs()
    time.sleep(0.5)
    records = read_jsonl(bus)

    # (the holds that take the robot's lease before the first frame carry stamp 0)
    hand_cmds = [h for h in of_type(records, "HandJoints") if h["stamp_us"] > 0]
    assert any(h["valid"] for h in hand_cmds), "the hand never engaged"
    video_start = hand_cmds[0]["stamp_us"] * 1e-6  # capture stamp of the first frame
    valid = [h for h in hand_cmds if h["valid"]]
    t_cmd = np.array([h["stamp_us"] * 1e-6 - video_start for h in valid])
    commanded = np.array([h["positions"][:5] for h in valid])
    states = [s for s in states_of(records) if s["stamp_us"] * 1e-6 >= video_start]
    t_robot = np.array([s["stamp_us"] * 1e-6 - video_start for s in states])
    robot = np.array([s["hand_positions"][:5] for s in states])
    realtime = (states[-1]["seq"] - states[0]["seq"]) / 50.0 / (t_robot[-1] - t_robot[0])

    t_ref, angles = operator_finger_angles(finger_video, models.hand, stride=4)
    assert len(t_ref) > 100, "MediaPipe found no hand in most of the video"
    r_cmd = correlations(t_ref, angles, t_cmd, commanded)
    r_robot = np.array(
        [best_lag_correlation(t_ref, angles[:, i], t_robot, robot[:, i], LAGS) for i in range(5)]
    )
    ranges = robot.max(axis=0) - robot.min(axis=0)
    print(
        f"\nHIL kinova_rh8d: endpoint at {realtime:.3f} x realtime; commands r "
        + ", ".join(f"{f} {r_cmd[i, i]:.2f}" for i, f in enumerate(FINGERS))
        + "; robot fingers r "
        + ", ".join(
            f"{f} {r:.2f} @ {1000 * lag:.0f} ms"
            for f, (r, lag) in zip(FINGERS, r_robot, strict=True)
        )
        + "; robot closure ranges "
        + ", ".join(f"{x:.2f}" for x in ranges)
    )
    for i, finger in enumerate(FINGERS):
        assert r_cmd[i, i] >= MIN_R_COMMAND, (finger, r_cmd[i])
        # the right channel: each finger's command follows that finger best
        assert r_cmd[i, i] > max(np.delete(r_cmd[:, i], i)), (finger, r_cmd[:, i])
    where = f"(endpoint at {realtime:.3f} x realtime)"
    for i, finger in enumerate(FINGERS[1:], start=1):
        assert r_robot[i, 0] >= MIN_R_ROBOT, (finger, r_robot[i], where)
    assert r_robot[1:, 0].mean() >= MIN_MEAN_R_ROBOT, (r_robot[:, 0], where)
    assert r_robot[0, 0] >= MIN_R_THUMB, (r_robot[0], where)
    assert all(x > 0.5 for x in ranges[1:]), ranges  # the fingers really moved, not a twitch
