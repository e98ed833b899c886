"""Messages as JSON-ready dicts and back: enums by name, tuples as lists.

The form used by scripted senders, bus recorders and reports (one dict per message,
``{"type": "BaseVelocity", "v": 0.4, ...}``); it is not a wire format.
"""

from __future__ import annotations

import dataclasses
import enum
import typing
from typing import Any

from gesture_teleop.protocol import messages as M

MESSAGE_TYPES: dict[str, type[M.Message]] = {t.__name__: t for t in M.ALL_MESSAGE_TYPES}


def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls, vars(M))


def message_from_dict(data: dict[str, Any]) -> M.Message:
    """Build a message from ``{"type": "ArmTarget", "mode": "CARTESIAN", ...}``."""
    data = dict(data)
    type_name = data.pop("type")
    cls = MESSAGE_TYPES.get(type_name)
    if cls is None:
        raise ValueError(f"unknown message type {type_name!r}")
    hints = _field_types(cls)
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        if name not in hints:
            raise ValueError(f"{type_name} has no field {name!r}")
        hint = hints[name]
        if isinstance(hint, type) and issubclass(hint, enum.Enum):
            value = hint[value] if isinstance(value, str) else hint(value)
        elif isinstance(hint, type) and dataclasses.is_dataclass(hint) and isinstance(value, dict):
            value = hint(**value)  # a nested dataclass (RejectCounters)
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[name] = value
    return cls(**kwargs)


def message_to_dict(msg: M.Message) -> dict[str, Any]:
    """JSON-ready dict of a message (enums as names, nested dataclasses as dicts)."""

    def convert(value: Any) -> Any:
        if isinstance(value, enum.Enum):
            return value.name
        if dataclasses.is_dataclass(value):
            return {f.name: convert(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, tuple):
            return [convert(v) for v in value]
        return value

    return {"type": type(msg).__name__, **convert(msg)}
