"""Session logs as MCAP (Foxglove opens them): JSON messages with JSON Schemas, and images
as ``foxglove.CompressedImage``.

Both programs write one (``--record-mcap FILE``): the format is the `mcap` library's, this
module only names the channels and their schemas. Every channel is registered with a
schema, so a viewer plots fields and shows images without set-up (docs/RECORDING.md).
Not thread-safe: one writer thread owns a log.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import Any

#: Foxglove's well-known schema for JPEG/PNG images (its JSON Schema form; ``data`` base64).
COMPRESSED_IMAGE_SCHEMA = {
    "title": "foxglove.CompressedImage",
    "description": "A compressed image",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "title": "time",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
            },
        },
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"},
    },
}
COMPRESSED_IMAGE = "foxglove.CompressedImage"


def foxglove_time(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


class McapLog:
    """An MCAP file being written: ``channel()`` once per topic, then ``write()``."""

    def __init__(self, path: Path, *, profile: str = "", library: str = "gesture-teleop") -> None:
        from mcap.writer import Writer  # the `record` extra

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("wb")
        self._writer = Writer(self._file)
        self._writer.start(profile=profile, library=library)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        self.messages = 0
        self._closed = False

    def channel(self, topic: str, schema_name: str, schema: dict[str, Any]) -> int:
        if topic in self._channels:
            return self._channels[topic]
        schema_id = self._schemas.get(schema_name)
        if schema_id is None:
            data = json.dumps(schema).encode()
            schema_id = self._writer.register_schema(schema_name, "jsonschema", data)
            self._schemas[schema_name] = schema_id
        channel_id = self._writer.register_channel(topic, "json", schema_id)
        self._channels[topic] = channel_id
        self._sequence[channel_id] = 0
        return channel_id

    def write(self, topic: str, t_ns: int, payload: dict[str, Any]) -> None:
        """One JSON message on a channel registered with `channel()`; log time = t_ns."""
        channel_id = self._channels[topic]
        sequence = self._sequence[channel_id]
        self._sequence[channel_id] = sequence + 1
        data = json.dumps(payload, separators=(",", ":"), allow_nan=False).encode()
        self._writer.add_message(channel_id, t_ns, data, t_ns, sequence)
        self.messages += 1

    def image_channel(self, topic: str) -> int:
        return self.channel(topic, COMPRESSED_IMAGE, COMPRESSED_IMAGE_SCHEMA)

    def write_image(self, topic: str, t_ns: int, data: bytes, fmt: str, frame_id: str) -> None:
        self.write(
            topic,
            t_ns,
            {
                "timestamp": foxglove_time(t_ns),
                "frame_id": frame_id,
                "data": base64.b64encode(data).decode("ascii"),
                "format": fmt,
            },
        )

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()  # type: ignore[no-untyped-call]  # unannotated in mcap
        finally:
            self._file.close()


def finite_json(value: Any) -> Any:
    """NaN and infinities are not JSON: they become None (null)."""
    if isinstance(value, float):
        return value if value == value and abs(value) != float("inf") else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_json(v) for v in value]
    return value
