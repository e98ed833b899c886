"""Record every protocol message on the bus as JSON lines (a passive third process).

    python -m gesture_teleop.tools.bus_recorder --out BUS.jsonl [--duration S] [transport flags]
        [--preview http://127.0.0.1:P [--frames-dir DIR] [--preview-hz 10]]

Each line is the message (``gesture_teleop.protocol.jsonform.message_to_dict``: enums by
name) plus ``recv_wall`` (this process's wall clock, s). The recorder publishes nothing, so
it sees the daemon's commands, ModeState and Heartbeat as well as the endpoint's RobotState.
With ``--preview URL`` it also polls the daemon's preview (``/status.json`` and
``/frame.jpg``): the status lines (``"type": "PreviewStatus"``) go to the same file and the
JPEGs to ``--frames-dir``. Used by the HIL chain, make demo and bench/.

It prints ``READY`` on stdout once it is subscribed, stops after ``--duration`` seconds or on
SIGTERM/SIGINT (every line is flushed as it goes), and ends with ``bus_recorder: rejects
RejectCounters(...)`` and a JSON summary (counts per type, rejects) on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any, TextIO

from gesture_teleop.protocol import messages as M
from gesture_teleop.protocol.jsonform import message_to_dict
from gesture_teleop.protocol.transports import add_transport_arguments, transport_from_args


class JsonlWriter:
    """Thread-safe line writer (the bus and the preview poller share one file)."""

    def __init__(self, out: TextIO) -> None:
        self.out = out
        self.lock = threading.Lock()
        self.counts: dict[str, int] = {}

    def write(self, record: dict[str, Any]) -> None:
        line = json.dumps(record, separators=(",", ":"))
        with self.lock:
            self.out.write(line + "\n")
            self.out.flush()
            self.counts[record["type"]] = self.counts.get(record["type"], 0) + 1

    def on_message(self, msg: M.Message) -> None:
        self.write({**message_to_dict(msg), "recv_wall": time.time()})


def poll_preview(
    base_url: str, writer: JsonlWriter, frames_dir: Path | None, hz: float, stop: threading.Event
) -> None:
    """GET /status.json and /frame.jpg at ``hz`` while the preview answers."""
    period = 1.0 / hz
    last_frame = -1
    saved = 0
    while not stop.is_set():
        begin = time.monotonic()
        try:
            with urllib.request.urlopen(f"{base_url}/status.json", timeout=1.0) as reply:
                status = json.loads(reply.read())
            rendered = int(status.get("frames", 0))
            if rendered and rendered != last_frame:
                last_frame = rendered
                writer.write({"type": "PreviewStatus", "recv_wall": time.time(), **status})
                if frames_dir is not None:
                    with urllib.request.urlopen(f"{base_url}/frame.jpg", timeout=1.0) as reply:
                        jpeg = reply.read()
                    if jpeg:
                        (frames_dir / f"frame_{saved:05d}.jpg").write_bytes(jpeg)
                        saved += 1
        except (OSError, ValueError):
            pass  # not up yet, or already gone
        stop.wait(max(0.0, period - (time.monotonic() - begin)))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m gesture_teleop.tools.bus_recorder",
        description=(__doc__ or "").splitlines()[0],
    )
    add_transport_arguments(parser)
    parser.add_argument("--out", required=True, type=Path, help="JSON lines file")
    parser.add_argument("--duration", type=float, default=600.0, help="record this long, s")
    parser.add_argument("--preview", metavar="URL", help="daemon preview, http://127.0.0.1:PORT")
    parser.add_argument("--frames-dir", type=Path, help="save the preview's JPEGs here")
    parser.add_argument("--preview-hz", type=float, default=10.0)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    transport = transport_from_args(args)
    with args.out.open("w") as out:
        writer = JsonlWriter(out)
        transport.subscribe(writer.on_message, M.ALL_MESSAGE_TYPES)
        poller = None
        if args.preview:
            if args.frames_dir is not None:
                args.frames_dir.mkdir(parents=True, exist_ok=True)
            poller = threading.Thread(
                target=poll_preview,
                args=(args.preview, writer, args.frames_dir, args.preview_hz, stop),
                daemon=True,
            )
            poller.start()
        print("READY", flush=True)
        print("bus_recorder: listening", file=sys.stderr, flush=True)
        deadline = time.monotonic() + args.duration
        while not stop.is_set() and (remaining := deadline - time.monotonic()) > 0:
            transport.poll(min(0.05, remaining))
        stop.set()
        if poller is not None:
            poller.join(timeout=2.0)
        rejects = transport.rejects
    transport.close()
    print(f"bus_recorder: rejects {rejects}", file=sys.stderr)
    summary = {"counts": writer.counts, "rejects": dataclasses.asdict(rejects)}
    print(json.dumps(summary), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
