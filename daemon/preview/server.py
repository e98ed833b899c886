"""The preview over HTTP: an MJPEG stream, a status JSON and a small page.

``offer()`` is called by the main loop with references only (no copy, no drawing). A
render thread draws and JPEG-encodes the newest offered frame at up to ``max_fps``, and
only while someone watches (a stream client, or a /frame.jpg or /status.json request in
the last 2 s). Bound to 127.0.0.1 by default: the preview shows the operator's camera.

Routes: ``/`` (page), ``/stream.mjpg``, ``/frame.jpg``, ``/status.json`` (``robot_state``:
watchdog, e-stop, lease, refusals, task success, silence; the page's ``#robot-state``
shows it beside the robot view); with a robot view
(daemon/preview/robotview.py) also ``/robot.jpg`` (the robot's newest camera frame) and
``/robot.json`` (its rate, age and the measured round trip).

Hardening (issue 12): a request is answered only if its Host header names this server
(its bind address, the address the client connected to, ``localhost``, 127.0.0.1 or
[::1], or one of ``preview.allowed_hosts``) with its port, so a DNS-rebinding page cannot
read the camera. Every client socket has a timeout (``client_timeout_s``), at most
``max_clients`` connections are served at once (more are refused with 503 at accept, the
accept loop never waits), and a client that goes away is one debug line, not a traceback.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import select
import socket
import sys
import threading
import time
from collections.abc import Callable, Sequence
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any

import cv2
from gesture_teleop.daemon.config import PreviewConfig
from gesture_teleop.daemon.policy.menu import MenuButton
from gesture_teleop.daemon.preview.overlay import (
    command_lines,
    draw_guide,
    draw_hands,
    draw_overlay,
    robot_lines,
)

log = logging.getLogger(__name__)
BOUNDARY = "gesture-teleop-frame"
WATCH_GRACE_S = 2.0
LOCAL_HOSTS = ("localhost", "127.0.0.1", "[::1]")
REFUSED = b"HTTP/1.0 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"


def host_name(address: str) -> str:
    """An address as it appears in a Host header: IPv6 in brackets, names lower-case."""
    try:
        ip = ipaddress.ip_address(address.strip("[]"))
    except ValueError:
        return address.lower().rstrip(".")
    return f"[{ip.compressed}]" if ip.version == 6 else ip.compressed


def split_host(header: str) -> tuple[str, int | None]:
    """``name[:port]`` of a Host header -> (host_name(name), port or None)."""
    header = header.strip()
    if header.startswith("["):
        name, _, rest = header.partition("]")
        name, port = name + "]", rest[1:] if rest.startswith(":") else ""
    elif header.count(":") == 1:
        name, _, port = header.partition(":")
    else:
        name, port = header, ""
    if port and not port.isdigit():
        raise ValueError(f"bad port in Host {header!r}")
    return host_name(name), int(port) if port else None


def robot_json(view: Any, hold_reason: str = "") -> dict[str, Any] | None:
    """``/status.json`` ``robot_state``: what the robot says (daemon/robotlink.LinkView),
    with the lines the overlay's robot panel shows; None without a robot link."""
    if view is None:
        return None
    body = view.as_dict()
    body["lines"] = [text for text, _ in robot_lines(view, hold_reason)]
    return body


class _Server(ThreadingHTTPServer):
    """A thread per client, at most ``max_clients`` of them; quiet about clients that go."""

    daemon_threads = True
    request_queue_size = 64  # a burst waits in the kernel to be refused, not in SYN retries

    def __init__(self, address: tuple[str, int], handler: type, max_clients: int) -> None:
        if ":" in address[0]:
            self.address_family = socket.AF_INET6
        self._slots = threading.BoundedSemaphore(max_clients)
        self.refused = 0
        super().__init__(address, handler)

    def process_request(self, request: Any, client_address: Any) -> None:
        if not self._slots.acquire(blocking=False):
            self.refused += 1
            try:
                request.settimeout(0.2)
                request.sendall(REFUSED)
            except OSError:
                pass
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._slots.release()
            raise

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._slots.release()

    def handle_error(self, request: Any, client_address: Any) -> None:
        error = sys.exc_info()[1]
        log.debug("preview client %s: %s: %s", client_address[0], type(error).__name__, error)


class PreviewServer:
    def __init__(
        self,
        config: PreviewConfig,
        *,
        profile_name: str = "",
        buttons: Sequence[MenuButton] = (),
        robot_view: Any = None,
        flip_image: bool = False,
    ) -> None:
        self.config = config
        self.robot_view = robot_view
        # () -> (LinkView, hold reason): the robot's state now, for /status.json between
        # frames (a dead camera renders none); the service sets it
        self.live_robot: Callable[[], tuple[Any, str]] | None = None
        self.profile_name = profile_name
        self.buttons = tuple(buttons)
        self.flip_image = flip_image  # show the operator's frame: a mirror view of a front camera
        self._cond = threading.Condition()
        self._offered: tuple[Any, ...] | None = None
        self._jpeg: bytes = b""
        self._status: dict[str, Any] = {"frames": 0}
        self.frames_rendered = 0
        self.stream_clients = 0
        self._last_request = 0.0
        self._closing = threading.Event()
        self._page = resources.files(__package__).joinpath("page.html").read_bytes()
        self._httpd = _Server((config.bind, config.port), self._handler_class(), config.max_clients)
        self.port = self._httpd.server_address[1]
        self._hosts = {host_name(h) for h in (*LOCAL_HOSTS, config.bind, *config.allowed_hosts)}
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
        image = draw_overlay(
            getattr(frame, "image", None),
            obs,
            commands,
            status,
            self.buttons,
            flip_image=self.flip_image,
        )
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
            "robot": getattr(status, "link_text", "unknown"),
            "robot_state": robot_json(
                getattr(status, "robot", None), getattr(status, "hold_reason", "")
            ),
            "hold_reason": getattr(status, "hold_reason", ""),
            "authenticated": bool(getattr(status, "keyed", False)),
            "dropped_frames": status.dropped_frames,
            "errors": status.errors,
            "model_variant": getattr(status, "model", ""),
            "hands": hands,
            "command": command_lines(commands),
            "buttons": [b.label for b in self.buttons],
            "image_flipped": self.flip_image,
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
            status = dict(self._status, frames=self.frames_rendered)
        if self.live_robot is not None and "enrol" not in status:
            view, reason = self.live_robot()
            status["robot_state"] = robot_json(view, reason)
            status["hold_reason"] = reason
        return status

    def host_allowed(self, header: str | None, local_address: str) -> bool:
        """The Host header names this server (see the module docstring) with its port."""
        if not header:
            return False
        try:
            name, port = split_host(header)
        except ValueError:
            return False
        if (port or 80) != self.port:
            return False
        return name in self._hosts or name == host_name(local_address)

    @property
    def refused(self) -> int:
        """Connections refused because ``max_clients`` were being served."""
        return self._httpd.refused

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
            timeout = server.config.client_timeout_s  # socket timeout of every client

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
                local = self.connection.getsockname()[0]
                if not server.host_allowed(self.headers.get("Host"), local):
                    log.info("preview: refused Host %r", self.headers.get("Host"))
                    self.send_error(HTTPStatus.FORBIDDEN, "Host not allowed")
                    return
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
                elif path == "/robot.jpg" and server.robot_view is not None:
                    _, jpeg = server.robot_view.latest()
                    if jpeg:
                        self._send(jpeg, "image/jpeg")
                    else:
                        self.send_error(HTTPStatus.SERVICE_UNAVAILABLE, "no robot view yet")
                elif path == "/robot.json" and server.robot_view is not None:
                    body = json.dumps(server.robot_view.status()).encode()
                    self._send(body, "application/json")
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
                        latest, jpeg = server.wait_jpeg(seen, 1.0)
                        if latest == seen and self._peer_gone():
                            return  # nothing new to send: notice a client that left
                        seen = latest
                        if not jpeg:
                            continue
                        self.wfile.write(
                            f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                            f"Content-Length: {len(jpeg)}\r\n\r\n".encode()
                            + jpeg
                            + b"\r\n"
                        )
                        self.wfile.flush()
                except OSError:  # gone (BrokenPipe, reset) or stuck past the timeout
                    pass
                finally:
                    server.stream_clients -= 1

            def _peer_gone(self) -> bool:
                """The client closed its end (readable at EOF) or the socket failed."""
                try:
                    readable, _, _ = select.select([self.connection], [], [], 0)
                    return bool(readable) and not self.connection.recv(1, socket.MSG_PEEK)
                except OSError:
                    return True

        return Handler
