"""The one config loader (common/config.py) that the daemon, its profiles and the sim
endpoint share: coercion by the field types, unknown keys, key paths and sources."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import pytest
from gesture_teleop.common.config import (
    ConfigError,
    check,
    from_dict,
    merge,
    parse_assignment,
    read_toml,
)
from gesture_teleop.common.errors import UsageError


class Colour(enum.StrEnum):
    RED = "red"
    BLUE = "blue"


@dataclass(frozen=True)
class Inner:
    gain: float = 1.0
    mode: Literal["a", "b"] = "a"

    def __post_init__(self) -> None:
        check(self.gain <= 10, "gain", f"must be <= 10, got {self.gain}")


@dataclass(frozen=True)
class Rooted:
    """Names its keys from the root, as the daemon's sections do (``loop.x``)."""

    rate: float = 1.0

    def __post_init__(self) -> None:
        check(self.rate > 0, "rooted.rate", "must be > 0")


@dataclass(frozen=True)
class Outer:
    name: str = "x"
    hands: Literal[1, 2] = 2
    on: bool = False
    count: int = 3
    hosts: tuple[str, ...] = ()
    point: tuple[float, float] = (0.0, 0.0)
    limit: float | None = None
    path: Path = Path("out")
    colour: Colour = Colour.RED
    extra: dict[str, Any] = field(default_factory=dict)
    inner: Inner = field(default_factory=Inner)
    rooted: Rooted = field(default_factory=Rooted)


def test_values_are_coerced_by_the_field_types() -> None:
    data = {
        "hands": 1,
        "on": True,
        "count": 4,
        "hosts": ["a", "b"],
        "point": [1, 2.5],
        "limit": 3,
        "path": "/tmp/x",
        "colour": "blue",
        "extra": {"k": [1]},
        "inner": {"gain": 2, "mode": "b"},
    }
    config = from_dict(Outer, data)
    assert config.hands == 1 and config.on is True and config.count == 4
    assert config.hosts == ("a", "b") and config.point == (1.0, 2.5)
    assert config.limit == 3.0 and isinstance(config.limit, float)
    assert config.path == Path("/tmp/x") and config.colour is Colour.BLUE
    assert config.extra == {"k": [1]} and config.inner == Inner(gain=2.0, mode="b")
    assert from_dict(Outer, {}) == Outer()


def test_text_values_are_parsed_only_when_asked_for() -> None:
    """Environment variables and flags are text; a TOML file's values are typed."""
    text = {"hands": "1", "on": "yes", "count": "7", "hosts": "a, b,", "inner": {"gain": "2"}}
    config = from_dict(Outer, text, text=True)
    assert (config.hands, config.on, config.count, config.hosts) == (1, True, 7, ("a", "b"))
    assert config.inner.gain == 2.0
    with pytest.raises(ConfigError, match=r"^config error: count: must be an integer"):
        from_dict(Outer, {"count": "7"})
    with pytest.raises(ConfigError, match=r"on: must be true or false, got 'maybe'"):
        from_dict(Outer, {"on": "maybe"}, text=True)


@pytest.mark.parametrize(
    ("data", "key", "message"),
    [
        ({"hands": 3}, "hands", "must be one of [1, 2], got 3"),
        ({"inner": {"mode": "c"}}, "inner.mode", "must be one of ['a', 'b'], got 'c'"),
        ({"on": 1}, "on", "must be true or false"),
        ({"count": True}, "count", "must be an integer"),
        ({"count": 2.5}, "count", "must be an integer"),
        ({"inner": {"gain": float("inf")}}, "inner.gain", "must be finite"),
        ({"inner": {"gain": "1"}}, "inner.gain", "must be a number"),
        ({"hosts": ["a", 1]}, "hosts[1]", "must be a string"),
        ({"point": [1.0]}, "point", "must have 2 elements"),
        ({"colour": "green"}, "colour", "must be one of ['red', 'blue']"),
        ({"inner": 5}, "inner", "must be a table"),
        ({"inner": {"gain": 11}}, "inner.gain", "must be <= 10"),  # __post_init__, prefixed
        ({"rooted": {"rate": 0}}, "rooted.rate", "must be > 0"),  # already rooted: kept
        ({"inner": {"gian": 1}}, "inner.gian", "unknown key (known: gain, mode)"),
    ],
)
def test_every_bad_value_names_its_key_path(data: dict, key: str, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        from_dict(Outer, data)
    assert caught.value.key == key and message in caught.value.message
    assert str(caught.value).startswith(f"config error: {key}: ")
    assert isinstance(caught.value, UsageError) and isinstance(caught.value, ValueError)


def test_the_error_names_the_source_of_the_key_or_its_table() -> None:
    sources = {"inner": "file a.toml", "inner.gain": "flag --gain", "count": "env COUNT"}
    for data, source in (
        ({"inner": {"gain": 11}}, "flag --gain"),
        ({"inner": {"mode": "z"}}, "file a.toml"),  # the nearest table's source
        ({"count": "x"}, "env COUNT"),
        ({"hands": 5}, ""),  # none known
    ):
        with pytest.raises(ConfigError) as caught:
            from_dict(Outer, data, sources=sources)
        assert caught.value.source == source == caught.value.origin
        assert (f"(from {source})" in str(caught.value)) is bool(source)
    with pytest.raises(ConfigError) as caught:
        from_dict(Inner, {"gain": 20}, prefix="base", sources={"base": "profile 'x'"})
    assert (
        str(caught.value) == "config error: base.gain (from profile 'x'): must be <= 10, got 20.0"
    )


def test_overrides_merge_by_dotted_path() -> None:
    base = {"base": {"v_max": 1.0, "omega": 2.0}, "name": "x"}
    merged = merge(base, {"base.v_max": 0.5, "arm": {"start": [1]}})
    assert merged == {"base": {"v_max": 0.5, "omega": 2.0}, "name": "x", "arm": {"start": [1]}}
    assert base["base"]["v_max"] == 1.0  # a copy
    assert merge(merged, {"base": {"omega": 3.0}})["base"] == {"v_max": 0.5, "omega": 3.0}
    with pytest.raises(ConfigError, match=r"name\.x"):
        merge(base, {"name.x": 1})  # inside a string
    assert parse_assignment("a.b.c=0.5") == {"a": {"b": {"c": 0.5}}}
    assert parse_assignment("a=[1, 2]") == {"a": [1, 2]}
    assert parse_assignment("a = on") == {"a": "on"}  # a bare word is a string
    for bad in ("a", "=1", "a..b=1"):
        with pytest.raises(ConfigError, match=r"gains \(from flag\): expected KEY=VALUE"):
            parse_assignment(bad, "gains", "flag")


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "file not found"),
        (b"[a\n", "invalid TOML"),
        (b"a = 'caf\xe9'\n", "not UTF-8"),
        (b"a = " + b"[" * 5000 + b"]" * 5000, "invalid TOML"),
        (b"#" * (2 << 20), "larger than"),
    ],
)
def test_whatever_a_file_holds_is_one_config_error(
    tmp_path: Path, content: bytes | None, message: str
) -> None:
    path = tmp_path / "c.toml"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ConfigError, match=message) as caught:
        read_toml(path, "profile")
    assert caught.value.key == "profile" and "\n" not in str(caught.value)
    path.write_text("[t]\nx = 1\n")
    assert read_toml(path) == {"t": {"x": 1}}
    with pytest.raises(ConfigError, match="is a directory"):
        read_toml(tmp_path)


def test_the_daemon_and_the_endpoint_choose_from_one_set_of_names() -> None:
    """The Literal fields are the choices the CLIs offer and the registries hold."""
    from gesture_teleop.daemon.config import DaemonConfig, Facing, ZenohMode, load_config
    from gesture_teleop.daemon.perception.operator_frame import FACINGS
    from gesture_teleop.protocol.transports import TRANSPORTS, ZENOH_MODES
    from gesture_teleop.sim_endpoint import cli
    from gesture_teleop.sim_endpoint.config import WATCHDOG_FEEDS

    assert get_args(ZenohMode) == ("", *ZENOH_MODES) and get_args(Facing) == FACINGS
    layer = {"transport": {"name": ("inproc", "flag --transport")}}  # not a wire transport
    assert load_config(None, layer, {}).transport.name == "inproc"
    with pytest.raises(ConfigError, match=str(sorted(TRANSPORTS)).replace("[", r"\[")):
        load_config(None, {"transport": {"name": ("zmq", "flag --transport")}}, {})
    assert DaemonConfig().transport.name in TRANSPORTS

    parser = cli.build_parser()
    assert parser.parse_args(["--robot", "stretch"]).watchdog_feed in WATCHDOG_FEEDS
    for argv, key, flag in (
        (["--watchdog-ms", "nan"], "watchdog_ms", "--watchdog-ms"),
        (["--view-rate", "61"], "view.rate_hz", "--view-rate"),
        (["--view-size", "8x8"], "view.size", "--view-size"),
        (["--view-size", "big"], "view.size", "--view-size"),
    ):
        with pytest.raises(ConfigError) as caught:
            cli.endpoint_config(parser.parse_args(["--robot", "stretch", *argv]))
        assert caught.value.key == key and caught.value.source == f"flag {flag}", argv
