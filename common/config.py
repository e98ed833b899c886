"""One way to load and validate a configuration, for the daemon, its profiles and the sim
endpoint (dex-retargeting style: typed dataclasses whose ``__post_init__`` checks bounds).

    data = read_toml(path)                                # ConfigError for whatever is wrong
    data = merge(data, {"base.v_max": 0.5})               # dotted keys or nested tables
    config = from_dict(LoopConfig, data, prefix="loop", sources={"loop": str(path)})

``from_dict`` coerces each value by the field's type: ``bool``, ``int``, ``float``, ``str``,
``Path``, ``Literal[...]`` (the choices are the check: no tuple-membership tests in
``__post_init__``), ``tuple[X, ...]`` and fixed tuples, ``dict[str, X]``/``Mapping``,
``X | None``, a ``str`` enum and nested dataclasses. A key the dataclass does not have is
an error. With ``text=True`` a string is also parsed as the field's type (environment
variables and flags are text: ``"50"``, ``"on"``, ``"a,b"``).

Every failure is one :class:`ConfigError` naming the key path (``base.v_max``) and, when
known, the source of the value (a file, ``env NAME``, ``flag --x``).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from gesture_teleop.common.errors import UsageError

T = TypeVar("T")

#: A config file larger than this is not a config file.
MAX_CONFIG_BYTES = 1 << 20
_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


class ConfigError(UsageError):
    """A bad setting: ``key`` is its path (``loop.command_rate_hz``), ``source`` where the
    value came from ("" when not known), ``message`` what is wrong with it."""

    def __init__(self, key: str, message: str, source: str = "") -> None:
        super().__init__(key, message)
        self.key = key
        self.source = source
        where = f" (from {source})" if source else ""
        named = f"{key}{where}".strip()
        self.args = (f"config error: {named}: {message}" if named else f"config error: {message}",)

    @property
    def origin(self) -> str:  # the name the daemon's callers know it by
        return self.source

    def under(self, prefix: str) -> ConfigError:
        """The same error with ``prefix`` before its key (a nested table's error)."""
        if not prefix or self.key == prefix or self.key.startswith(f"{prefix}."):
            return self  # already named from the root (the daemon's sections do this)
        return ConfigError(
            f"{prefix}.{self.key}" if self.key else prefix, self.message, self.source
        )

    def from_source(self, source: str) -> ConfigError:
        """The same error with ``source`` if it has none yet."""
        if self.source or not source:
            return self
        return ConfigError(self.key, self.message, source)


def check(condition: bool, key: str, message: str) -> None:
    """Raise a ConfigError for ``key`` unless ``condition`` holds."""
    if not condition:
        raise ConfigError(key, message)


def check_range(value: float, key: str, lo: float | None = None, hi: float | None = None) -> None:
    check(math.isfinite(value), key, f"must be finite, got {value!r}")
    if lo is not None:
        check(value >= lo, key, f"must be >= {lo}, got {value}")
    if hi is not None:
        check(value <= hi, key, f"must be <= {hi}, got {value}")


def check_positive(value: float, key: str) -> None:
    check(math.isfinite(value) and value > 0, key, f"must be a finite number > 0, got {value!r}")


def check_choice(value: str, choices: typing.Iterable[str], key: str) -> None:
    """``value`` is one of ``choices`` (for names that come from a registry at run time;
    a fixed set of choices is a ``Literal`` field instead)."""
    known = sorted(choices)
    check(value in known, key, f"must be one of {known}, got {value!r}")


# -- files and overrides ------------------------------------------------------------------


def read_toml(path: str | Path, key: str = "config") -> dict[str, Any]:
    """The TOML file as a dict. Whatever is wrong with it (missing, unreadable, too large,
    not UTF-8, not TOML, nested too deep) is a ConfigError for ``key``, never a crash."""
    path = Path(path)
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_CONFIG_BYTES + 1)
        if len(raw) > MAX_CONFIG_BYTES:
            raise ConfigError(key, f"{path}: larger than {MAX_CONFIG_BYTES} bytes")
        return tomllib.loads(raw.decode("utf-8"))
    except FileNotFoundError:
        raise ConfigError(key, f"file not found: {path}") from None
    except IsADirectoryError:
        raise ConfigError(key, f"{path}: is a directory, not a file") from None
    except OSError as exc:
        raise ConfigError(key, f"cannot read {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(key, f"{path}: not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(key, f"{path}: invalid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(key, f"{path}: invalid TOML: nested too deeply") from None


def parse_value(text: str) -> Any:
    """A TOML value (``0.5``, ``true``, ``[1, 2]``, ``{a = 1}``); a bare word is a string."""
    try:
        return tomllib.loads(f"v = {text.strip()}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        return text.strip()


def parse_assignment(assignment: str, key: str = "", source: str = "") -> dict[str, Any]:
    """``a.b.c=value`` -> ``{"a": {"b": {"c": value}}}`` (the value parsed by parse_value)."""
    path, sep, text = assignment.partition("=")
    path = path.strip()
    parts = path.split(".")
    if not sep or not all(part.strip() for part in parts):
        raise ConfigError(key, "expected KEY=VALUE", source)
    result: dict[str, Any] = {}
    node = result
    for part in parts[:-1]:
        node = node.setdefault(part.strip(), {})
    node[parts[-1].strip()] = parse_value(text)
    return result


def merge(base: Mapping[str, Any], extra: Mapping[str, Any] | None) -> dict[str, Any]:
    """``extra`` deep-merged into a copy of ``base``; its keys may be dotted paths
    (``{"base.v_max": 0.5}``). Tables merge, everything else replaces."""
    result: dict[str, Any] = _copy(base)
    for key, value in (extra or {}).items():
        parts = str(key).split(".")
        node = result
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(str(key), f"cannot set a key inside the value of {part!r}")
            node = child
        leaf = parts[-1]
        if isinstance(value, Mapping) and isinstance(node.get(leaf), dict):
            node[leaf] = merge(node[leaf], value)
        else:
            node[leaf] = _copy(value)
    return result


def _copy(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy(v) for v in value]
    return value


# -- dataclasses ----------------------------------------------------------------------------


def field_types(cls: type) -> dict[str, Any]:
    """The init fields of dataclass ``cls`` and their (resolved) types."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.init}


def from_dict(
    cls: type[T],
    data: Mapping[str, Any],
    prefix: str = "",
    sources: Mapping[str, str] | None = None,
    text: bool = False,
) -> T:
    """Build dataclass ``cls`` from ``data``, coercing every field by its type; unknown
    keys fail. ``prefix`` is the key path of ``data``; ``sources`` maps key paths (or their
    prefixes) to where the values came from, to name in an error."""
    try:
        return _build(cls, data, prefix, text)
    except ConfigError as exc:
        raise exc.from_source(source_of(exc.key, sources or {})) from None


def source_of(key: str, sources: Mapping[str, str]) -> str:
    """The source of ``key``: its own, else that of the nearest table above it."""
    while key:
        if key in sources:
            return sources[key]
        key = key.rpartition(".")[0] if "." in key else ""
    return sources.get("", "")


def _build(cls: type[T], data: Any, prefix: str, text: bool) -> T:
    if not isinstance(data, Mapping):
        raise ConfigError(prefix, f"must be a table, got {data!r}")
    types_ = field_types(cls)
    for key in data:
        if key not in types_:
            known = ", ".join(sorted(types_))
            raise ConfigError(_join(prefix, str(key)), f"unknown key (known: {known})")
    kwargs = {k: coerce(types_[k], v, _join(prefix, k), text) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        raise exc.under(prefix) from None
    except TypeError as exc:  # a required field is missing
        raise ConfigError(prefix, str(exc)) from None


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def coerce(hint: Any, value: Any, key: str, text: bool = False) -> Any:
    """``value`` as type ``hint``, or a ConfigError for ``key``."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return value
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return _build(hint, value, key, text)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is not type(None):
                try:
                    return coerce(arg, value, key, text)
                except ConfigError as exc:
                    errors.append(exc.message)
        raise ConfigError(key, "; ".join(errors))
    if origin is typing.Literal:
        for choice in args:
            try:
                if coerce(type(choice), value, key, text) == choice:
                    return choice
            except ConfigError:
                continue
        raise ConfigError(key, f"must be one of {list(args)}, got {value!r}")
    if origin is tuple:
        return _tuple(args, value, key, text)
    if origin in (dict, Mapping) or hint in (dict, Mapping):
        if not isinstance(value, Mapping):
            raise ConfigError(key, f"must be a table, got {value!r}")
        item = args[1] if len(args) == 2 else Any
        return {str(k): coerce(item, v, f"{key}.{k}", text) for k, v in value.items()}
    return _scalar(hint, value, key, text)


def _tuple(args: tuple[Any, ...], value: Any, key: str, text: bool) -> tuple[Any, ...]:
    if text and isinstance(value, str):  # a comma-separated env or flag value
        value = [item.strip() for item in value.split(",") if item.strip()]
    if not isinstance(value, list | tuple):
        raise ConfigError(key, f"must be an array, got {value!r}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(coerce(args[0], v, f"{key}[{i}]", text) for i, v in enumerate(value))
    if len(value) != len(args):
        raise ConfigError(key, f"must have {len(args)} elements, got {len(value)}")
    return tuple(
        coerce(a, v, f"{key}[{i}]", text) for i, (a, v) in enumerate(zip(args, value, strict=True))
    )


def _scalar(hint: Any, value: Any, key: str, text: bool) -> Any:
    if text and isinstance(value, str) and hint in (bool, int, float):
        value = _parse_text(hint, value)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, float) and value.is_integer() and text:
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, f"must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, f"must be a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ConfigError(key, f"must be finite, got {value!r}")
        return float(value)
    if hint is Path:
        if not isinstance(value, str | Path):
            raise ConfigError(key, f"must be a path, got {value!r}")
        return Path(value)
    if isinstance(hint, type) and issubclass(hint, enum.Enum) and issubclass(hint, str):
        try:
            return hint(value)
        except ValueError:
            choices = [m.value for m in hint]
            raise ConfigError(key, f"must be one of {choices}, got {value!r}") from None
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(key, f"must be a string, got {value!r}")
        return value
    raise ConfigError(key, f"unsupported config type {hint!r}")


def _parse_text(hint: type, value: str) -> Any:
    """An env or flag string as ``hint``; returned unchanged when it is not one (the
    caller's type check then names the key and the value)."""
    word = value.strip()
    if hint is bool:
        lowered = word.lower()
        return True if lowered in _TRUE else False if lowered in _FALSE else value
    try:
        return int(word) if hint is int else float(word)
    except ValueError:
        return value
