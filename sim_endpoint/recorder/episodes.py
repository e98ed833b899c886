"""When an episode starts and ends, from what reaches the robot (pure logic, sim time).

* **Start**: the operator engages: a ModeState with mode ACTIVE (or any subsystem driven)
  arrives while no episode runs, the recorder is armed, the scene's task is not already
  accomplished and no e-stop holds the robot. The first engagement of a session starts
  the first episode.
* **End**, checked in this order at every recorded frame (the frame is part of it):
  the scene's success check fires (success); the e-stop engages (failure, ``estop``);
  the episode is ``timeout_s`` long (failure, ``timeout``); the operator's end gesture
  (failure unless the task succeeded, ``operator``). The end gesture is a return to the
  menu, at once: a MENU ModeState (stretch: two open palms quit to the menu; every way
  out of a stretch drive, a stop or a lease change too, disengages the policy back to it,
  so driving again needs the menu's continue), or no ACTIVE ModeState for ``idle_end_s``
  (husky/kinova: hands down or the clutch released, which a re-engagement within
  ``idle_end_s`` continues; and a daemon that exits or dies, whose ModeStates stop).
* After an end the recorder re-arms once the operator has disengaged (a ModeState that is
  not ACTIVE, or none for ``idle_end_s``): holding a gesture through the end of one
  episode does not start the next.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from gesture_teleop.protocol.messages import ModeState, TeleopMode


class EndReason(enum.StrEnum):
    SUCCESS = "success"
    OPERATOR = "operator"  # the operator stopped driving (end gesture, released, daemon gone)
    TIMEOUT = "timeout"
    ESTOP = "estop"
    STOPPED = "stopped"  # the recorder was closed with the episode running


@dataclass(frozen=True, slots=True)
class EpisodeRules:
    timeout_s: float = 120.0
    idle_end_s: float = 3.0

    def __post_init__(self) -> None:
        for name in ("timeout_s", "idle_end_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"episode {name} must be > 0 s, got {value!r}")


@dataclass(frozen=True, slots=True)
class Decision:
    """For one frame: whether it is recorded, and whether an episode starts/ends on it."""

    record: bool
    started: bool = False
    ended: EndReason | None = None

    @property
    def success(self) -> bool:
        return self.ended is EndReason.SUCCESS


def engaged(mode: ModeState) -> bool:
    return mode.valid and (mode.mode == TeleopMode.ACTIVE or mode.subsystems != 0)


class EpisodeTracker:
    def __init__(self, rules: EpisodeRules) -> None:
        self.rules = rules
        self.running = False
        self.armed = True
        self.started_at = 0.0
        self.last_engaged_at = -math.inf
        self._engaged_now = False
        self._menu = False  # a MENU ModeState arrived since the episode started

    def on_mode(self, mode: ModeState, t: float) -> None:
        """A ModeState the robot accepted, at sim time t."""
        if not mode.valid:
            return
        self._engaged_now = engaged(mode)
        if self._engaged_now:
            self.last_engaged_at = t
        elif mode.mode == TeleopMode.MENU and self.running:
            self._menu = True
        elif not self.running:
            self.armed = True

    def _idle(self, t: float) -> bool:
        return t - self.last_engaged_at >= self.rules.idle_end_s - 1e-9

    def update(self, t: float, *, success: bool, estop: bool) -> Decision:
        """The decision for a frame sampled at sim time t."""
        if not self.running:
            if not self.armed and self._idle(t):
                self.armed = True
            if not (self.armed and self._engaged_now and not self._idle(t)):
                return Decision(record=False)
            if success or estop:
                return Decision(record=False)
            self.running, self.armed, self.started_at = True, False, t
            self._menu = False
            return Decision(record=True, started=True)
        reason = None
        if success:
            reason = EndReason.SUCCESS
        elif estop:
            reason = EndReason.ESTOP
        elif t - self.started_at >= self.rules.timeout_s - 1e-9:
            reason = EndReason.TIMEOUT
        elif self._menu or self._idle(t):
            reason = EndReason.OPERATOR
        if reason is not None:
            self.running = False
            self.armed = not self._engaged_now
            return Decision(record=True, ended=reason)
        return Decision(record=True)

    def stop(self) -> EndReason | None:
        """The recorder closes: a running episode ends as STOPPED."""
        if not self.running:
            return None
        self.running = False
        return EndReason.STOPPED
