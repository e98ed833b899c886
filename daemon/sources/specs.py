"""What a source spec names, without loading any backend (OpenCV is only imported by the
source that reads images: a trace replay never loads it)."""

from __future__ import annotations

import re

IMAGE_SUFFIXES = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".webp", ".tif", ".tiff"})
NETWORK_SCHEMES = ("http", "https", "rtsp")
_CAMERA_SPEC = re.compile(r"^(?:camera:)?(\d+)$")


def parse_camera_spec(spec: str) -> int | str | None:
    """``camera:N`` / ``N`` -> N; ``/dev/videoN`` (or any /dev path) -> the path; else None."""
    match = _CAMERA_SPEC.match(spec)
    if match:
        return int(match.group(1))
    if spec.startswith("/dev/"):
        return spec
    return None


def is_network_camera_spec(spec: str) -> bool:
    scheme, sep, _ = spec.partition("://")
    return bool(sep) and scheme.lower() in NETWORK_SCHEMES
