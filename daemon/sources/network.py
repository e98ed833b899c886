"""A network (IP) camera by URL: ``http://`` / ``https://`` (MJPEG) or ``rtsp://`` (H.264...).

Read through OpenCV's FFMPEG backend with the same grabber thread as a V4L2 camera (only the
newest frame is kept). Nothing can hang: FFmpeg's own open and read timeouts
(``CAP_PROP_OPEN_TIMEOUT_MSEC`` = ``open_timeout_s``, ``CAP_PROP_READ_TIMEOUT_MSEC`` =
``timeout_s``) interrupt a silent server, and the open runs in a thread given up on after
``open_timeout_s``. A refused connection raises :class:`CameraUnavailable`; a stream that
ends or stalls makes the next ``read()`` raise CameraUnavailable within ``timeout_s``
(a network stream never recovers in place: close and reopen it, as the daemon's LiveFeed
does). The stream decides the image size: ``width``/``height``/``fps`` are accepted like a
device's but only ``fps`` is used, as the nominal rate when the stream reports none.
Credentials in the URL never appear in errors.
"""

from __future__ import annotations

from urllib.parse import urlsplit, urlunsplit

import cv2
from gesture_teleop.daemon.sources.base import SourceConfigError
from gesture_teleop.daemon.sources.camera import GrabbedCapture
from gesture_teleop.daemon.sources.specs import NETWORK_SCHEMES


def redact_url(url: str) -> str:
    """``url`` with any password replaced by ``***``."""
    parts = urlsplit(url)
    if parts.password is None:
        return url
    host = parts.hostname or ""
    if parts.port is not None:
        host = f"{host}:{parts.port}"
    return urlunsplit(parts._replace(netloc=f"{parts.username}:***@{host}"))


class NetworkCameraSource(GrabbedCapture):
    grab_failure_is_loss = True

    def __init__(
        self,
        url: str,
        *,
        width: int | None = None,
        height: int | None = None,
        fps: float | None = None,
        open_timeout_s: float = 5.0,
        timeout_s: float = 1.0,
        max_bad_frames: int = 10,
    ) -> None:
        self.url = url
        self.name = redact_url(url)
        try:
            parts = urlsplit(url)
            parts.port  # noqa: B018 (raises ValueError on a bad port)
        except ValueError as exc:
            raise SourceConfigError(f"camera {self.name}: bad URL: {exc}") from None
        if parts.scheme.lower() not in NETWORK_SCHEMES or not parts.hostname:
            raise SourceConfigError(
                f"camera {self.name}: want {'|'.join(NETWORK_SCHEMES)}://HOST/…"
            )
        for name, value in (("width", width), ("height", height), ("fps", fps)):
            if value is not None and value <= 0:
                raise SourceConfigError(f"camera {name} must be > 0, got {value}")
        if open_timeout_s <= 0 or timeout_s <= 0:
            raise SourceConfigError("camera timeouts must be > 0")
        self.timeout_s = timeout_s
        self.max_bad_frames = max_bad_frames
        params = [
            cv2.CAP_PROP_OPEN_TIMEOUT_MSEC,
            max(1, round(open_timeout_s * 1000)),
            cv2.CAP_PROP_READ_TIMEOUT_MSEC,
            max(1, round(timeout_s * 1000)),
        ]
        cap = self._open_capture(
            self.name,
            open_timeout_s + 0.5,  # FFmpeg's own timeout should fire first
            url,
            cv2.CAP_FFMPEG,
            params,
            hint="could not be opened (refused, not found or no video stream)",
        )
        self.actual_width = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.actual_height = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        self.fps = float(cap.get(cv2.CAP_PROP_FPS) or fps or 30.0)
        self._start_grabbing(cap)
