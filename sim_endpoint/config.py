"""The endpoint's run configuration (validated; the CLI builds it from flags)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from gesture_teleop.sim_endpoint.robots import ROBOTS
from gesture_teleop.sim_endpoint.scenes import DEFAULT_SCENE, SCENES

PHYSICS_HZ = 240  # the world's default step rate (sim_endpoint/world.py)
WATCHDOG_FEEDS = ("auto", "base", "any")
#: The longest the robot may act on its last command with none arriving (a larger value,
#: 1e9 say, would turn the watchdog off).
MAX_WATCHDOG_MS = 1000.0
WATCHDOG_STOPS = ("brake", "ramp")


@dataclass(frozen=True, slots=True)
class ViewConfig:
    rate_hz: float = 10.0  # 0: no view
    width: int = 320
    height: int = 240
    jpeg_quality: int = 70
    cpu_budget: float = 0.1  # fraction of one core the renderer may use

    def __post_init__(self) -> None:
        if not 0 <= self.rate_hz <= 60:
            raise ValueError(f"view rate must be in [0, 60] Hz, got {self.rate_hz}")
        if not (16 <= self.width <= 1920 and 16 <= self.height <= 1080):
            raise ValueError(f"view size {self.width}x{self.height}: 16x16 .. 1920x1080")
        if not 10 <= self.jpeg_quality <= 100:
            raise ValueError(f"view JPEG quality must be in 10..100, got {self.jpeg_quality}")
        if not 0 < self.cpu_budget <= 1:
            raise ValueError(f"view CPU budget must be in (0, 1], got {self.cpu_budget}")

    @property
    def enabled(self) -> bool:
        return self.rate_hz > 0


@dataclass(frozen=True)
class EndpointConfig:
    robot: str
    scene: str | None = None  # None: the robot's default scene
    realtime: bool = True  # False: as fast as possible (sim time only)
    gui: bool = False
    physics_hz: int = PHYSICS_HZ
    state_rate_hz: float = 50.0
    watchdog_ms: float = 250.0
    # Which valid commands refresh the watchdog: "base" (BaseVelocity only),
    # "any" (any command), "auto" (base for mobile robots, any for fixed arms).
    watchdog_feed: str = "auto"
    # What a tripped watchdog does to the base: "brake" (deadman: stop at once, so the base
    # is at rest within one tick of the timeout) or "ramp" (decelerate at the robot's
    # acceleration limit, as ros diff_drive_controller does on cmd_vel_timeout).
    watchdog_stop: str = "brake"
    snapshot_every_s: float | None = None  # sim seconds between automatic snapshots
    snapshot_dir: Path = Path("snapshots")
    duration_s: float | None = None  # sim seconds, None: until stopped
    # The robot's camera sent back to the operator (sim_endpoint/view.py); off unless asked
    # for (gesture-sim turns it on at 10 Hz by default).
    view: ViewConfig = field(default_factory=lambda: ViewConfig(rate_hz=0.0))

    def __post_init__(self) -> None:
        ROBOTS.check(self.robot)
        if self.scene is not None:
            SCENES.check(self.scene)
        if self.physics_hz < 60:
            raise ValueError(f"physics_hz must be >= 60, got {self.physics_hz}")
        if not 0 < self.state_rate_hz <= self.physics_hz:
            raise ValueError(f"state rate must be in (0, {self.physics_hz}] Hz")
        if not 0 < self.watchdog_ms <= MAX_WATCHDOG_MS:
            raise ValueError(
                f"watchdog_ms must be in (0, {MAX_WATCHDOG_MS:g}] ms, got {self.watchdog_ms:g}"
            )
        if self.watchdog_feed not in WATCHDOG_FEEDS:
            raise ValueError(f"watchdog_feed must be one of {WATCHDOG_FEEDS}")
        if self.watchdog_stop not in WATCHDOG_STOPS:
            raise ValueError(f"watchdog_stop must be one of {WATCHDOG_STOPS}")
        if self.snapshot_every_s is not None and not self.snapshot_every_s > 0:
            raise ValueError("snapshot_every_s must be > 0")
        if self.duration_s is not None and not self.duration_s > 0:
            raise ValueError("duration_s must be > 0")

    @property
    def scene_name(self) -> str:
        return self.scene or DEFAULT_SCENE.get(self.robot, "floor")
