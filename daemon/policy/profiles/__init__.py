"""Teleop profiles: one TOML file (gains, limits, thresholds) + one config dataclass each.

The registry (common/registry.py) maps a profile name to its config dataclass, imported
only when that profile is loaded; the TOML's ``profile`` key names it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

from gesture_teleop.common.registry import Registry
from gesture_teleop.daemon.policy.base import TeleopPolicy

PROFILE_DIR = Path(__file__).resolve().parent


class ProfileConfig(Protocol):
    """What a registered profile config is: a validated dataclass (common/config.py
    ``from_dict`` fills it from the TOML) whose ``.build()`` is the profile's policy."""

    def build(self) -> TeleopPolicy: ...


#: profile name -> its config dataclass.
PROFILES: Registry[ProfileConfig] = Registry(
    "profile",
    {
        "husky_vx300": "gesture_teleop.daemon.policy.profiles.husky_vx300:HuskyVx300Config",
        "kinova_rh8d": "gesture_teleop.daemon.policy.profiles.kinova:KinovaConfig",
        "kinova_softhand": "gesture_teleop.daemon.policy.profiles.kinova:KinovaConfig",
        "stretch": "gesture_teleop.daemon.policy.profiles.stretch:StretchConfig",
    },
)
