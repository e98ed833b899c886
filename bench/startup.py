"""Start-up: exec -> READY=1 and exec -> the first command from a camera frame, and how
much a normal start prints.

    .venv/bin/python bench/startup.py [--repeats 3] [--model-variant full|lite|auto]

A camera-like source: tests/support/mjpeg_server.py serves the two-hand 640x480 frames
(bench/e2e.py's clip) as MJPEG over HTTP at 30 fps, as an IP camera does. The real
``gesture-daemon run --source http://.../stream.mjpg`` publishes on LCM; a
gesture_teleop.tools.bus_recorder process records every message and a NotifyListener stands in for
systemd's $NOTIFY_SOCKET. All of it in a private network namespace (root; TCP and
multicast stay inside it).

Times are from just before ``exec`` (Popen) to: READY=1 on the notify socket (the first
frame has been tracked, or the 5 s ready timeout), and the first command received after
READY (the first one decided on a camera frame; before it the daemon sends stops). Models
are cached (``--no-fetch``); *warm* also means Python's bytecode is cached: every process
runs with PYTHONPYCACHEPREFIX set to one folder, and a first run fills it (reported as
``cold bytecode``; this environment sets PYTHONDONTWRITEBYTECODE, which the children do not
inherit). Also counted: the daemon's stderr lines, and how many of them are not the
daemon's own log format (native MediaPipe / LiteRT / FFmpeg output).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
PORT = 18731
OWN_LINE = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3} (DEBUG|INFO|WARNING|ERROR|CRITICAL) ")


def start_once(ns, video: Path, work: Path, pycache: Path, *extra: str) -> dict:
    """One daemon start on the MJPEG camera; the server and recorder already run."""
    from tests.support.notify import NotifyListener

    sock = work / f"notify-{time.monotonic_ns()}.sock"
    listener = NotifyListener(sock)
    bus = work / f"bus-{time.monotonic_ns()}.jsonl"
    recorder = ns.popen([sys.executable, "-m", "gesture_teleop.tools.bus_recorder", "--lcm-url",
                         LCM_URL, "--out", str(bus)], cwd=ROOT, stdout=subprocess.PIPE,
                        stderr=subprocess.DEVNULL, text=True)  # fmt: skip
    assert recorder.stdout is not None
    recorder.stdout.readline()  # READY: subscribed
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(NOTIFY_SOCKET=str(sock), PYTHONPYCACHEPREFIX=str(pycache))
    argv = [str(BIN / "gesture-daemon"), "run", "--transport", "lcm", "--lcm-url", LCM_URL,
            "--source", f"http://127.0.0.1:{PORT}/stream.mjpg", "--profile", "husky_vx300",
            "--no-mirror", "--no-fetch", *extra]  # fmt: skip
    err = work / f"stderr-{time.monotonic_ns()}.txt"
    with err.open("w") as handle:
        t_exec, wall_exec = time.monotonic(), time.time()
        daemon = ns.popen(argv, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=handle)
        try:
            ready = listener.wait_for("READY=1", 60) - t_exec
            ready_wall = wall_exec + ready
            first = None
            deadline = time.monotonic() + 20
            while first is None and time.monotonic() < deadline:
                time.sleep(0.05)
                for line in bus.read_text().splitlines() if bus.exists() else ():
                    row = json.loads(line)
                    if row.get("type") == "BaseVelocity" and row["recv_wall"] >= ready_wall:
                        first = row["recv_wall"] - wall_exec
                        break
            time.sleep(1.0)  # a second of running: any per-frame noise shows too
        finally:
            os.kill(daemon.pid, signal.SIGTERM)
            daemon.wait(timeout=30)
            recorder.terminate()
            recorder.wait(timeout=10)
            listener.close()
    lines = err.read_text(errors="replace").splitlines()
    foreign = [line for line in lines if not OWN_LINE.match(line)]
    return {
        "ready_s": ready,
        "first_command_s": first if first is not None else float("nan"),
        "stderr_lines": len(lines),
        "foreign_lines": len(foreign),
        "foreign_sample": foreign[:5],
        "status": [t for t in listener.texts("STATUS=") if "model" in t][:1],
    }


def startup_runs(repeats: int, *extra: str, work: Path | None = None) -> dict:
    """One cold-bytecode start, then ``repeats`` warm ones; medians of the warm ones."""
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "bench"))
    from e2e import two_hand_video

    from tests.support.netns import NetNamespace

    with NetNamespace() as ns, tempfile.TemporaryDirectory(dir=work) as tmp:
        tmp_path = Path(tmp)
        video = two_hand_video(150, tmp_path / "two_hands.avi")
        server = ns.popen([sys.executable, "-m", "tests.support.mjpeg_server", "--video",
                           str(video), "--port", str(PORT), "--fps", "30", "--max-frames",
                           "150"], cwd=ROOT, stderr=subprocess.PIPE, text=True)  # fmt: skip
        assert server.stderr is not None
        server.stderr.readline()  # "serving ..."
        pycache = tmp_path / "pycache"
        try:
            cold = start_once(ns, video, tmp_path, pycache, *extra)
            warm = [start_once(ns, video, tmp_path, pycache, *extra) for _ in range(repeats)]
        finally:
            server.terminate()
            server.wait(timeout=10)

    def med(key: str) -> float:
        return statistics.median(r[key] for r in warm)

    return {
        "cold_bytecode": cold,
        "warm": warm,
        "ready_s": med("ready_s"),
        "first_command_s": med("first_command_s"),
        "stderr_lines": med("stderr_lines"),
        "foreign_lines": med("foreign_lines"),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--model-variant", default=None)
    parser.add_argument("-v", "--verbose", action="store_true", help="start the daemon with -v")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    if os.geteuid() != 0:
        print("startup: needs root (a private network namespace for TCP and multicast)")
        return 2
    extra = ["--model-variant", args.model_variant] if args.model_variant else []
    extra += ["--log-level", "debug"] if args.verbose else []
    print(f"load before: {os.getloadavg()}", flush=True)
    out = startup_runs(args.repeats, *extra)
    cold = out["cold_bytecode"]
    print(f"load after: {os.getloadavg()}")
    print(f"cold bytecode: READY {cold['ready_s']:.2f} s, first command "
          f"{cold['first_command_s']:.2f} s")  # fmt: skip
    for i, run in enumerate(out["warm"]):
        print(f"warm #{i}: READY {run['ready_s']:.2f} s, first command "
              f"{run['first_command_s']:.2f} s, stderr {run['stderr_lines']} lines "
              f"({run['foreign_lines']} not ours) {run['foreign_sample'][:2]}")  # fmt: skip
    print(f"warm median: exec -> READY=1 {out['ready_s']:.2f} s, exec -> first command "
          f"{out['first_command_s']:.2f} s (target <= 3 s); stderr {out['stderr_lines']:.0f} "
          f"lines, {out['foreign_lines']:.0f} not the daemon's own")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
