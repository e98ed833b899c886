"""The daemon's settings: validated dataclasses, layered file -> environment -> flags.

Sources, lowest priority first:

1. the built-in defaults below;
2. a TOML file: ``--config FILE``, else ``$GESTURE_TELEOP_CONFIG``, else
   ``/etc/gesture-teleop/daemon.toml`` when it exists (see ``deploy/daemon.toml``);
3. environment variables ``GESTURE_TELEOP_<SECTION>_<KEY>`` (for example
   ``GESTURE_TELEOP_LOOP_COMMAND_RATE_HZ=50``), parsed by the key's type;
4. command-line flags.

Every value is checked when the config is built. A bad value raises ``ConfigError``
naming the key and where it came from; the daemon prints it on one line and exits 2
before it opens the transport, so nothing is ever sent.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_type_hints

DEFAULT_CONFIG_PATH = Path("/etc/gesture-teleop/daemon.toml")
ENV_PREFIX = "GESTURE_TELEOP_"
CONFIG_ENV = "GESTURE_TELEOP_CONFIG"
TRANSPORTS = ("lcm", "can", "inproc")
LOG_LEVELS = ("debug", "info", "warning", "error")


class ConfigError(ValueError):
    """A bad setting. ``key`` is ``section.name``; ``origin`` says where the value came from."""

    def __init__(self, key: str, message: str, origin: str = "") -> None:
        self.key = key
        self.origin = origin
        self.message = message
        where = f" (from {origin})" if origin else ""
        super().__init__(f"config error: {key}{where}: {message}")


def _require(ok: bool, key: str, message: str) -> None:
    if not ok:
        raise ConfigError(key, message)


def _positive(value: float, key: str) -> None:
    _require(math.isfinite(value) and value > 0, key, f"must be a positive number, got {value!r}")


@dataclass(frozen=True, slots=True)
class TransportConfig:
    name: str = "lcm"
    lcm_url: str = ""  # empty: the protocol's default (host-local udpm, ttl=0)
    can_interface: str = "socketcan"
    can_channel: str = "can0"
    channel_prefix: str = ""  # empty: the protocol's default prefix

    def __post_init__(self) -> None:
        _require(self.name in TRANSPORTS, "transport.name", f"must be one of {TRANSPORTS}")


@dataclass(frozen=True, slots=True)
class SourceConfig:
    # camera:N | /dev/videoN | http(s)/rtsp URL | video file | image folder/glob | *.jsonl
    spec: str = "camera:0"
    width: int = 640
    height: int = 480
    fps: float = 30.0
    loop: bool = False  # replay a finite source forever (demos, soak tests)
    replay_speed: float = 1.0  # finite sources: 2.0 replays twice as fast as recorded
    reconnect_max_s: float = 2.0  # camera reconnect backoff cap

    def __post_init__(self) -> None:
        _require(bool(self.spec.strip()), "source.spec", "must not be empty")
        _require(self.width > 0, "source.width", "must be > 0")
        _require(self.height > 0, "source.height", "must be > 0")
        _positive(self.fps, "source.fps")
        _positive(self.reconnect_max_s, "source.reconnect_max_s")
        _positive(self.replay_speed, "source.replay_speed")
        _require(self.reconnect_max_s <= 2.0, "source.reconnect_max_s", "must be <= 2.0 s")


@dataclass(frozen=True, slots=True)
class PerceptionConfig:
    hand_model: str = ""  # empty: the model cache (fetched when missing)
    pose_model: str = ""
    models_dir: str = ""
    model_variant: str = "full"  # full | lite (the cached hand landmarker)
    fetch_models: bool = True  # fetch missing models from PyPI (see `gesture-daemon models`)
    mirror: bool = False  # True for a selfie (mirrored) camera image
    num_hands: int = 2
    # parallel: one landmarker per hand, all run concurrently on the whole frame
    # (daemon/perception/parallel_hands.py); single: MediaPipe's two-hand landmarker
    hand_tracker: str = "parallel"
    min_detection_confidence: float = 0.5
    min_presence_confidence: float = 0.5
    min_tracking_confidence: float = 0.5
    debounce_enter_frames: int = 2
    debounce_exit_frames: int = 3
    filter_min_cutoff: float = 1.0  # One Euro filter (Hz), see daemon/perception/filters.py
    filter_beta: float = 5.0
    filter_d_cutoff: float = 1.0
    # an enrolled operator's gesture weights ($XDG_DATA_HOME/gesture-teleop/operators/
    # NAME.npz, made by `gesture-daemon enrol NAME`); empty: the shipped weights
    operator: str = ""

    def __post_init__(self) -> None:
        if self.operator:
            from gesture_teleop.daemon.perception.classifier import OPERATOR_NAME

            _require(
                bool(OPERATOR_NAME.match(self.operator)),
                "perception.operator",
                "letters, digits, '.', '_' or '-' (max 64), starting with a letter or digit",
            )
        variants = ("full", "lite")
        _require(self.model_variant in variants, "perception.model_variant", f"one of {variants}")
        _require(self.num_hands in (1, 2), "perception.num_hands", "must be 1 or 2")
        trackers = ("parallel", "single")
        _require(self.hand_tracker in trackers, "perception.hand_tracker", f"one of {trackers}")
        for name in ("min_detection_confidence", "min_presence_confidence"):
            value = getattr(self, name)
            _require(0.0 <= value <= 1.0, f"perception.{name}", "must be in [0, 1]")
        value = self.min_tracking_confidence
        _require(0.0 <= value <= 1.0, "perception.min_tracking_confidence", "must be in [0, 1]")
        for name in ("debounce_enter_frames", "debounce_exit_frames"):
            _require(1 <= getattr(self, name) <= 100, f"perception.{name}", "must be in 1..100")
        _positive(self.filter_min_cutoff, "perception.filter_min_cutoff")
        _positive(self.filter_d_cutoff, "perception.filter_d_cutoff")
        _require(self.filter_beta >= 0, "perception.filter_beta", "must be >= 0")


@dataclass(frozen=True, slots=True)
class PolicyConfig:
    profile: str = "husky_vx300"
    overrides: Mapping[str, Any] = field(default_factory=dict)  # gains/limits, profile keys

    def __post_init__(self) -> None:
        _require(bool(self.profile), "policy.profile", "must not be empty")
        _require(isinstance(self.overrides, Mapping), "policy.overrides", "must be a table")


@dataclass(frozen=True, slots=True)
class LoopConfig:
    command_rate_hz: float = 30.0
    heartbeat_rate_hz: float = 5.0
    as_fast_as_possible: bool = False  # finite sources: no pacing
    frame_timeout_s: float = 0.25  # no new frame for this long: camera fault, publish stop
    stop_repeats: int = 3  # stop messages sent on shutdown

    def __post_init__(self) -> None:
        _positive(self.command_rate_hz, "loop.command_rate_hz")
        _require(self.command_rate_hz <= 1000, "loop.command_rate_hz", "must be <= 1000")
        _positive(self.heartbeat_rate_hz, "loop.heartbeat_rate_hz")
        _require(self.heartbeat_rate_hz <= 100, "loop.heartbeat_rate_hz", "must be <= 100")
        _positive(self.frame_timeout_s, "loop.frame_timeout_s")
        _require(1 <= self.stop_repeats <= 100, "loop.stop_repeats", "must be in 1..100")


@dataclass(frozen=True, slots=True)
class PreviewConfig:
    port: int = 0  # 0: preview off (no drawing at all)
    bind: str = "127.0.0.1"
    jpeg_quality: int = 70
    max_fps: float = 15.0

    def __post_init__(self) -> None:
        _require(0 <= self.port <= 65535, "preview.port", "must be in 0..65535")
        _require(bool(self.bind), "preview.bind", "must not be empty")
        _require(10 <= self.jpeg_quality <= 100, "preview.jpeg_quality", "must be in 10..100")
        _positive(self.max_fps, "preview.max_fps")


@dataclass(frozen=True, slots=True)
class ServiceConfig:
    log_level: str = "info"
    status_interval_s: float = 1.0  # systemd STATUS= and the log line
    ready_timeout_s: float = 5.0  # READY=1 even without a first frame (camera missing) after this

    def __post_init__(self) -> None:
        _positive(self.ready_timeout_s, "service.ready_timeout_s")
        _require(self.log_level in LOG_LEVELS, "service.log_level", f"must be one of {LOG_LEVELS}")
        _positive(self.status_interval_s, "service.status_interval_s")


SECTIONS: dict[str, type] = {
    "transport": TransportConfig,
    "source": SourceConfig,
    "perception": PerceptionConfig,
    "policy": PolicyConfig,
    "loop": LoopConfig,
    "preview": PreviewConfig,
    "service": ServiceConfig,
}


@dataclass(frozen=True, slots=True)
class DaemonConfig:
    transport: TransportConfig = field(default_factory=TransportConfig)
    source: SourceConfig = field(default_factory=SourceConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    preview: PreviewConfig = field(default_factory=PreviewConfig)
    service: ServiceConfig = field(default_factory=ServiceConfig)
    path: str = ""  # the file it was read from, "" for none

    def transport_options(self) -> dict[str, str]:
        """Keyword options for ``open_transport(name, **options)`` (empty values left out)."""
        t = self.transport
        if t.name == "can":
            return {"interface": t.can_interface, "channel": t.can_channel}
        options = {"url": t.lcm_url} if t.name == "lcm" else {}
        options["channel_prefix"] = t.channel_prefix
        return {k: v for k, v in options.items() if v}


# -- building ---------------------------------------------------------------------------------

Layer = dict[str, dict[str, tuple[Any, str]]]  # section -> key -> (value, origin)


def _coerce(raw: Any, kind: Any, key: str, origin: str) -> Any:
    """Turn a TOML/env/flag value into the field's type, or raise a ConfigError."""
    try:
        if kind is bool:
            if isinstance(raw, bool):
                return raw
            if isinstance(raw, str) and raw.strip().lower() in ("1", "true", "yes", "on"):
                return True
            if isinstance(raw, str) and raw.strip().lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if kind is int:
            if isinstance(raw, bool) or (isinstance(raw, float) and not raw.is_integer()):
                raise ValueError
            return int(raw)
        if kind is float:
            if isinstance(raw, bool):
                raise ValueError
            value = float(raw)
            if not math.isfinite(value):
                raise ValueError
            return value
        if kind is str:
            if not isinstance(raw, str):
                raise ValueError
            return raw
    except (TypeError, ValueError):
        name = getattr(kind, "__name__", str(kind))
        raise ConfigError(key, f"expected {name}, got {raw!r}", origin) from None
    if isinstance(raw, Mapping):  # policy.overrides
        return dict(raw)
    raise ConfigError(key, f"expected a table, got {raw!r}", origin)


def build_config(*layers: Layer, path: str = "") -> DaemonConfig:
    """Merge layers (later wins) over the defaults and validate every section."""
    sections: dict[str, Any] = {}
    for section, cls in SECTIONS.items():
        hints = get_type_hints(cls)
        values: dict[str, Any] = {}
        origins: dict[str, str] = {}
        for layer in layers:
            for key, (raw, origin) in layer.get(section, {}).items():
                full = f"{section}.{key}"
                if key not in hints:
                    known = ", ".join(f.name for f in dataclasses.fields(cls))
                    raise ConfigError(full, f"unknown key (known: {known})", origin)
                if section == "policy" and key == "overrides":
                    values[key] = deep_merge(values.get(key, {}), _coerce(raw, dict, full, origin))
                else:
                    values[key] = _coerce(raw, hints[key], full, origin)
                origins[key] = origin
        try:
            sections[section] = cls(**values)
        except ConfigError as exc:
            name = exc.key.split(".", 1)[-1]
            raise ConfigError(exc.key, exc.message, origins.get(name, "")) from None
    return DaemonConfig(**sections, path=path)


def file_layer(path: Path) -> Layer:
    origin = str(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError("config", f"file not found: {path}") from None
    except OSError as exc:
        raise ConfigError("config", f"cannot read {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("config", f"{path}: invalid TOML: {exc}") from None
    layer: Layer = {}
    for section, table in data.items():
        if section not in SECTIONS:
            raise ConfigError(section, f"unknown section (known: {', '.join(SECTIONS)})", origin)
        if not isinstance(table, dict):
            raise ConfigError(section, "must be a table", origin)
        layer[section] = {key: (value, origin) for key, value in table.items()}
    return layer


def env_layer(environ: Mapping[str, str]) -> Layer:
    """``GESTURE_TELEOP_<SECTION>_<KEY>`` variables. Policy overrides are given as
    ``GESTURE_TELEOP_POLICY_OVERRIDES`` holding an inline TOML table, e.g. ``{kv = 0.8}``."""
    layer: Layer = {}
    for name, raw in environ.items():
        if not name.startswith(ENV_PREFIX) or name == CONFIG_ENV:
            continue
        rest = name[len(ENV_PREFIX) :].lower()
        section, _, key = rest.partition("_")
        if section not in SECTIONS:
            continue  # other GESTURE_TELEOP_* variables (test hooks, models) are not config
        origin = f"env {name}"
        value: Any = raw
        if section == "policy" and key == "overrides":
            value = parse_inline_table(raw, f"{section}.{key}", origin)
        layer.setdefault(section, {})[key] = (value, origin)
    return layer


def parse_inline_table(text: str, key: str, origin: str) -> dict[str, Any]:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, KeyError):
        raise ConfigError(key, f"expected an inline TOML table, got {text!r}", origin) from None


def parse_override(assignment: str) -> dict[str, Any]:
    """``limits.v_max=0.5`` -> ``{"limits": {"v_max": 0.5}}`` (the value is TOML: numbers,
    booleans, strings, arrays)."""
    key, sep, text = assignment.partition("=")
    key = key.strip()
    origin = f"flag --gain {assignment}"
    if not sep or not key:
        raise ConfigError("policy.overrides", "expected KEY=VALUE", origin)
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()  # a bare word is a string
    result: dict[str, Any] = {}
    node = result
    parts = key.split(".")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value
    return result


def resolve_config_path(flag_path: str | None, environ: Mapping[str, str]) -> Path | None:
    """The file to read: the flag, the env variable, or the default if it exists."""
    if flag_path:
        return Path(flag_path)
    if environ.get(CONFIG_ENV):
        return Path(environ[CONFIG_ENV])
    return DEFAULT_CONFIG_PATH if DEFAULT_CONFIG_PATH.is_file() else None


def load_config(
    flag_path: str | None = None,
    flags: Layer | None = None,
    environ: Mapping[str, str] | None = None,
) -> DaemonConfig:
    """File, then environment, then flags; validated."""
    environ = os.environ if environ is None else environ
    path = resolve_config_path(flag_path, environ)
    layers = [file_layer(path)] if path else []
    layers += [env_layer(environ), flags or {}]
    return build_config(*layers, path=str(path or ""))


def deep_merge(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged
