"""Episode boundaries from what reaches the robot (recorder/episodes.py, sim time)."""

from __future__ import annotations

import pytest
from gesture_teleop.protocol.messages import ModeState, ProfileId, Subsystem, TeleopMode
from gesture_teleop.sim_endpoint.recorder.episodes import EndReason, EpisodeRules, EpisodeTracker

ACTIVE = ModeState(profile=ProfileId.HUSKY_VX300, mode=TeleopMode.ACTIVE, subsystems=1)
IDLE = ModeState(profile=ProfileId.HUSKY_VX300, mode=TeleopMode.IDLE)
MENU = ModeState(profile=ProfileId.STRETCH, mode=TeleopMode.MENU)
STRETCH_ACTIVE = ModeState(
    profile=ProfileId.STRETCH, mode=TeleopMode.ACTIVE, subsystems=int(Subsystem.LIFT)
)
DT = 1 / 30


def run(tracker, stream, *, success_at=None, estop_at=None, t0=0.0, seconds=10.0):
    """Feed `stream(t)` (a ModeState or None) every frame; return the decisions."""
    out = []
    t = t0
    while t < t0 + seconds - 1e-9:
        mode = stream(t)
        if mode is not None:
            tracker.on_mode(mode, t)
        success = success_at is not None and t >= success_at
        estop = estop_at is not None and t >= estop_at
        out.append((t, tracker.update(t, success=success, estop=estop)))
        t += DT
    return out


def boundaries(decisions):
    starts = [t for t, d in decisions if d.started]
    ends = [(t, d.ended) for t, d in decisions if d.ended is not None]
    return starts, ends


def test_nothing_is_recorded_before_the_first_engagement():
    tracker = EpisodeTracker(EpisodeRules())
    decisions = run(tracker, lambda t: IDLE, seconds=3)
    assert not any(d.record for _, d in decisions)


def test_starts_at_engagement_and_ends_on_success():
    tracker = EpisodeTracker(EpisodeRules())
    decisions = run(tracker, lambda t: ACTIVE if t >= 1.0 else IDLE, success_at=4.0, seconds=6)
    starts, ends = boundaries(decisions)
    assert starts == [pytest.approx(1.0, abs=DT)]
    assert ends == [(pytest.approx(4.0, abs=DT), EndReason.SUCCESS)]
    recorded = [t for t, d in decisions if d.record]
    assert recorded[0] == starts[0] and recorded[-1] == ends[0][0]
    # still engaged after the success, and the task stays accomplished: no new episode
    assert not any(d.started for t, d in decisions if t > 4.0)


def test_the_operator_letting_go_ends_it_after_idle_end_s_as_a_failure():
    tracker = EpisodeTracker(EpisodeRules(idle_end_s=2.0))
    # husky-like: brief releases between gestures do not end it; a long one does
    stream = lambda t: ACTIVE if (0.5 <= t < 2.0 or 2.8 <= t < 4.0) else IDLE  # noqa: E731
    starts, ends = boundaries(run(tracker, stream, seconds=8))
    assert starts == [pytest.approx(0.5, abs=DT)]
    assert ends == [(pytest.approx(4.0 - DT + 2.0, abs=DT), EndReason.OPERATOR)]
    assert ends[0][1] != EndReason.SUCCESS


@pytest.mark.parametrize("idle_end_s", [1.0, 60.0])  # 60: the demo's (demo/recordings.py)
def test_stretch_two_palms_quit_to_the_menu_ends_it_at_once(idle_end_s: float):
    """The menu is the stretch's end: the episode ends on the first MENU ModeState, however
    long --episode-end-idle is (a 60 s idle ended the demo's episode as `stopped`)."""
    tracker = EpisodeTracker(EpisodeRules(idle_end_s=idle_end_s))
    stream = lambda t: STRETCH_ACTIVE if 1.0 <= t < 3.0 else MENU  # noqa: E731
    starts, ends = boundaries(run(tracker, stream, seconds=6))
    assert starts == [pytest.approx(1.0, abs=DT)]
    assert ends == [(pytest.approx(3.0, abs=DT), EndReason.OPERATOR)]
    assert tracker.stop() is None  # nothing left running when the endpoint stops


def test_back_from_the_menu_a_continue_starts_the_next_episode():
    tracker = EpisodeTracker(EpisodeRules(idle_end_s=60.0))
    stream = lambda t: STRETCH_ACTIVE if (1.0 <= t < 2.0 or t >= 4.0) else MENU  # noqa: E731
    starts, ends = boundaries(run(tracker, stream, seconds=6))
    assert starts == [pytest.approx(1.0, abs=DT), pytest.approx(4.0, abs=DT)]
    assert ends == [(pytest.approx(2.0, abs=DT), EndReason.OPERATOR)]


def test_a_daemon_that_stops_sending_ends_the_episode():
    tracker = EpisodeTracker(EpisodeRules(idle_end_s=1.0))
    stream = lambda t: ACTIVE if t < 2.0 else None  # noqa: E731  (last ModeState: ACTIVE)
    _starts, ends = boundaries(run(tracker, stream, seconds=5))
    assert ends == [(pytest.approx(3.0 - DT, abs=DT), EndReason.OPERATOR)]


def test_timeout_and_estop_end_it_as_failures():
    tracker = EpisodeTracker(EpisodeRules(timeout_s=2.0))
    _, ends = boundaries(run(tracker, lambda t: ACTIVE, seconds=3))
    assert ends == [(pytest.approx(2.0, abs=DT), EndReason.TIMEOUT)]
    tracker = EpisodeTracker(EpisodeRules())
    _, ends = boundaries(run(tracker, lambda t: ACTIVE, estop_at=1.5, seconds=3))
    assert ends == [(pytest.approx(1.5, abs=DT), EndReason.ESTOP)]
    # the e-stop holds: no new episode while it is engaged, even if engaged again
    decisions = run(tracker, lambda t: ACTIVE if t > 4 else IDLE, estop_at=0.0, t0=3.0)
    assert not any(d.started for _, d in decisions)


def test_the_next_episode_needs_a_fresh_engagement():
    tracker = EpisodeTracker(EpisodeRules(timeout_s=1.0, idle_end_s=0.5))
    # held ACTIVE through the timeout: one episode, then nothing until released and engaged
    stream = lambda t: IDLE if 2.0 <= t < 2.2 else ACTIVE  # noqa: E731
    starts, ends = boundaries(run(tracker, stream, seconds=4))
    assert starts == [0.0, pytest.approx(2.2, abs=DT)]
    assert [r for _, r in ends] == [EndReason.TIMEOUT, EndReason.TIMEOUT]


def test_invalid_mode_states_are_ignored_and_stop_ends_a_running_episode():
    tracker = EpisodeTracker(EpisodeRules())
    tracker.on_mode(ModeState(mode=TeleopMode.ACTIVE, subsystems=1, valid=False), 0.0)
    assert not tracker.update(0.0, success=False, estop=False).record
    tracker.on_mode(ACTIVE, 0.1)
    assert tracker.update(0.1, success=False, estop=False).started
    assert tracker.stop() is EndReason.STOPPED and tracker.stop() is None


def test_rules_are_validated():
    with pytest.raises(ValueError, match="timeout_s"):
        EpisodeRules(timeout_s=0)
    with pytest.raises(ValueError, match="idle_end_s"):
        EpisodeRules(idle_end_s=float("nan"))
