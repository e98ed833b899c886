"""Raw-socket HTTP client for tests that probe a server inside a network namespace.

    python -m tests.support.http_probe get --port P --path /status.json [--host HEADER | --no-host]
    python -m tests.support.http_probe idle --port P --count N --wait S
    python -m tests.support.http_probe abandon --port P --path /frame.jpg --count N

Each prints one JSON object on stdout:

* ``get``: ``{"status": 200, "length": 1234}`` (the status line's code, the body's bytes);
* ``idle``: N connections that never send a byte, watched for ``S`` seconds:
  ``{"refused": k, "closed_after": [s, ...], "open": m}``: answered 503 at once, closed by
  the server after s seconds, still open at the end;
* ``abandon``: N requests whose client closes (with a reset) before reading the answer:
  ``{"sent": N}``.
"""

from __future__ import annotations

import argparse
import json
import select
import socket
import struct
import time


def connect(port: int) -> socket.socket:
    return socket.create_connection(("127.0.0.1", port), timeout=5)


def get(port: int, path: str, host: str | None) -> dict:
    with connect(port) as sock:
        request = f"GET {path} HTTP/1.0\r\n" + (f"Host: {host}\r\n" if host else "") + "\r\n"
        sock.sendall(request.encode())
        data = b""
        while chunk := sock.recv(65536):
            data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    status = int(head.split(b" ", 2)[1]) if head.startswith(b"HTTP/") else 0
    return {"status": status, "length": len(body)}


def idle(port: int, count: int, wait: float) -> dict:
    begin = time.monotonic()
    socks = [connect(port) for _ in range(count)]
    refused, closed_after = 0, []
    pending = list(socks)
    deadline = begin + wait
    while pending and time.monotonic() < deadline:
        readable, _, _ = select.select(pending, [], [], max(0.0, deadline - time.monotonic()))
        for sock in readable:
            try:
                data = sock.recv(4096)
            except OSError:
                data = b""
            if data.startswith(b"HTTP/1.0 503"):
                refused += 1
            elif not data:
                closed_after.append(round(time.monotonic() - begin, 3))
            else:
                continue
            pending.remove(sock)
    for sock in socks:
        sock.close()
    return {"refused": refused, "closed_after": closed_after, "open": len(pending)}


def abandon(port: int, path: str, count: int) -> dict:
    for _ in range(count):
        sock = connect(port)
        sock.sendall(f"GET {path} HTTP/1.0\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
        # SO_LINGER 0: close() sends a reset, so the server's next write fails at once
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        time.sleep(0.05)
        sock.close()
    return {"sent": count}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p_get = sub.add_parser("get")
    p_get.add_argument("--host", default=None)
    p_get.add_argument("--no-host", action="store_true")
    p_get.add_argument("--path", default="/status.json")
    p_idle = sub.add_parser("idle")
    p_idle.add_argument("--count", type=int, required=True)
    p_idle.add_argument("--wait", type=float, required=True)
    p_abandon = sub.add_parser("abandon")
    p_abandon.add_argument("--path", required=True)
    p_abandon.add_argument("--count", type=int, default=20)
    for p in (p_get, p_idle, p_abandon):
        p.add_argument("--port", type=int, required=True)
    args = parser.parse_args()
    if args.command == "get":
        host = None if args.no_host else (args.host or f"127.0.0.1:{args.port}")
        result = get(args.port, args.path, host)
    elif args.command == "idle":
        result = idle(args.port, args.count, args.wait)
    else:
        result = abandon(args.port, args.path, args.count)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
