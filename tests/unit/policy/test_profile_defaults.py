"""Each profile TOML (daemon/policy/profiles/<name>.toml) restates its config dataclass's
defaults, as the documented list of what a user can tune: this pins the two equal, so a
default changed in one place and not the other fails here, naming the key."""

from __future__ import annotations

import dataclasses
import tomllib
from typing import Any

import pytest
from gesture_teleop.daemon.policy import available_profiles, load_profile_config, profile_path
from gesture_teleop.daemon.policy.profiles import PROFILES
from gesture_teleop.daemon.policy.profiles.kinova import KinovaToolConfig

# what a TOML states on purpose beyond its dataclass's defaults (one dataclass, two hands:
# the SoftHand has no wrist joints and its own geometry beyond the flange)
SOFTHAND_TOOL = KinovaToolConfig(
    wrist_offset=0.03, wrist_joints=False, tool_point=(0.06, 0.0, 0.175)
)
IDENTITY: dict[str, dict[str, Any]] = {
    "kinova_softhand": {"profile": "kinova_softhand", "hand": "softhand", "tool": SOFTHAND_TOOL},
}


def _differences(ours: Any, default: Any, path: str = "") -> list[str]:
    if dataclasses.is_dataclass(ours) and type(ours) is type(default):
        found: list[str] = []
        for f in dataclasses.fields(ours):
            key = f"{path}.{f.name}".lstrip(".")
            found += _differences(getattr(ours, f.name), getattr(default, f.name), key)
        return found
    return [] if ours == default else [f"{path}: TOML {ours!r}, dataclass {default!r}"]


@pytest.mark.parametrize("name", available_profiles())
def test_the_profile_toml_states_the_dataclass_defaults(name: str) -> None:
    config = load_profile_config(name)
    default = dataclasses.replace(PROFILES.load(name)(), **IDENTITY.get(name, {}))
    assert _differences(config, default) == []


def test_a_changed_value_is_found_by_its_key() -> None:
    stated = tomllib.loads(profile_path("husky_vx300").read_text())
    table = next(key for key, value in stated.items() if isinstance(value, dict))
    field = next(k for k, v in stated[table].items() if isinstance(v, float))
    changed = load_profile_config("husky_vx300", {table: {field: stated[table][field] + 1.0}})
    found = _differences(changed, PROFILES.load("husky_vx300")())
    assert len(found) == 1 and found[0].startswith(f"{table}.{field}: TOML "), found
