"""JSON Schemas of the messages' JSON form (protocol/jsonform.py), derived from the dataclasses.

Session logs (MCAP, see protocol/mcaplog.py) register one schema per message type so a
viewer such as Foxglove knows every field's type and can plot it without set-up.
"""

from __future__ import annotations

import dataclasses
import enum
import types
import typing
from typing import Any

from gesture_teleop.protocol import messages as M


def _schema_of(hint: Any) -> dict[str, Any]:
    origin = typing.get_origin(hint)
    if origin is tuple:
        args = [a for a in typing.get_args(hint) if a is not Ellipsis]
        return {"type": "array", "items": _schema_of(args[0] if args else float)}
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        return _schema_of(options[0])
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return {"type": "string", "enum": [member.name for member in hint]}
    if hint is bool:
        return {"type": "boolean"}
    if hint is int:
        return {"type": "integer"}
    if hint is float:
        return {"type": "number"}
    if hint is str:
        return {"type": "string"}
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return dataclass_schema(hint)
    raise TypeError(f"no JSON Schema for {hint!r}")


def dataclass_schema(cls: type, title: str | None = None) -> dict[str, Any]:
    """An object schema with one property per dataclass field."""
    hints = typing.get_type_hints(cls, vars(M))
    return {
        "type": "object",
        "title": title or cls.__name__,
        "properties": {f.name: _schema_of(hints[f.name]) for f in dataclasses.fields(cls)},
    }


def message_schema(cls: type) -> dict[str, Any]:
    """The schema of ``message_to_dict(msg)`` for a message class (with its ``type`` tag)."""
    schema = dataclass_schema(cls, f"gesture_teleop.{cls.__name__}")
    schema["properties"] = {"type": {"type": "string", "const": cls.__name__}} | schema[
        "properties"
    ]
    return schema
