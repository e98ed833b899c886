"""Zenoh routers and client endpoints for tests.

In one process (unit tests): `local_router(tmp_path)` opens a real Zenoh router session on a
Unix socket (no network at all) and yields the endpoint clients connect to.
Across processes (integration/HIL): `router_argv(...)` starts `gesture-router` inside the
test's network namespace, on TCP (or TLS) loopback.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

VENV_BIN = Path(sys.executable).parent
ROUTER_PORT = 7447


@contextlib.contextmanager
def local_router(folder: Path) -> Iterator[str]:
    import zenoh
    from gesture_teleop.protocol.transports.zenoh_transport import LINK_DEFAULTS

    path = folder / "router.sock"
    config = zenoh.Config()
    for key, value in LINK_DEFAULTS.items():
        config.insert_json5(key, json.dumps(value))
    config.insert_json5("mode", '"router"')
    config.insert_json5("listen/endpoints", json.dumps([f"unixsock-stream/{path}"]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    try:
        yield f"unixsock-stream/{path}"
    finally:
        session.close()


def client(endpoint: str, robot: str = "r1", **options):
    from gesture_teleop.protocol.transports import open_transport

    return open_transport("zenoh", robot_name=robot, mode="client", connect=[endpoint], **options)


def wait_until(predicate: Callable[[], bool], timeout: float = 3.0, poll=None) -> bool:
    """Poll transports (callables in `poll`) until `predicate()` or the timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for transport in poll or ():
            transport.poll(0.01)
        if predicate():
            return True
        if not poll:
            time.sleep(0.01)
    return predicate()


def router_argv(endpoint: str, config: Path | None = None) -> list[str]:
    argv = [str(VENV_BIN / "gesture-router"), "--listen", endpoint]
    return [*argv, "--config", str(config)] if config else argv
