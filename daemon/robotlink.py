"""The daemon's view of the robot: what its RobotState says, and when it was heard.

`RobotLink` subscribes to RobotState on the daemon's transport and answers, at any time:
the latest state and its age, the nonce to echo (0 when none was heard recently), whether
this session holds the control lease, whether another operator has it, whether the robot
waits for a zero/hold, and a short status. It holds no policy: the loop decides what to
send from it and feeds each state to the policy (which seeds its held targets from the
measured joints) and to the MCAP log (`add_listener`); `view()` is what the operator is
shown (the preview's robot panel, `/status.json`, STATUS=; daemon/loop.py).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gesture_teleop.protocol.messages import (
    REJECT_FIELDS,
    LinkStatus,
    RobotState,
    WatchdogState,
)
from gesture_teleop.protocol.transports.base import Transport
from gesture_teleop.protocol.validation import ROBOT_AGE_S

#: A nonce heard longer ago than this is not echoed: the robot accepts a nonce until
#: NONCE_WINDOW_S (1 s) after it replaced it, so one heard 0.8 s ago is still good, with
#: margin for the wire. A robot silent this long: the daemon sends holds only.
STALE_AFTER_S = 0.8

STATUS_TEXT = {
    LinkStatus.NO_ROBOT: "no robot heard",
    LinkStatus.HOLDER: "holder",
    LinkStatus.FREE: "lease free",
    LinkStatus.OTHER_OPERATOR: "another operator has control",
    LinkStatus.AWAITING_ZERO: "robot awaiting zero",
}


WATCHDOG_TEXT = {
    WatchdogState.OK: "ok",
    WatchdogState.TRIPPED: "TRIPPED",
    WatchdogState.NEVER_COMMANDED: "never commanded",
}


@dataclass(frozen=True, slots=True)
class LinkView:
    """One consistent reading of the link: what the operator is told about the robot
    (heartbeat `link`, STATUS=, the preview's robot panel, `/status.json`)."""

    status: LinkStatus
    nonce: int  # what the next command echoes (0: none)
    state: RobotState | None  # the latest RobotState, however old
    age_s: float | None  # since it was heard; None: never
    robot_keyed: bool | None  # the robot checks MACs with a key (None: not heard)
    session: int = 0  # this daemon's session (whose lease "this daemon" means)

    @property
    def text(self) -> str:
        return STATUS_TEXT[self.status]

    @property
    def commands_obeyed(self) -> bool:
        """The robot takes this daemon's motion commands (it holds the lease, armed)."""
        return self.status is LinkStatus.HOLDER

    @property
    def silent_s(self) -> float | None:
        """How long the robot has been silent, once it is (no state for STALE_AFTER_S);
        None while it is heard or before it ever was."""
        if self.status is LinkStatus.NO_ROBOT and self.age_s is not None:
            return self.age_s
        return None

    @property
    def lease(self) -> str:
        """Who holds the robot's control lease: this daemon, another operator, free; "" not
        known (no robot heard recently)."""
        state = self.state
        if state is None or self.status is LinkStatus.NO_ROBOT:
            return ""
        if state.lease_holder == 0:
            return "free"
        return "this daemon" if state.lease_holder == self.session else "another operator"

    @property
    def rejected(self) -> dict[str, int]:
        """The robot's refusal counters that are not zero, by reason."""
        if self.state is None:
            return {}
        counters = self.state.rejected
        return {name: getattr(counters, name) for name in REJECT_FIELDS if getattr(counters, name)}

    def heartbeat_fields(self) -> dict[str, Any]:
        """The Heartbeat's robot_* fields: the latest RobotState as this daemon sees it
        (nothing before one was heard; the age saturates at the protocol's range)."""
        state = self.state
        if state is None:
            return {}
        return {
            "robot_heard": True,
            "robot_age_s": min(max(self.age_s or 0.0, ROBOT_AGE_S[0]), ROBOT_AGE_S[1]),
            "robot_watchdog": state.watchdog,
            "robot_estop": state.estop_engaged,
            "lease_holder": state.lease_holder,
            "holds_lease": state.lease_holder != 0 and state.lease_holder == self.session,
            "task_success": state.task_success,
            "robot_rejected": state.rejected,
        }

    def summary(self) -> str:
        """One line for STATUS= and the log."""
        if self.state is None:
            return "robot=no robot heard (holds only)"
        if self.silent_s is not None:
            return f"robot=SILENT for {self.silent_s:.1f} s (holds only)"
        state = self.state
        rejected = sum(self.rejected.values())
        return (
            f"robot={self.text} lease={self.lease.replace(' ', '-')} "
            f"watchdog={WATCHDOG_TEXT[state.watchdog].replace(' ', '-')} "
            f"estop={'ENGAGED' if state.estop_engaged else 'off'} rejected={rejected} "
            f"task={'done' if state.task_success else 'no'}"
        )

    def as_dict(self) -> dict:
        """`/status.json` ``robot_state`` (and the MCAP status): JSON-ready."""
        state = self.state
        out: dict = {
            "link": self.status.name,
            "text": self.text,
            "heard": state is not None,
            "age_s": None if self.age_s is None else round(self.age_s, 3),
            "silent_s": None if self.silent_s is None else round(self.silent_s, 3),
            "lease": self.lease,
            "keyed": self.robot_keyed,
        }
        if state is not None:
            out.update(
                watchdog=state.watchdog.name,
                estop_engaged=state.estop_engaged,
                awaiting_zero=state.awaiting_zero,
                task_success=state.task_success,
                ik_clamped=state.ik_clamped,
                rejected=self.rejected,
                rejected_total=state.rejected.total,
                base=[round(state.base_x, 4), round(state.base_y, 4), round(state.base_yaw, 4)],
                joints=[round(q, 4) for q in state.joint_positions[: state.n_joints]],
                gripper_opening=round(state.gripper_opening, 3),
            )
        return out


class RobotLink:
    """RobotState in. `session` is what this daemon's transport puts in its messages."""

    def __init__(
        self,
        transport: Transport,
        *,
        clock: Callable[[], float] = time.monotonic,
        stale_after_s: float = STALE_AFTER_S,
    ) -> None:
        self.transport = transport
        self.clock = clock
        self.stale_after_s = stale_after_s
        self._latest: RobotState | None = None
        self._heard_at: float | None = None
        self.states_heard = 0
        self._listeners: list[Callable[[RobotState], None]] = []
        transport.subscribe(self._on_state, (RobotState,))

    def add_listener(self, callback: Callable[[RobotState], None]) -> None:
        """Call `callback(state)` for every RobotState heard (from `poll`, after the link
        has taken it in, so `status()` already says what it means)."""
        self._listeners.append(callback)

    def _on_state(self, msg: RobotState) -> None:
        self._latest = msg
        self._heard_at = self.clock()
        self.states_heard += 1
        for callback in self._listeners:
            callback(msg)

    def poll(self, timeout: float = 0.0) -> None:
        """Take in what the transport has received, waiting up to `timeout` s for it."""
        self.transport.poll(timeout)

    @property
    def session(self) -> int:
        return self.transport.session

    @property
    def latest(self) -> RobotState | None:
        return self._latest

    @property
    def heard_at(self) -> float | None:
        """`clock()` time the latest RobotState arrived; None: never."""
        return self._heard_at

    def age(self, now: float | None = None) -> float | None:
        if self._heard_at is None:
            return None
        return (self.clock() if now is None else now) - self._heard_at

    def heard(self, now: float | None = None) -> bool:
        """A RobotState arrived within `stale_after_s`."""
        age = self.age(now)
        return age is not None and age <= self.stale_after_s

    def nonce(self, now: float | None = None) -> int:
        """The nonce to echo: the latest one if it is recent, else 0 (none)."""
        return self._latest.nonce if self.heard(now) and self._latest is not None else 0

    def holds_lease(self, now: float | None = None) -> bool:
        state = self._latest
        return self.heard(now) and state is not None and state.lease_holder == self.session

    def other_operator(self, now: float | None = None) -> bool:
        state = self._latest
        return self.heard(now) and state is not None and state.lease_holder not in (0, self.session)

    def awaiting_zero(self, now: float | None = None) -> bool:
        """This daemon holds the lease and the robot waits for its zero/hold."""
        return self.holds_lease(now) and bool(self._latest and self._latest.awaiting_zero)

    def status(self, now: float | None = None) -> LinkStatus:
        now = self.clock() if now is None else now
        if not self.heard(now):
            return LinkStatus.NO_ROBOT
        if self.other_operator(now):
            return LinkStatus.OTHER_OPERATOR
        if not self.holds_lease(now):
            return LinkStatus.FREE
        return LinkStatus.AWAITING_ZERO if self.awaiting_zero(now) else LinkStatus.HOLDER

    def view(self, now: float | None = None) -> LinkView:
        now = self.clock() if now is None else now
        state = self._latest
        return LinkView(
            status=self.status(now),
            nonce=self.nonce(now),
            state=state,
            age_s=self.age(now),
            robot_keyed=None if state is None else state.keyed,
            session=self.session,
        )
