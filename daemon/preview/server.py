"""The preview over HTTP: an MJPEG stream, a status JSON and a small page.

``offer()`` is called by the main loop with references only (no copy, no drawing). A
render thread draws and JPEG-encodes the newest offered frame at up to ``max_fps``, and
only while someone watches (a stream client, or a /frame.jpg or /status.json request in
the last 2 s). Bound to 127.0.0.1 by default: the preview shows the operator's camera.

Routes: ``/`` (page), ``/stream.mjpg``, ``/frame.jpg``, ``/status.json``.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Sequence
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any

import cv2
from gesture_teleop.daemon.config import PreviewConfig
from gesture_teleop.daemon.preview.overlay import (
    MenuButton,
    command_lines,
    draw_guide,
    draw_hands,
    draw_overlay,
)

log = logging.getLogger(__name__)
BOUNDARY = "gesture-teleop-frame"
WATCH_GRACE_S = 2.0


class PreviewServer:
    def __init__(
        self,
        config: PreviewConfig,
        *,
        profile_name: str = "",
        buttons: Sequence[MenuButton] = (),
    ) -> None:
        self.config = config
        self.profile_name = profile_name
        self.buttons = tuple(buttons)
        self._cond = threading.Condition()
        self._offered: tuple[Any, ...] | None = None
        self._jpeg: bytes = b""
        self._status: dict[str, Any] = {"frames": 0}
        self.frames_rendered = 0
        self.stream_clients = 0
        self._last_request = 0.0
        self._closing = threading.Event()
        self._page = resources.files(__package__).joinpath("page.html").read_bytes()
        self._httpd = ThreadingHTTPServer((config.bind, config.port), self._handler_class())
        self._httpd.daemon_threads = True
        self.port = self._httpd.server_address[1]
        self._threads = [
            threading.Thread(target=self._httpd.serve_forever, name="preview-http", daemon=True),
            threading.Thread(target=self._render_loop, name="preview-render", daemon=True),
        ]

    def start(self) -> PreviewServer:
        for thread in self._threads:
            thread.start()
        return self

    # -- called from the main loop (cheap) ------------------------------------------------

    @property
    def watched(self) -> bool:
        return self.stream_clients > 0 or time.monotonic() - self._last_request < WATCH_GRACE_S

    def offer(self, frame: Any, perceived: Any, commands: Any, status: Any) -> None:
        if not self.watched:
            return
        with self._cond:
            self._offered = (frame, perceived, commands, status)
            self._cond.notify_all()

    # -- render thread ----------------------------------------------------------------------

    def _render_loop(self) -> None:
        period = 1.0 / self.config.max_fps
        while not self._closing.is_set():
            with self._cond:
                while self._offered is None and not self._closing.is_set():
                    self._cond.wait(0.5)
                offered, self._offered = self._offered, None
            if offered is None:
                continue
            begin = time.monotonic()
            try:
                self._render(*offered)
            except Exception:
                log.exception("preview rendering failed")
            self._closing.wait(max(0.0, period - (time.monotonic() - begin)))

    def _render(self, frame: Any, perceived: Any, commands: Any, status: Any) -> None:
        obs = perceived.observation
        image = draw_overlay(getattr(frame, "image", None), obs, commands, status, self.buttons)
        ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.config.jpeg_quality])
        if not ok:
            return
        hands = [
            {
                "handedness": h.handedness,
                "gesture": str(h.gesture),
                "score": round(float(h.gesture_score), 3),
                "raw_gesture": str(h.raw_gesture),
            }
            for h in obs.hands
        ]
        mode = commands.mode
        status_json = {
            "frames": self.frames_rendered + 1,
            "frame_index": frame.index,
            "profile": status.profile_name or self.profile_name,
            "state": status.state.name,
            "mode": mode.mode.name,
            "hover_button": mode.hover_button,
            "dwell_progress": round(mode.dwell_progress, 3),
            "selected": mode.selected,
            "fps": round(status.fps, 2),
            "latency_ms": round(status.latency_ms, 2),
            "track_ms": round(status.track_ms, 2),
            "classify_ms": round(status.classify_ms, 3),
            "camera_ok": status.camera_ok,
            "dropped_frames": status.dropped_frames,
            "errors": status.errors,
            "hands": hands,
            "command": command_lines(commands),
            "buttons": [b.label for b in self.buttons],
        }
        with self._cond:
            self._jpeg = jpeg.tobytes()
            self._status = status_json
            self.frames_rendered += 1
            self._cond.notify_all()

    # -- enrolment (gesture-daemon enrol; no loop, no commands) ----------------------------

    def show_guide(self, image: Any, observation: Any, guide: dict) -> None:
        """Draw the camera image with the hands and the enrolment prompt (countdown,
        progress) on the caller's thread, if someone watches; ``/status.json`` then
        carries ``"enrol": guide`` and the hands."""
        if not self.watched or image is None:
            return
        drawn = image.copy()
        draw_hands(drawn, observation)
        drawn = draw_guide(drawn, guide)
        ok, jpeg = cv2.imencode(".jpg", drawn, [cv2.IMWRITE_JPEG_QUALITY, self.config.jpeg_quality])
        if not ok:
            return
        hands = [
            {"handedness": h.handedness, "gesture": str(h.gesture),
             "score": round(float(h.gesture_score), 3), "raw_gesture": str(h.raw_gesture)}
            for h in observation.hands
        ]  # fmt: skip
        with self._cond:
            self._jpeg = jpeg.tobytes()
            self._status = {"frames": self.frames_rendered + 1, "enrol": dict(guide),
                            "hands": hands, "camera_ok": True}  # fmt: skip
            self.frames_rendered += 1
            self._cond.notify_all()

    def wait_jpeg(self, after: int, timeout: float) -> tuple[int, bytes]:
        deadline = time.monotonic() + timeout
        with self._cond:
            while self.frames_rendered <= after and not self._closing.is_set():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._cond.wait(remaining)
            return self.frames_rendered, self._jpeg

    def status(self) -> dict[str, Any]:
        with self._cond:
            return dict(self._status, frames=self.frames_rendered)

    def close(self) -> None:
        self._closing.set()
        with self._cond:
            self._cond.notify_all()
        self._httpd.shutdown()
        self._httpd.server_close()

    # -- HTTP -------------------------------------------------------------------------------

    def _handler_class(self) -> type[BaseHTTPRequestHandler]:
        server = self

        class Handler(BaseHTTPRequestHandler):
            server_version = "gesture-teleop-preview"

            def log_message(self, format: str, *args: Any) -> None:
                log.debug("preview %s " + format, self.client_address[0], *args)

            def _send(self, body: bytes, content_type: str) -> None:
                self.send_response(HTTPStatus.OK)
                self.send_header("Content-Type", content_type)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def do_GET(self) -> None:
                path = self.path.split("?", 1)[0]
                server._last_request = time.monotonic()
                if path in ("/", "/index.html"):
                    self._send(server._page, "text/html; charset=utf-8")
                elif path == "/status.json":
                    self._send(json.dumps(server.status()).encode(), "application/json")
                elif path == "/frame.jpg":
                    _, jpeg = server.wait_jpeg(server.frames_rendered - 1, 2.0)
                    if not jpeg:
                        _, jpeg = server.wait_jpeg(0, 2.0)
                    if jpeg:
                        self._send(jpeg, "image/jpeg")
                    else:
                        self.send_error(HTTPStatus.SERVICE_UNAVAILABLE, "no frame yet")
                elif path == "/stream.mjpg":
                    self._stream()
                else:
                    self.send_error(HTTPStatus.NOT_FOUND)

            def _stream(self) -> None:
                self.send_response(HTTPStatus.OK)
                self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                server.stream_clients += 1
                seen = 0
                try:
                    while not server._closing.is_set():
                        seen, jpeg = server.wait_jpeg(seen, 1.0)
                        if not jpeg:
                            continue
                        self.wfile.write(
                            f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                            f"Content-Length: {len(jpeg)}\r\n\r\n".encode()
                            + jpeg
                            + b"\r\n"
                        )
                        self.wfile.flush()
                except (BrokenPipeError, ConnectionResetError):
                    pass
                finally:
                    server.stream_clients -= 1

        return Handler
