"""Config values that decide safety are bounded, and whatever a config file holds is a
ConfigError naming the key, never a crash (issue 12 §5)."""

from __future__ import annotations

from pathlib import Path

import pytest
from gesture_teleop.common.errors import UsageError
from gesture_teleop.daemon.config import (
    ConfigError,
    LoopConfig,
    PreviewConfig,
    TransportConfig,
    build_config,
    env_layer,
    file_layer,
    load_config,
    parse_override,
)


def test_frame_timeout_is_at_most_1s() -> None:
    assert LoopConfig(frame_timeout_s=1.0).frame_timeout_s == 1.0
    for value in (1.01, 100000.0):
        with pytest.raises(ConfigError, match=r"loop\.frame_timeout_s.*<= 1\.0 s"):
            LoopConfig(frame_timeout_s=value)


@pytest.mark.parametrize(
    "url",
    [
        "udpm://239.255.76.67:7667?ttl=0",
        "udpm://239.255.76.67:7667",
        "udpm://",
        "udpm://239.1.2.3:7000?ttl=1&recv_buf_size=2097152",
        "mpudpm://239.255.76.67:7667?nports=4",
        "file:///tmp/x.lcmlog?mode=w",
        "file:///tmp/x.lcmlog",
        "memq://",
        "tcpq://127.0.0.1:7700",
    ],
)
def test_good_lcm_urls_pass(url: str) -> None:
    assert TransportConfig(lcm_url=url).lcm_url == url


@pytest.mark.parametrize(
    "url",
    [
        "bogus://nothing",
        "239.255.76.67:7667",
        "udpm://10.0.0.1:7667",  # not multicast
        "udpm://239.255.76.67",  # no port
        "udpm://239.255.76.67:99999",
        "udpm://239.255.76.67:7667?ttl=300",
        "udpm://239.255.76.67:7667?ttl=zero",
        "udpm://239.255.76.67:7667?color=red",
        "udpm://nonsense.invalid:7667",
        "file://",
        "file:///tmp/x?mode=rw",
        "udpm://239.255.76.67:7667?ttl=0 ",
    ],
)
def test_bad_lcm_urls_are_refused_naming_the_key(url: str) -> None:
    with pytest.raises(ConfigError, match=r"transport\.lcm_url"):
        TransportConfig(lcm_url=url)


def test_the_can_interface_must_be_one_python_can_knows() -> None:
    assert TransportConfig(name="can", can_interface="udp_multicast").can_interface
    with pytest.raises(ConfigError, match=r"transport\.can_interface.*'nope'"):
        TransportConfig(name="can", can_interface="nope")
    TransportConfig(name="lcm", can_interface="nope")  # not used by an LCM config


def test_a_bad_lcm_url_in_the_file_names_key_and_file(tmp_path: Path) -> None:
    path = tmp_path / "daemon.toml"
    path.write_text('[transport]\nlcm_url = "bogus://nothing"\n')
    with pytest.raises(ConfigError) as caught:
        load_config(str(path), environ={})
    assert caught.value.key == "transport.lcm_url" and caught.value.origin == str(path)


@pytest.mark.parametrize(
    "content",
    [
        b"\xff\xfe[\x00l\x00o\x00o\x00p\x00]\x00",  # UTF-16
        b"[loop]\ncommand_rate_hz = 30 # caf\xe9\n",  # Latin-1
        b"[loop\n",
        b"a = " + b"[" * 5000 + b"]" * 5000 + b"\n",  # tomllib recurses per level
        b"[loop]\ncommand_rate_hz = 1e999\n",
        b"[loop]\nstop_repeats = 1e999\n",
        b"[preview]\nallowed_hosts = [1, 2]\n",
        b"x" * (2 << 20),
    ],
    ids=["utf16", "latin1", "bad toml", "deep", "inf", "int inf", "hosts", "huge"],
)
def test_whatever_a_file_holds_is_a_config_error(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "daemon.toml"
    path.write_bytes(content)
    with pytest.raises(ConfigError) as caught:
        build_config(file_layer(path))
    assert isinstance(caught.value, UsageError)
    assert "\n" not in str(caught.value)


def test_gain_without_equals_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match=r"expected KEY=VALUE") as caught:
        parse_override("base.v_max")
    assert "--gain base.v_max" in str(caught.value)


def test_preview_allowed_hosts_from_file_and_env(tmp_path: Path) -> None:
    path = tmp_path / "daemon.toml"
    path.write_text('[preview]\nallowed_hosts = ["robot-edge.local", "10.0.0.5"]\n')
    assert build_config(file_layer(path)).preview.allowed_hosts == ("robot-edge.local", "10.0.0.5")
    env = {"GESTURE_TELEOP_PREVIEW_ALLOWED_HOSTS": "a.local, b.local"}
    assert build_config(env_layer(env)).preview.allowed_hosts == ("a.local", "b.local")
    for bad in ("evil.com/x", "a b", "user@host"):
        with pytest.raises(ConfigError, match=r"preview\.allowed_hosts"):
            PreviewConfig(allowed_hosts=(bad,))
    with pytest.raises(ConfigError, match=r"preview\.max_clients"):
        PreviewConfig(max_clients=0)
    with pytest.raises(ConfigError, match=r"preview\.client_timeout_s"):
        PreviewConfig(client_timeout_s=3600)
