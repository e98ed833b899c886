"""`gesture-router`: a Zenoh router run from this Python environment (site or cloud).

    gesture-router --listen tcp/0.0.0.0:7447
    gesture-router --config /etc/gesture-teleop/router.json5      # e.g. mutual TLS

Edge boards and robots connect to it as Zenoh clients (``--zenoh-mode client
--zenoh-connect ...``); it routes ``gt/<robot>/...`` between them and keeps the robots'
liveliness tokens. With ``--config`` the native Zenoh JSON5 file is used as it is (its mode
must be router); ``--listen``/``--connect`` override its endpoints. Without one it uses the
same link settings as the sessions (queues, lease; ``LINK_DEFAULTS``).

systemd: ``Type=notify`` (READY=1 once listening, STATUS= with the sessions it routes,
WATCHDOG=1 from its main loop). SIGTERM/SIGINT close it; exit 0. Exit 2: bad flags/config.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading

log = logging.getLogger("gesture-router")

DEFAULT_LISTEN = "tcp/[::]:7447"
STATUS_PERIOD_S = 5.0


def router_config(listen: list[str], connect: list[str], config_file: str | None):
    import zenoh
    from gesture_teleop.protocol.transports.zenoh_transport import (
        LINK_DEFAULTS,
        ZenohConfigError,
        check_endpoint,
    )

    for endpoint in listen:
        check_endpoint("--listen", endpoint)
    for endpoint in connect:
        check_endpoint("--connect", endpoint)
    if config_file is not None:
        try:
            config = zenoh.Config.from_file(config_file)
        except Exception as error:
            first = (str(error).strip().splitlines() or [""])[0]
            raise ZenohConfigError(f"--config {config_file}: {first}") from None
        mode = json.loads(config.get_json("mode") or "null")
        if mode not in (None, "router"):
            raise ZenohConfigError(f"--config {config_file}: mode is {mode!r}, not 'router'")
        config.insert_json5("mode", '"router"')
    else:
        config = zenoh.Config()
        config.insert_json5("mode", '"router"')
        config.insert_json5("scouting/multicast/enabled", "false")
        for key, value in LINK_DEFAULTS.items():
            config.insert_json5(key, json.dumps(value))
        listen = listen or [DEFAULT_LISTEN]
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    return config


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="gesture-router", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help=f"accept sessions here, repeatable (default without --config: {DEFAULT_LISTEN})",
    )
    parser.add_argument(
        "--connect", action="append", default=[], metavar="ENDPOINT", help="another router"
    )
    parser.add_argument("--config", metavar="FILE", help="a native Zenoh JSON5 router config")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s gesture-router %(levelname)s %(message)s",
    )
    import zenoh
    from gesture_teleop.common.notify import Notifier
    from gesture_teleop.protocol.transports.zenoh_transport import ZenohConfigError

    try:
        config = router_config(args.listen, args.connect, args.config)
    except ZenohConfigError as error:
        print(f"gesture-router: {error}", file=sys.stderr)
        return 2
    try:
        session = zenoh.open(config)
    except Exception as error:  # a port in use, a missing certificate file, ...
        first = (str(error).strip().splitlines() or [""])[0]
        print(f"gesture-router: cannot start: {first}", file=sys.stderr)
        return 1
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    notifier = Notifier()
    listening = json.loads(config.get_json("listen/endpoints") or "[]")
    log.info("router %s listening on %s", session.zid(), ", ".join(map(str, listening)))
    notifier.notify_ready(f"listening on {', '.join(map(str, listening))}")
    period = min(STATUS_PERIOD_S, notifier.watchdog_s or STATUS_PERIOD_S)
    try:
        while not stop.wait(period):
            notifier.tick()
            notifier.status(_status(session))
    finally:
        notifier.stopping()
        session.close()
    log.info("stopped")
    return 0


def _status(session) -> str:
    try:
        transports = session.info.transports()
    except Exception:  # older Zenoh without the transports listing
        return "routing"
    return f"routing {len(transports)} sessions"


if __name__ == "__main__":
    sys.exit(main())
