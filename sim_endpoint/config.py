"""The endpoint's run configuration (validated; the CLI builds it from flags)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

from gesture_teleop.common.config import ConfigError, check
from gesture_teleop.common.registry import UnknownName
from gesture_teleop.sim_endpoint.robots import ROBOTS
from gesture_teleop.sim_endpoint.scenes import DEFAULT_SCENE, SCENES

__all__ = ["ConfigError", "EndpointConfig", "ViewConfig"]

PHYSICS_HZ = 240  # the world's default step rate (sim_endpoint/world.py)
# Which valid commands refresh the watchdog: "base" (BaseVelocity only),
# "any" (any command), "auto" (base for mobile robots, any for fixed arms).
WatchdogFeed = Literal["auto", "base", "any"]
# What a tripped watchdog does to the base: "brake" (deadman: stop at once, so the base
# is at rest within one tick of the timeout) or "ramp" (decelerate at the robot's
# acceleration limit, as ros diff_drive_controller does on cmd_vel_timeout).
WatchdogStop = Literal["brake", "ramp"]
WATCHDOG_FEEDS: tuple[WatchdogFeed, ...] = get_args(WatchdogFeed)
WATCHDOG_STOPS: tuple[WatchdogStop, ...] = get_args(WatchdogStop)
#: The longest the robot may act on its last command with none arriving (a larger value,
#: 1e9 say, would turn the watchdog off).
MAX_WATCHDOG_MS = 1000.0


@dataclass(frozen=True, slots=True)
class ViewConfig:
    rate_hz: float = 10.0  # 0: no view
    width: int = 320
    height: int = 240
    jpeg_quality: int = 70
    cpu_budget: float = 0.1  # fraction of one core the renderer may use

    def __post_init__(self) -> None:
        check(0 <= self.rate_hz <= 60, "rate_hz", f"must be in [0, 60] Hz, got {self.rate_hz}")
        size_ok = 16 <= self.width <= 1920 and 16 <= self.height <= 1080
        check(size_ok, "size", f"{self.width}x{self.height}: must be 16x16 .. 1920x1080")
        quality = self.jpeg_quality
        check(10 <= quality <= 100, "jpeg_quality", f"must be in 10..100, got {quality}")
        budget = self.cpu_budget
        check(0 < budget <= 1, "cpu_budget", f"must be in (0, 1] of a core, got {budget}")

    @property
    def enabled(self) -> bool:
        return self.rate_hz > 0


@dataclass(frozen=True)
class EndpointConfig:
    robot: str  # a registered robot (sim_endpoint/robots: ROBOTS)
    scene: str | None = None  # a registered scene; None: the robot's default scene
    realtime: bool = True  # False: as fast as possible (sim time only)
    gui: bool = False
    physics_hz: int = PHYSICS_HZ
    state_rate_hz: float = 50.0
    watchdog_ms: float = 250.0
    watchdog_feed: WatchdogFeed = "auto"
    watchdog_stop: WatchdogStop = "brake"
    snapshot_every_s: float | None = None  # sim seconds between automatic snapshots
    snapshot_dir: Path = Path("snapshots")
    duration_s: float | None = None  # sim seconds, None: until stopped
    # The robot's camera sent back to the operator (sim_endpoint/view.py); off unless asked
    # for (gesture-sim turns it on at 10 Hz by default).
    view: ViewConfig = field(default_factory=lambda: ViewConfig(rate_hz=0.0))

    def __post_init__(self) -> None:
        for key, registry, name in (("robot", ROBOTS, self.robot), ("scene", SCENES, self.scene)):
            try:
                if name is not None:
                    registry.check(name)
            except UnknownName as exc:
                raise ConfigError(key, str(exc)) from None
        check(self.physics_hz >= 60, "physics_hz", f"must be >= 60, got {self.physics_hz}")
        state_ok = 0 < self.state_rate_hz <= self.physics_hz
        check(state_ok, "state_rate_hz", f"must be in (0, {self.physics_hz}] Hz")
        check(
            0 < self.watchdog_ms <= MAX_WATCHDOG_MS,
            "watchdog_ms",
            f"must be in (0, {MAX_WATCHDOG_MS:g}] ms, got {self.watchdog_ms:g}",
        )
        every = self.snapshot_every_s
        check(every is None or every > 0, "snapshot_every_s", "must be > 0")
        check(self.duration_s is None or self.duration_s > 0, "duration_s", "must be > 0")

    @property
    def scene_name(self) -> str:
        return self.scene or DEFAULT_SCENE.get(self.robot, "floor")
