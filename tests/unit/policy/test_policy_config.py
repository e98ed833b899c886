"""Profiles load from their documented TOML files; bad values fail naming the key."""

from __future__ import annotations

import pytest
from gesture_teleop.daemon.policy import (
    ConfigError,
    available_profiles,
    build_policy,
    load_profile_config,
    profile_path,
)
from gesture_teleop.daemon.policy.base import TeleopPolicy
from gesture_teleop.protocol.messages import ProfileId


def test_every_profile_builds_from_its_toml():
    assert available_profiles() == ["husky_vx300", "kinova_rh8d", "kinova_softhand", "stretch"]
    ids = {}
    for name in available_profiles():
        assert profile_path(name).is_file()
        policy = build_policy(name)
        assert isinstance(policy, TeleopPolicy)
        ids[name] = policy.profile_id
    assert ids["kinova_softhand"] == ProfileId.KINOVA_SOFTHAND
    assert build_policy("stretch").needs_pose and not build_policy("husky_vx300").needs_pose


def test_overrides_nested_and_dotted(tmp_path):
    config = load_profile_config("husky_vx300", {"base.v_max": 0.5, "arm": {"ee_speed": 0.1}})
    assert config.base.v_max == 0.5 and config.arm.ee_speed == 0.1
    assert config.base.gain_v == 4.0  # untouched values stay
    copy = tmp_path / "mine.toml"
    copy.write_text(profile_path("stretch").read_text().replace("dwell_s = 2.0", "dwell_s = 1.5"))
    assert load_profile_config(copy).menu.dwell_s == 1.5


@pytest.mark.parametrize(
    ("profile", "overrides", "key"),
    [
        ("husky_vx300", {"base.v_max": -1.0}, "base.v_max"),
        ("husky_vx300", {"base.v_max": "fast"}, "base.v_max"),
        ("husky_vx300", {"arm.start": [0.0, 3.0, 0.0, 0.0, 0.0]}, "arm.start[1]"),
        ("husky_vx300", {"kinematics.joint_lower": [0.0] * 4}, "kinematics.joint_lower"),
        ("kinova_rh8d", {"arm.ee_home": [0.9, 0.0, 0.3]}, "arm.ee_home[0]"),
        ("kinova_rh8d", {"calibration.fist": [1.0, 0.6, 4.0, 4.0, 4.0]}, "calibration.fist[0]"),
        ("kinova_rh8d", {"fingers.bogus": 1}, "fingers.bogus"),
        ("kinova_rh8d", {"engage_gesture": "Wave"}, "engage_gesture"),
        ("stretch", {"menu.buttons.continue": [0.9, 0.8, 0.7, 0.9]}, "menu.buttons.continue"),
        ("stretch", {"gripper.open_above": 0.1}, "gripper.open_above"),
        ("stretch", {"safety.estop.hands": "three"}, "safety.estop.hands"),
        ("stretch", {"safety.dt_max": 0.0}, "safety.dt_max"),
        ("husky_vx300", {"base.sign_omega": 2}, "base.sign_omega"),
        ("stretch", {"base.sign_v": 0}, "base.sign_v"),
        ("kinova_rh8d", {"arm.axis_map.x": "second.sideways"}, "arm.axis_map.x"),
        ("kinova_rh8d", {"arm.axis_map.y": "second.up"}, "arm.axis_map.y"),  # x has it
        ("kinova_rh8d", {"arm.axis_map": {"w": "none"}}, "arm.axis_map"),
        ("kinova_softhand", {"arm.gain": [1.0, -1.0, 1.0]}, "arm.gain[1]"),
        ("husky_vx300", {"safety.engage.settle_frames": 0}, "safety.engage.settle_frames"),
        ("stretch", {"safety.engage.settle_radius": 0.0}, "safety.engage.settle_radius"),
        ("husky_vx300", {"preset": "nope"}, "preset"),
    ],
)
def test_bad_values_name_their_key(profile, overrides, key):
    with pytest.raises(ConfigError) as info:
        build_policy(profile, overrides)
    assert info.value.key == key
    assert str(info.value).startswith(f"config error: {key}:")


def test_unknown_profile_and_missing_file():
    with pytest.raises(ConfigError, match="unknown profile 'nope'"):
        build_policy("nope")
    with pytest.raises(ConfigError, match="not found"):
        build_policy("/nonexistent/profile.toml")


def test_calibration_file_replaces_the_calibration(tmp_path):
    path = tmp_path / "cal.toml"
    path.write_text("[calibration]\nopen = [0.9, 0.4, 0.4, 0.4, 0.4]\nfist = [2, 3, 3, 3, 3]\n")
    config = load_profile_config("kinova_softhand", {"calibration_file": str(path)})
    assert config.calibration.open == (0.9, 0.4, 0.4, 0.4, 0.4)
    assert config.calibration.fist == (2.0, 3.0, 3.0, 3.0, 3.0)
    (tmp_path / "bad.toml").write_text("[other]\n")
    with pytest.raises(ConfigError, match="calibration_file"):
        build_policy("kinova_rh8d", {"calibration_file": str(tmp_path / "bad.toml")})


def test_presets_apply_beneath_the_overrides():
    natural = load_profile_config("husky_vx300")
    paper = load_profile_config("husky_vx300", {"preset": "paper"})
    assert (natural.base.sign_omega, paper.base.sign_omega) == (1, -1)
    assert (natural.arm.waist_gain, paper.arm.waist_gain) == (-3.0, 3.0)
    mixed = load_profile_config("husky_vx300", {"preset": "paper", "base.sign_omega": 1})
    assert mixed.base.sign_omega == 1 and mixed.arm.waist_gain == 3.0  # an override wins
    kinova = load_profile_config("kinova_softhand", {"preset": "paper"}).arm.axis_map
    assert kinova == {"x": "primary.up", "y": "second.right", "z": "-primary.right"}
    assert load_profile_config("stretch", {"preset": "natural"}) == load_profile_config("stretch")
