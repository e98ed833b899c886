"""Teleop policies: observation (+ time) in, protocol commands out.

    policy = build_policy("husky_vx300", overrides={"base.v_max": 0.5})
    commands = policy.step(observation)      # every frame, hand or no hand
    commands = policy.stop(t)                # no observation (camera fault, shutdown)
    commands = policy.engage_estop(t, reason) / policy.reset_estop(t)

``profile`` is a built-in name (``available_profiles()``) or a path to a TOML file.
Bad values raise :class:`ConfigError` naming the key.

A profile TOML may define named presets (``[presets.NAME]``: dotted overrides, e.g. the
``paper`` mapping of each seed); ``preset = "NAME"`` (in the TOML or the overrides) applies
one beneath the overrides. ``natural`` is the TOML as written.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gesture_teleop.common.config import ConfigError, from_dict, merge, read_toml
from gesture_teleop.daemon.policy.base import Commands, TeleopPolicy
from gesture_teleop.daemon.policy.profiles import PROFILE_DIR, PROFILES

NATURAL = "natural"  # the preset that is the profile TOML as written

__all__ = [
    "Commands",
    "ConfigError",
    "TeleopPolicy",
    "available_profiles",
    "build_policy",
    "load_profile_config",
    "profile_path",
    "with_preset",
]


def available_profiles() -> list[str]:
    """Names of the built-in profiles (each has daemon/policy/profiles/<name>.toml)."""
    return sorted(PROFILES)


def profile_path(profile: str | Path) -> Path:
    """The TOML file of a built-in profile name, or ``profile`` itself if it is a path."""
    text = str(profile)
    if text in PROFILES:
        return PROFILE_DIR / f"{text}.toml"
    path = Path(profile)
    if path.suffix == ".toml" or path.exists():
        return path
    raise ConfigError(
        "profile", f"unknown profile {text!r} (available: {', '.join(available_profiles())})"
    )


def load_profile_config(profile: str | Path, overrides: Mapping[str, Any] | None = None) -> Any:
    """The validated config dataclass of a profile, with overrides applied.

    A ``calibration_file`` key (top level, in the TOML or the overrides) names a TOML file
    whose ``[calibration]`` table (written by ``gesture-daemon calibrate``) replaces the
    profile's calibration.
    """
    data = with_preset(read_toml(profile_path(profile), "profile"), overrides)
    name = data.get("profile")
    if not isinstance(name, str) or name not in PROFILES:
        raise ConfigError("profile", f"must name one of {available_profiles()}, got {name!r}")
    calibration_file = data.pop("calibration_file", None)
    if calibration_file:
        calibration = read_toml(calibration_file, "calibration_file").get("calibration")
        if not isinstance(calibration, dict):
            raise ConfigError("calibration_file", f"{calibration_file}: no [calibration] table")
        data["calibration"] = calibration
    return from_dict(PROFILES.load(name), data)


def with_preset(data: dict[str, Any], overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """The profile's data with its chosen preset, then ``overrides``, merged in."""
    presets = data.pop("presets", {})
    if not isinstance(presets, dict):
        raise ConfigError("presets", "must be a table of presets")
    overrides = dict(overrides or {})
    name = overrides.pop("preset", data.pop("preset", NATURAL))
    data.pop("preset", None)
    if not isinstance(name, str):
        raise ConfigError("preset", f"must be a preset name, got {name!r}")
    if name != NATURAL:
        if name not in presets:
            known = ", ".join([NATURAL, *presets])
            raise ConfigError("preset", f"unknown preset {name!r} (this profile has: {known})")
        data = merge(data, presets[name])
    return merge(data, overrides)


def build_policy(profile: str | Path, overrides: Mapping[str, Any] | None = None) -> TeleopPolicy:
    """Build the policy of ``profile`` (a name or a TOML path) with ``overrides`` applied."""
    return load_profile_config(profile, overrides).build()
