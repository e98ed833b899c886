"""The endpoint loop: transport in, authority, watchdog and e-stop, robot, physics, state out.

The endpoint decides who may command it (protocol/authority.py): it installs a
`RobotAuthority` as its transport's gate, so a command reaches `handle` only if it echoes
one of the nonces published in RobotState, carries a valid MAC, comes from the session
that holds the control lease and, after a watchdog trip, an e-stop release or a lease
change, only once that holder has sent a zero/hold. An e-stop engage is taken from
anyone and latches; only the holder's authenticated reset or a local release
(`release_estop_locally`, SIGUSR2 on gesture-sim) releases it.

One control tick is one physics step (1/240 s). Each tick:

1. dispatch what the transport has received (commands set new targets at once),
2. decide the effective base command (latest valid one, or zero when the
   watchdog has tripped) and call ``robot.apply_base(cmd, dt)``,
3. ``robot.pre_step(dt)`` drives the motors, then one ``stepSimulation``,
4. when the state period (1/50 s by default) has elapsed in sim time, publish a
   RobotState (at 240 Hz physics that is every 4 or 5 ticks, 50 Hz on average).

A command received while waiting for tick k is actuated by the physics step of
tick k: the command-to-actuation delay is at most one tick. In realtime mode the loop
wakes only for the ticks that publish a state and for input, and runs the ticks that
have come due in between as a burst (``_run_paced``).
"""

from __future__ import annotations

import logging
import math
import select
import statistics
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from gesture_teleop.protocol.authority import RobotAuthority
from gesture_teleop.protocol.messages import (
    COMMAND_TYPES,
    ArmTarget,
    BaseVelocity,
    EStop,
    Gripper,
    HandJoints,
    Heartbeat,
    Message,
    RejectCounters,
    RobotState,
    WatchdogState,
)
from gesture_teleop.sim_endpoint.config import EndpointConfig
from gesture_teleop.sim_endpoint.robots import make_robot
from gesture_teleop.sim_endpoint.robots.base import RobotController
from gesture_teleop.sim_endpoint.scenes import make_scene
from gesture_teleop.sim_endpoint.scenes.base import Scene
from gesture_teleop.sim_endpoint.snapshot import write_snapshot
from gesture_teleop.sim_endpoint.state import build_state
from gesture_teleop.sim_endpoint.view import ViewStreamer
from gesture_teleop.sim_endpoint.watchdog import EStopLatch, Watchdog
from gesture_teleop.sim_endpoint.world import World

if TYPE_CHECKING:
    from gesture_teleop.sim_endpoint.recorder.sampler import Recorder

STOPPED = BaseVelocity(v=0.0, omega=0.0)
log = logging.getLogger(__name__)


@dataclass
class EndpointStats:
    ticks: int = 0
    applied: int = 0  # commands that changed a target
    ignored_invalid: int = 0  # valid=False: no information, not acted on
    ignored_safety: int = 0  # dropped because the e-stop or watchdog holds the robot
    overruns: int = 0  # realtime ticks that finished late by > 100 ms (clock re-anchored)
    states_published: int = 0
    publish_errors: int = 0  # RobotState that could not be sent (the robot goes on)
    snapshots: list[Path] = field(default_factory=list)
    # receive -> actuated by a physics step, wall seconds (the last 10000 commands)
    apply_latency_s: deque = field(default_factory=lambda: deque(maxlen=10000))
    # sender stamp_us -> received here, wall seconds (needs synchronized clocks across hosts)
    wire_latency_s: deque = field(default_factory=lambda: deque(maxlen=10000))

    def latency_summary_ms(self, which: str = "apply") -> dict[str, float]:
        samples = self.apply_latency_s if which == "apply" else self.wire_latency_s
        lat = sorted(samples)
        if not lat:
            return {}
        return {
            "n": len(lat),
            "median": 1000 * statistics.median(lat),
            "p99": 1000 * lat[min(len(lat) - 1, int(0.99 * len(lat)))],
            "max": 1000 * lat[-1],
        }


def _finite(msg: Message) -> bool:
    for name in ("v", "omega", "opening"):
        if hasattr(msg, name) and not math.isfinite(getattr(msg, name)):
            return False
    for name in ("joint_positions", "ee_position", "positions"):
        if hasattr(msg, name) and not all(math.isfinite(x) for x in getattr(msg, name)):
            return False
    return True


class Endpoint:
    """Runs one robot in one scene, driven by a transport (or by `handle()` directly)."""

    def __init__(
        self,
        config: EndpointConfig,
        transport=None,
        *,
        robot: RobotController | None = None,
        scene: Scene | None = None,
        recorder: Recorder | None = None,
    ) -> None:
        self.config = config
        self.transport = transport
        self.robot = robot or make_robot(config.robot)
        self.scene = scene or make_scene(config.scene_name)
        self.world = World(self.robot, self.scene, gui=config.gui, physics_hz=config.physics_hz)
        self.dt = self.world.dt
        self.watchdog = Watchdog(config.watchdog_ms / 1000.0)
        self.estop = EStopLatch()
        feed = config.watchdog_feed
        if feed == "auto":
            feed = "base" if self.robot.has_base else "any"
        self.feed_on_any = feed == "any"
        self.stats = EndpointStats()
        self.base_cmd: BaseVelocity = STOPPED
        self.last_state: RobotState | None = None
        self._state_seq = 0
        self._was_ok = False
        self._pending_receipts: list[float] = []
        self._stop = False
        self._snapshot_requested = False
        self._local_release_requested = False
        self._next_snapshot = config.snapshot_every_s
        self._next_state = 1.0 / config.state_rate_hz
        # Recording hook (sim_endpoint/recorder/): sees each accepted command and each tick.
        self.recorder = recorder.attach(self) if recorder is not None else None
        # the lease times out after the watchdog period: a silent holder loses the robot
        # exactly when the robot stops on its own
        self.authority = RobotAuthority(
            keyed=bool(transport is not None and transport.keyed),
            lease_timeout_s=config.watchdog_ms / 1000.0,
            clock=lambda: self.world.sim_time,
            nonce_clock=time.monotonic,  # the nonce window is real time on the wire
        )
        # Zenoh: the liveliness token names the lease holder (`gesture-daemon robots`)
        self._announce = getattr(transport, "announce", None)
        self._announced_holder = 0  # gesture-sim announces "none" before the endpoint runs
        if transport is not None:
            transport.set_gate(self.authority)
            # heartbeats go through the gate too: a STOPPING one releases the lease
            transport.subscribe(self.handle, (*COMMAND_TYPES, Heartbeat))
        self.view: ViewStreamer | None = None
        if transport is not None and config.view.enabled and transport.carries_view:
            self.view = ViewStreamer(config.view, config.robot, config.scene_name, transport)
            transport.subscribe(self.view.on_heartbeat, (Heartbeat,))

    # -- inputs -------------------------------------------------------------------------------

    @property
    def sim_time(self) -> float:
        return self.world.sim_time

    def watchdog_state(self) -> WatchdogState:
        return self.watchdog.state(self.sim_time)

    def handle(self, msg: Message) -> None:
        """Apply one accepted message (the transport and its gate have refused the rest)."""
        if isinstance(msg, Heartbeat):
            return  # the gate has seen it (lease release); nothing to actuate
        received = time.perf_counter()
        if msg.stamp_us > 0:
            self.stats.wire_latency_s.append(time.time() - msg.stamp_us * 1e-6)
        if not msg.valid or not _finite(msg):
            self.stats.ignored_invalid += 1
            return
        if self.recorder is not None:
            self.recorder.on_message(msg, self.sim_time)
        if isinstance(msg, EStop):
            if msg.engaged:
                self.estop.engage()
                self.robot.emergency_stop()
            elif self.estop.engaged:
                self._release_estop("e-stop reset")
            return
        if self.estop.engaged:
            self.stats.ignored_safety += 1
            return
        motion = isinstance(msg, ArmTarget | Gripper | HandJoints)
        if isinstance(msg, BaseVelocity) or (self.feed_on_any and motion):
            self.watchdog.feed(self.sim_time)
        if isinstance(msg, BaseVelocity):
            self.base_cmd = msg
        elif motion:
            if self.watchdog_state() is not WatchdogState.OK:
                self.stats.ignored_safety += 1
                return
            if isinstance(msg, ArmTarget):
                self.robot.apply_arm(msg)
            elif isinstance(msg, Gripper):
                self.robot.apply_gripper(msg)
            else:
                self.robot.apply_hand(msg)
        else:
            return  # ModeState: informational
        self.stats.applied += 1
        self._pending_receipts.append(received)

    def _release_estop(self, reason: str) -> None:
        self.estop.release()
        self.watchdog.reset()  # move again only on a fresh command
        self.base_cmd = STOPPED
        self.robot.hold()
        self.authority.require_zero(reason)  # ... and only after a zero/hold

    def release_estop_locally(self) -> bool:
        """Release a latched e-stop on the robot itself (an operator at the robot); the
        holder must still send a zero/hold before anything moves. True if it was latched."""
        if not self.estop.engaged:
            return False
        self._release_estop("local e-stop release")
        return True

    def request_local_release(self) -> None:
        """From a signal handler: `release_estop_locally` at the next tick."""
        self._local_release_requested = True

    def request_snapshot(self) -> None:
        self._snapshot_requested = True

    def request_stop(self) -> None:
        self._stop = True

    # -- one tick -------------------------------------------------------------------------------

    def tick(self) -> None:
        if self._local_release_requested:
            self._local_release_requested = False
            self.release_estop_locally()
        wd = self.watchdog_state()
        if self.estop.engaged:
            pass  # emergency_stop() braked everything when it engaged; targets stay put
        elif wd is WatchdogState.OK:
            self.robot.apply_base(self.base_cmd, self.dt)
        else:
            if self._was_ok:  # the watchdog has just tripped
                self.authority.require_zero("watchdog trip")  # no resuming the held command
                if self.config.watchdog_stop == "brake":
                    self.robot.emergency_stop()  # deadman: base stops now, arms hold
                else:
                    self.robot.hold()
            self.robot.apply_base(STOPPED, self.dt)
        self._was_ok = wd is WatchdogState.OK and not self.estop.engaged
        self.world.step()
        if self.recorder is not None:
            self.recorder.on_tick(self)
        if self._pending_receipts:
            actuated = time.perf_counter()
            self.stats.apply_latency_s.extend(actuated - t for t in self._pending_receipts)
            self._pending_receipts.clear()
        self.stats.ticks += 1
        if self.sim_time >= self._next_state - 1e-9:
            self._next_state += 1.0 / self.config.state_rate_hz
            # the watchdog as this tick acted on it: a timeout that falls due during the
            # step is braked for (and reported) from the next tick, so no state says
            # TRIPPED while its base was still driven
            self.publish_state(watchdog=wd)
        if self._next_snapshot is not None and self.sim_time >= self._next_snapshot - 1e-9:
            self._next_snapshot += self.config.snapshot_every_s
            self._snapshot_requested = True
        if self._snapshot_requested:
            self._snapshot_requested = False
            self.snapshot()
        if self.view is not None:
            self.view.tick(self.world.client)

    def publish_state(self, watchdog: WatchdogState | None = None) -> RobotState:
        """Build and send a RobotState; ``watchdog`` is the state a tick acted on (default:
        the watchdog now)."""
        self._state_seq += 1
        rejects = self.transport.rejects if self.transport is not None else RejectCounters()
        authority = self.authority.state(self.sim_time)
        if authority.lease_holder != self._announced_holder:
            self._lease_changed(authority.lease_holder)
        state = build_state(
            self.robot.read_state(),
            watchdog=self.watchdog_state() if watchdog is None else watchdog,
            estop_engaged=self.estop.engaged,
            task_success=self.world.task_success(),
            rejected=rejects,
            authority=authority,
            seq=self._state_seq,
            stamp_us=time.time_ns() // 1000,
        )
        self.last_state = state
        if self.transport is not None:
            try:
                self.transport.publish(state, nonce=authority.nonce)
            except OSError as exc:  # no route / a full buffer / bus-off: keep controlling
                self.stats.publish_errors += 1
                if self.stats.publish_errors in (1, 100) or self.stats.publish_errors % 1000 == 0:
                    log.warning(
                        "RobotState not sent (%d so far): %s", self.stats.publish_errors, exc
                    )
                return state
        self.stats.states_published += 1
        return state

    def _lease_changed(self, holder: int) -> None:
        log.info("control lease: %s", f"held by {holder:x}" if holder else "free")
        self._announced_holder = holder
        if self._announce is None:
            return
        try:
            self._announce(self.config.robot, holder)
        except Exception as exc:  # the token is informational: keep controlling
            log.warning("lease holder not announced: %s", exc)

    def snapshot(self) -> Path:
        path = self.config.snapshot_dir / f"{self.scene.name}_{self.world.tick:08d}.png"
        write_snapshot(self.world.client, self.scene.camera(), path)
        self.stats.snapshots.append(path)
        return path

    # -- loops ----------------------------------------------------------------------------------

    def _poll(self, timeout: float) -> int:
        """Dispatch what the transport has (waiting up to ``timeout`` s for it)."""
        if self.transport is not None:
            return self.transport.poll(timeout)
        if timeout > 0:
            time.sleep(timeout)
        return 0

    def _wait(self, timeout: float) -> None:
        """Sleep up to ``timeout`` s or until the transport has input (not dispatched)."""
        if timeout <= 0:
            return
        if self.transport is None:
            time.sleep(timeout)
        else:
            select.select([self.transport.fileno()], [], [], timeout)

    def _state_tick(self) -> int:
        """The tick count whose step publishes the next RobotState (see ``tick``)."""
        return math.ceil((self._next_state - 1e-9) / self.dt - 1e-9)

    def run(self, on_tick: Callable[[], None] | None = None) -> EndpointStats:
        """Run until `request_stop()` or the configured duration (sim time).

        `on_tick` runs once per control tick from this loop (the systemd watchdog ping),
        so a hung loop stops it."""
        end_tick = (
            None
            if self.config.duration_s is None
            else round(self.config.duration_s * self.config.physics_hz)
        )
        if self.config.realtime and not self.config.gui:
            self._run_paced(on_tick, end_tick)
        else:
            self._run_every_tick(on_tick, end_tick)
        return self.stats

    def _running(self, end_tick: int | None) -> bool:
        return not self._stop and (end_tick is None or self.world.tick < end_tick)

    def _run_paced(self, on_tick: Callable[[], None] | None, end_tick: int | None) -> None:
        """Realtime, waking only when something must happen on time.

        Tick n (the step that brings the count to n) is due n - 1 ticks after the start.
        The loop sleeps until the next tick that publishes a RobotState, or until the
        transport has input; then it runs every tick that has come due (a burst of up to
        one state period, 4-5 ticks at 240 Hz / 50 Hz), and dispatches the input after
        them, so a command acts from the first tick due after it arrived. After a command
        it wakes for the next tick: the command-to-actuation delay stays at most one tick.
        Physics, commands and states happen at the same sim times and the states leave at
        the same wall times as when waking for every tick, with about 50 wake-ups a
        second instead of 240 (each costs a cold cache; bench/sim_rtf.py)."""
        start, start_tick = time.monotonic(), self.world.tick
        dt = self.dt
        while self._running(end_tick):
            now = time.monotonic()
            while self._running(end_tick) and start + (self.world.tick - start_tick) * dt <= now:
                self.tick()
                if on_tick is not None:
                    on_tick()
                now = time.monotonic()
                if now - (start + (self.world.tick - start_tick) * dt) > 0.1:
                    self.stats.overruns += 1  # cannot keep up: re-anchor the clock
                    start, start_tick = now, self.world.tick
            if not self._running(end_tick):
                break
            if self._poll(0.0):
                wake_tick = self.world.tick + 1  # apply it on time
            else:
                wake_tick = self._state_tick()
                if end_tick is not None:
                    wake_tick = min(wake_tick, end_tick)
            self._wait(start + (wake_tick - 1 - start_tick) * dt - time.monotonic())

    def _run_every_tick(self, on_tick: Callable[[], None] | None, end_tick: int | None) -> None:
        """As fast as possible, or realtime waking for every tick (the GUI: smooth)."""
        start = time.monotonic()
        start_tick = self.world.tick
        while self._running(end_tick):
            self._poll(0.0)
            self.tick()
            if on_tick is not None:
                on_tick()
            if not self.config.realtime:
                continue
            deadline = start + (self.world.tick - start_tick) * self.dt
            while not self._stop and (remaining := deadline - time.monotonic()) > 0:
                self._poll(remaining)
            if time.monotonic() - deadline > 0.1:
                self.stats.overruns += 1
                start, start_tick = time.monotonic(), self.world.tick

    def run_for(self, seconds: float) -> None:
        """Step `seconds` of sim time as fast as possible, dispatching between ticks."""
        for _ in range(round(seconds * self.config.physics_hz)):
            self._poll(0.0)
            self.tick()

    def close(self) -> None:
        if self.view is not None:
            self.view.close()
        self.world.close()
