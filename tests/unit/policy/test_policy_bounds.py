"""Safety-relevant profile values are bounded at validation (issue 12 §5): velocity limits
by the robot's own limits and by what the wire carries, every gain finite. A value the
wire cannot carry is refused when the config is read, not dropped at publish time."""

from __future__ import annotations

import math

import pytest
from gesture_teleop.common.config import read_toml
from gesture_teleop.daemon.policy import (
    ConfigError,
    available_profiles,
    build_policy,
    profile_path,
)
from gesture_teleop.daemon.policy.profiles import husky_vx300, kinova, stretch
from gesture_teleop.protocol.validation import ANGULAR_SPEED, LINEAR_SPEED


@pytest.mark.parametrize(
    ("profile", "key", "value", "limit"),
    [
        ("husky_vx300", "base.v_max", 1e6, "1"),  # the issue: silently dropped at publish
        ("husky_vx300", "base.v_max", 1.01, "1"),
        ("husky_vx300", "base.omega_max", 2.5, "2"),
        ("stretch", "base.v_max", 0.31, "0.3"),
        ("stretch", "base.omega_max", 20.0, "1"),
        ("husky_vx300", "arm.joint_speed", 4.0, "3.14"),
        ("stretch", "lift.speed", 0.2, "0.15"),
        ("stretch", "extension.speed", 0.5, "0.3"),
        ("kinova_rh8d", "arm.ee_speed", 0.6, "0.5"),
        ("kinova_softhand", "arm.ee_speed", 0.9, "0.5"),
    ],
)
def test_velocity_limits_beyond_the_robot_are_refused(profile, key, value, limit) -> None:
    with pytest.raises(ConfigError) as caught:
        build_policy(profile, {key: value})
    assert caught.value.key == key and f"<= {limit}" in caught.value.message


@pytest.mark.parametrize(
    ("profile", "key", "value"),
    [
        ("husky_vx300", "kinematics.joint_upper", [3.14, 1.2, 1.6, 2.2, 4.0]),
        ("stretch", "lift.upper", 5.0),
        ("kinova_rh8d", "arm.workspace_max", [0.7, 0.35, 4.0]),
        ("kinova_rh8d", "fingers.wrist_yaw_limit", 4.0),
    ],
)
def test_targets_the_wire_cannot_carry_are_refused(profile, key, value) -> None:
    with pytest.raises(ConfigError) as caught:
        build_policy(profile, {key: value})
    assert caught.value.key.startswith(key)


def test_the_robot_limits_are_the_endpoints_and_within_the_wire() -> None:
    """The daemon cannot import the endpoint (PyBullet); the test keeps the two in step."""
    from gesture_teleop.sim_endpoint.robots.husky_vx300.config import HuskyVX300Config
    from gesture_teleop.sim_endpoint.robots.kinova_gen3.config import KinovaGen3Config
    from gesture_teleop.sim_endpoint.robots.stretch.config import StretchConfig

    husky, st = HuskyVX300Config(), StretchConfig()
    assert husky_vx300.HuskyBaseConfig.robot_v_max == husky.max_v
    assert husky_vx300.HuskyBaseConfig.robot_omega_max == husky.max_omega
    assert stretch.StretchBaseConfig.robot_v_max == st.max_v
    assert stretch.StretchBaseConfig.robot_omega_max == st.max_omega
    assert stretch.LiftConfig.robot_speed == st.lift_speed
    assert stretch.ExtensionConfig.robot_speed == st.arm_speed
    joints = {j.name: j for j in husky.spec().arm}
    assert all(j.max_velocity == husky_vx300.VX300_JOINT_SPEED for j in joints.values())
    gen3 = KinovaGen3Config()
    with pytest.raises(ValueError):  # the endpoint refuses a tool speed above the Gen3's
        type(gen3)(cartesian_speed=kinova.GEN3_TOOL_SPEED + 0.01)
    for config in (husky_vx300.HuskyBaseConfig, stretch.StretchBaseConfig):
        assert config.robot_v_max <= LINEAR_SPEED[1]
        assert config.robot_omega_max <= ANGULAR_SPEED[1]


def test_the_shipped_limits_are_within_the_bounds() -> None:
    for name in available_profiles():
        build_policy(name)  # no shipped value is refused by the new bounds
    assert build_policy("husky_vx300", {"base.v_max": 1.0}).config.base.v_max == 1.0
    with pytest.raises(ConfigError, match=r"base\.v_max"):  # positive-only stays as it was
        build_policy("husky_vx300", {"base.v_max": -0.5})


def number_keys(table: dict, prefix: str = "") -> list[str]:
    keys = []
    for key, value in table.items():
        full = f"{prefix}{key}"
        if isinstance(value, dict):
            keys += number_keys(value, f"{full}.")
        elif isinstance(value, float):
            keys.append(full)
    return keys


@pytest.mark.parametrize("profile", ["husky_vx300", "kinova_rh8d", "kinova_softhand", "stretch"])
@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan], ids=["inf", "-inf", "nan"])
def test_every_gain_and_limit_must_be_finite(profile: str, bad: float) -> None:
    # presets ([presets.NAME]) are not overrides: their values are checked when chosen
    table = read_toml(profile_path(profile))
    keys = [key for key in number_keys(table) if not key.startswith("presets.")]
    assert len(keys) >= 6  # the scan found the profile's scalar gains and limits
    for preset in table.get("presets", {}):
        build_policy(profile, {"preset": preset})
    for key in keys:
        with pytest.raises(ConfigError) as caught:
            build_policy(profile, {key: bad})
        assert caught.value.key == key, key
