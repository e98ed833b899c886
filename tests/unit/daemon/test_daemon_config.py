"""Config layering (file -> env -> flags) and validation errors that name the key."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from gesture_teleop.daemon.commands import run as run_command
from gesture_teleop.daemon.config import (
    ConfigError,
    DaemonConfig,
    env_layer,
    load_config,
    parse_override,
)

REPO = Path(__file__).resolve().parents[3]


def flags(*argv: str):
    parser = argparse.ArgumentParser()
    run_command.add_arguments(parser)
    args = parser.parse_args(list(argv))
    return args.config, run_command.flag_layer(args)


def test_defaults_without_any_file() -> None:
    config = load_config(None, {}, environ={})
    assert config == DaemonConfig()
    assert config.transport.name == "lcm"
    assert config.loop.command_rate_hz == 30.0
    assert config.preview.port == 0 and config.preview.bind == "127.0.0.1"


def test_file_then_env_then_flags(tmp_path: Path) -> None:
    path = tmp_path / "daemon.toml"
    path.write_text(
        '[loop]\ncommand_rate_hz = 20\nheartbeat_rate_hz = 2\n[policy]\nprofile = "stretch"\n'
        '[policy.overrides]\nbase = { v_max = 0.3 }\n[source]\nspec = "camera:1"\n'
    )
    environ = {
        "GESTURE_TELEOP_LOOP_COMMAND_RATE_HZ": "25",
        "GESTURE_TELEOP_SOURCE_SPEC": "/dev/video2",
        "GESTURE_TELEOP_POLICY_OVERRIDES": "{base = {omega_max = 1.0}}",
        "GESTURE_TELEOP_MODELS_DIR": "/not/config",  # read by the model cache, not a section
    }
    config_path, layer = flags("--config", str(path), "--source", "trace.jsonl", "--mirror")
    config = load_config(config_path, layer, environ)
    assert config.loop.command_rate_hz == 25.0  # env beats file
    assert config.loop.heartbeat_rate_hz == 2.0  # file beats default
    assert config.source.spec == "trace.jsonl"  # flag beats env
    assert config.perception.mirror is True
    assert config.perception.hand_tracker == "parallel"  # the default
    _, layer = flags("--hand-tracker", "single")
    assert load_config(None, layer, {}).perception.hand_tracker == "single"
    assert config.policy.profile == "stretch"
    assert config.policy.overrides == {"base": {"v_max": 0.3, "omega_max": 1.0}}
    assert config.path == str(path)


def test_gain_flags_merge_into_overrides(tmp_path: Path) -> None:
    _, layer = flags("--gain", "base.v_max=0.5", "--gain", "base.deadzone=0.02", "--gain", "x=on")
    config = load_config(None, layer, {})
    assert config.policy.overrides == {"base": {"v_max": 0.5, "deadzone": 0.02}, "x": "on"}
    assert parse_override("arm.start=[0.0, 0.1]") == {"arm": {"start": [0.0, 0.1]}}


def test_transport_flags_map_to_open_transport_options() -> None:
    _, layer = flags("--transport", "can", "--can-interface", "virtual", "--can-channel", "vc0")
    config = load_config(None, layer, {})
    assert config.transport_options() == {"interface": "virtual", "channel": "vc0"}
    _, layer = flags("--lcm-url", "memq://", "--channel-prefix", "R1_")
    config = load_config(None, layer, {})
    assert config.transport_options() == {"url": "memq://", "channel_prefix": "R1_"}


@pytest.mark.parametrize(
    ("environ", "key", "origin"),
    [
        ({"GESTURE_TELEOP_LOOP_COMMAND_RATE_HZ": "fast"}, "loop.command_rate_hz", "env"),
        ({"GESTURE_TELEOP_LOOP_COMMAND_RATE_HZ": "-5"}, "loop.command_rate_hz", "env"),
        ({"GESTURE_TELEOP_LOOP_COMMAND_RATE_HZ": "nan"}, "loop.command_rate_hz", "env"),
        ({"GESTURE_TELEOP_TRANSPORT_NAME": "zmq"}, "transport.name", "env"),
        ({"GESTURE_TELEOP_PREVIEW_PORT": "70000"}, "preview.port", "env"),
        ({"GESTURE_TELEOP_SOURCE_RECONNECT_MAX_S": "10"}, "source.reconnect_max_s", "env"),
        ({"GESTURE_TELEOP_PERCEPTION_MIRROR": "maybe"}, "perception.mirror", "env"),
        ({"GESTURE_TELEOP_PERCEPTION_HAND_TRACKER": "fast"}, "perception.hand_tracker", "env"),
        ({"GESTURE_TELEOP_LOOP_RATE": "30"}, "loop.rate", "env"),
    ],
)
def test_bad_env_value_names_key_and_origin(environ: dict, key: str, origin: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(None, {}, environ)
    assert info.value.key == key
    assert origin in info.value.origin
    message = str(info.value)
    assert "\n" not in message and key in message


def test_bad_file_values(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[loop]\nheartbeat_rate_hz = 0\n")
    with pytest.raises(ConfigError, match=r"loop.heartbeat_rate_hz \(from .*bad.toml\)"):
        load_config(str(path), {}, {})
    path.write_text("[cameras]\nx = 1\n")
    with pytest.raises(ConfigError, match="unknown section"):
        load_config(str(path), {}, {})
    path.write_text("[loop\n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(str(path), {}, {})
    with pytest.raises(ConfigError, match="file not found"):
        load_config(str(tmp_path / "missing.toml"), {}, {})


def test_bad_flag_value_names_the_flag() -> None:
    _, layer = flags("--command-rate", "0")
    with pytest.raises(ConfigError) as info:
        load_config(None, layer, {})
    assert info.value.key == "loop.command_rate_hz"
    assert info.value.origin == "flag --command-rate"


def test_env_config_path_and_shipped_example(tmp_path: Path) -> None:
    example = REPO / "deploy" / "daemon.toml"
    config = load_config(None, {}, {"GESTURE_TELEOP_CONFIG": str(example)})
    assert config.path == str(example)
    assert config.transport.name == "lcm"
    assert config.preview.bind == "127.0.0.1"


def test_env_layer_ignores_non_config_variables() -> None:
    layer = env_layer({"GESTURE_TELEOP_DATA": "/srv/data", "PATH": "/bin"})
    assert layer == {}


def test_check_config_validates_profile_gains(capsys) -> None:
    from gesture_teleop.daemon.service import check_config

    _, layer = flags("--profile", "stretch", "--gain", "base.v_max=0.3")
    assert check_config(None, layer) == 0
    _, layer = flags("--gain", "base.v_max=-1")
    assert check_config(None, layer) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "policy.overrides.base.v_max" in err


def test_zenoh_settings_from_file_env_and_flags(tmp_path: Path) -> None:
    path = tmp_path / "d.toml"
    path.write_text(
        '[transport]\nname = "zenoh"\nrobot_name = "husky-1"\nzenoh_mode = "client"\n'
        'zenoh_connect = ["tls/router.example:7447", "tls/backup.example:7447"]\n'
    )
    config = load_config(str(path), {}, {})
    assert config.transport_options() == {
        "robot_name": "husky-1",
        "mode": "client",
        "connect": ("tls/router.example:7447", "tls/backup.example:7447"),
        "listen": (),
        "config_file": None,
    }
    env = {"GESTURE_TELEOP_TRANSPORT_ZENOH_CONNECT": "tcp/10.0.0.2:7447, tcp/10.0.0.3:7447"}
    config = load_config(str(path), {}, env)
    assert config.transport.zenoh_connect == ("tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447")
    _, layer = flags("--transport", "zenoh", "--zenoh-connect", "tcp/a:1", "--robot-name", "r9")
    config = load_config(None, layer, {})
    assert config.transport_options()["connect"] == ("tcp/a:1",)
    assert config.transport_options()["robot_name"] == "r9"


@pytest.mark.parametrize(
    ("environ", "key"),
    [
        ({"GESTURE_TELEOP_TRANSPORT_ZENOH_CONNECT": "10.0.0.2:7447"}, "transport.zenoh_connect"),
        ({"GESTURE_TELEOP_TRANSPORT_ROBOT_NAME": "r/1"}, "transport.robot_name"),
        ({"GESTURE_TELEOP_TRANSPORT_ZENOH_MODE": "router"}, "transport.zenoh_mode"),
        ({"GESTURE_TELEOP_TRANSPORT_ZENOH_CONFIG": "/nonexistent.json5"}, "transport.zenoh_config"),
    ],
)
def test_bad_zenoh_settings_name_the_key(environ: dict, key: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(None, {}, {"GESTURE_TELEOP_TRANSPORT_NAME": "zenoh", **environ})
    assert info.value.key == key and "\n" not in str(info.value)


def test_camera_facing_and_preset_settings(capsys) -> None:
    from gesture_teleop.daemon.pipeline import operator_frame
    from gesture_teleop.daemon.service import check_config

    config = load_config(None, {}, {})
    assert config.camera.facing == "operator"  # a webcam in front of the operator
    assert operator_frame(config).flip_x
    _, layer = flags("--camera-facing", "scene", "--mirror")
    config = load_config(None, layer, {})
    assert config.camera.facing == "scene" and operator_frame(config).flip_x  # scene + mirror
    config = load_config(None, {}, {"GESTURE_TELEOP_CAMERA_FACING": "scene"})
    assert not operator_frame(config).flip_x
    with pytest.raises(ConfigError) as info:
        load_config(None, {}, {"GESTURE_TELEOP_CAMERA_FACING": "sideways"})
    assert info.value.key == "camera.facing"
    _, layer = flags("--preset", "paper", "--profile", "kinova_rh8d")
    assert check_config(None, layer) == 0
    _, layer = flags("--preset", "upside_down")
    assert check_config(None, layer) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "policy.preset" in err and "natural, paper" in err
