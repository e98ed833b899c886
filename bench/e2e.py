"""End-to-end performance: the real daemon, the real endpoint, a real wire, one run.

    .venv/bin/python bench/e2e.py [--frames 300] [--repeats 2] [--skip-accuracy] [--json F]
    .venv/bin/python bench/e2e.py --paced-only [--repeats 3]   # the paced runs' spread

Everything runs on this machine in one invocation, as separate processes on one LCM udpm
bus (a private network namespace as root; the host with ttl=0 otherwise), recorded by
gesture_teleop.tools.bus_recorder:

1. **Overhead ratio.** Input: the first N frames of the real video
   videos/dex_retargeting/human_hand_video.mp4, resized to 640x480 and made two-handed
   as bench/perception.py does (the centre half beside its mirror image), written once
   to a temporary MJPG .avi. *Bare* = this process: decode (cv2) -> BGR->RGB ->
   HandLandmarker.detect_for_video (VIDEO mode, 2 hands, the daemon's model bundle).
   *Daemon* = `gesture-daemon run --as-fast-as-possible --profile husky_vx300` on the
   same file (decode, track, filter, classify, debounce, policy, encode, publish); its
   fps is counted from the distinct frame stamps of its commands on the bus. The
   overhead ratio uses `--hand-tracker single` (the same MediaPipe landmarker as bare);
   the default parallel tracker (daemon/perception/parallel_hands.py, one landmarker per
   hand on two cores) is reported against the same bare loop. Alternated bare / daemon
   single / daemon / daemon+endpoint, `--repeats` times; medians.
2. **Throughput** = the daemon with the endpoint (the sim's Endpoint loop, realtime,
   husky_vx300) running at the same time.
3. **Latency** capture -> wire: the daemon paced at the video's 30 fps with the endpoint
   running (full, then lite; then both again without the endpoint, as deployed, where
   the robot's controller does not share the daemon's cores); per frame, its capture
   (due) stamp -> the first of its commands received by the recorder.
   **Gesture onset -> first command**: on the husky_drive reel (paced, 30 fps), the
   reel's ground truth gives the frame where a gesture appears; latency = receive time
   of the first command showing it - that frame's capture time.
4. **Endpoint receive -> applied** (the endpoint's own measurement, every command of the
   paced runs), and **deadman stop time**: `kill -9` of the daemon mid-drive on the reel;
   time from the last BaseVelocity received to the endpoint's base_v < 0.01 m/s.
5. **--model lite vs full**: bare fps on the same frames, daemon fps, and accuracy on
   the shared labelled images (bench/accuracy.py's evaluate()).
6. **Issue 17** (bench/e2e_perf.py, ``--perf-only`` runs just these): the overhead by CPU
   per frame with both trackers (bench/overhead.py), one-hand fps on the 1280x720 finger
   video, the second-hand onset, the endpoint's CPU, start-up time and stderr lines,
   and what ``--model-variant auto`` picks.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("GESTURE_TELEOP_DATA") or ROOT.parent / "shared" / "data")
VIDEO = DATA / "videos/dex_retargeting/human_hand_video.mp4"
BIN = Path(sys.executable).parent
PROFILE = "husky_vx300"
SEED_000_FPS = 15.0
sys.path.insert(0, str(ROOT / "demo"))
sys.path.insert(0, str(ROOT / "bench"))

from e2e_perf import perf_rows, perf_runs  # noqa: E402
from report import by_type, frame_latencies, frame_origin_us, load  # noqa: E402
from teleop_demo import Bus, Tail, real_pid, stop_process, wait_until  # noqa: E402


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def machine() -> str:
    cpu = "unknown CPU"
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            cpu = line.split(":", 1)[1].strip()
            break
    return f"{os.cpu_count()} vCPU {cpu}, {platform.system()} {platform.release()}, " + (
        f"Python {platform.python_version()}"
    )


def pct(values, q) -> float:
    return float(np.percentile(values, q)) if len(values) else math.nan


# -- input --------------------------------------------------------------------------------


def two_hand_video(n_frames: int, out: Path) -> Path:
    """640x480 MJPG: the centre half of each frame beside its mirror (two real hands)."""
    capture = cv2.VideoCapture(str(VIDEO))
    fps = capture.get(cv2.CAP_PROP_FPS) or 30.0
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"MJPG"), fps, (640, 480))
    written = 0
    while written < n_frames:
        ok, image = capture.read()
        if not ok:
            break
        image = cv2.resize(image, (640, 480), interpolation=cv2.INTER_AREA)
        crop = image[:, 160:480]
        writer.write(np.ascontiguousarray(np.hstack([crop, cv2.flip(crop, 1)])))
        written += 1
    writer.release()
    capture.release()
    if written == 0:
        raise SystemExit(f"cannot read {VIDEO}")
    return out


# -- bare MediaPipe -----------------------------------------------------------------------


def bare_loop(video: Path, model: Path) -> dict:
    """decode -> RGB -> HandLandmarker.detect_for_video, every frame, this process."""
    import mediapipe as mp
    from mediapipe.tasks.python import BaseOptions, vision

    options = vision.HandLandmarkerOptions(
        base_options=BaseOptions(model_asset_path=str(model)),
        running_mode=vision.RunningMode.VIDEO,
        num_hands=2,
        min_hand_detection_confidence=0.5,
        min_hand_presence_confidence=0.5,
        min_tracking_confidence=0.5,
    )
    detect_ms, hands = [], []
    with vision.HandLandmarker.create_from_options(options) as landmarker:
        capture = cv2.VideoCapture(str(video))
        fps = capture.get(cv2.CAP_PROP_FPS) or 30.0
        index = 0
        begin = time.perf_counter()
        cpu_begin = time.process_time()
        while True:
            ok, image = capture.read()
            if not ok:
                break
            rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
            t = time.perf_counter()
            result = landmarker.detect_for_video(
                mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb), int(index * 1000 / fps)
            )
            detect_ms.append((time.perf_counter() - t) * 1e3)
            hands.append(len(result.hand_landmarks))
            index += 1
        elapsed = time.perf_counter() - begin
        cpu = time.process_time() - cpu_begin
        capture.release()
    return {
        "frames": index,
        "fps": index / elapsed,
        "cpu_ms_per_frame": cpu * 1e3 / index,
        "detect_ms_p50": pct(detect_ms, 50),
        "detect_ms_p99": pct(detect_ms, 99),
        "two_hand_frames": sum(1 for h in hands if h == 2),
    }


# -- processes on the bus -----------------------------------------------------------------


STOPPED_RE = re.compile(r"stopped \(([^)]*)\): (\d+) frames")


def daemon_frames(log: Path) -> int | None:
    match = STOPPED_RE.search(log.read_text(errors="replace"))
    return int(match.group(2)) if match else None


class Run:
    """One recorder (+ endpoint) (+ daemon) on the bus, in a work folder."""

    def __init__(self, bus: Bus, work: Path, name: str) -> None:
        self.bus = bus
        self.dir = work / name
        self.dir.mkdir(parents=True)
        self.path = self.dir / "bus.jsonl"
        self.recorder = bus.start(
            [sys.executable, "-m", "gesture_teleop.tools.bus_recorder", "--lcm-url",
             bus.lcm_url, "--out", str(self.path)],
            self.dir / "recorder.log",
        )  # fmt: skip
        self.tail = Tail(self.path)
        wait_until(self.path.exists, 30, "the recorder", [self.recorder])
        self.endpoint: subprocess.Popen | None = None
        self.daemon: subprocess.Popen | None = None

    def start_endpoint(self, robot: str = PROFILE) -> None:
        self.endpoint = self.bus.start(
            [sys.executable, __file__, "--endpoint-child", robot, "--lcm-url", self.bus.lcm_url],
            self.dir / "endpoint.log",
        )
        wait_until(
            lambda: self.tail.first("RobotState") is not None, 60, "RobotState", [self.endpoint]
        )

    def start_daemon(self, source: Path, *extra: str) -> None:
        self.daemon = self.bus.start(
            [str(BIN / "gesture-daemon"), "run", "--transport", "lcm", "--lcm-url",
             self.bus.lcm_url, "--source", str(source), "--profile", PROFILE, "--no-mirror",
             "--no-fetch", *extra],
            self.dir / "daemon.log",
        )  # fmt: skip

    def finish(self, timeout: float = 180.0) -> dict:
        """Wait for the daemon; stop the endpoint (its stats) and the recorder."""
        result: dict = {}
        if self.daemon is not None:
            try:
                result["daemon_rc"] = self.daemon.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                result["daemon_rc"] = stop_process(self.daemon)
            result["frames_logged"] = daemon_frames(self.dir / "daemon.log")
        time.sleep(0.5)
        if self.endpoint is not None:
            stop_process(self.endpoint)
            lines = (self.dir / "endpoint.log").read_text().strip().splitlines()
            stats = [json.loads(line) for line in lines if line.startswith("{")]
            result["endpoint"] = stats[-1] if stats else {}
        stop_process(self.recorder)
        result["groups"] = by_type(load(self.path))
        return result


def frame_stamps(groups: dict, n_frames: int | None) -> list[int]:
    """The daemon's frame stamps, in order: distinct command stamps (the final stops,
    stamped when sent, come after the last frame and are cut by the logged frame count;
    the holds before the robot grants the lease carry stamp 0)."""
    stamps = sorted({r["stamp_us"] for r in groups.get("BaseVelocity", []) if r["stamp_us"]})
    return stamps[:n_frames] if n_frames else stamps


def first_recv(groups: dict) -> dict[int, float]:
    first: dict[int, float] = {}
    for name in ("BaseVelocity", "ArmTarget", "Gripper", "HandJoints", "ModeState"):
        for r in groups.get(name, []):
            if r["stamp_us"] not in first or r["recv_wall"] < first[r["stamp_us"]]:
                first[r["stamp_us"]] = r["recv_wall"]
    return first


def cpu_samples(proc: subprocess.Popen, period: float = 0.1) -> list[tuple[float, float]]:
    """(wall time, CPU seconds of all its threads) of a running process until it exits."""
    tick = os.sysconf("SC_CLK_TCK")
    pid = real_pid(proc)
    samples = []
    while proc.poll() is None:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            break
        samples.append((time.time(), (int(fields[11]) + int(fields[12])) / tick))
        time.sleep(period)
    return samples


def fast_daemon(bus: Bus, work: Path, name: str, video: Path, endpoint: bool, *extra) -> dict:
    run = Run(bus, work, name)
    if endpoint:
        run.start_endpoint()
    run.start_daemon(video, "--as-fast-as-possible", *extra)
    time.sleep(0.2)  # `ip netns exec` has exec'd the daemon
    samples = cpu_samples(run.daemon)
    result = run.finish()
    stamps = frame_stamps(result["groups"], result["frames_logged"])
    recv = first_recv(result["groups"])
    span = (stamps[-1] - stamps[0]) / 1e6 if len(stamps) > 1 else math.nan
    latency = [(recv[s] * 1e6 - s) / 1e3 for s in stamps if s in recv]
    cpu_ms = math.nan
    if len(stamps) > 1 and len(samples) > 1:
        walls, cpus = zip(*samples, strict=True)
        first, last = stamps[0] / 1e6, min(stamps[-1] / 1e6, walls[-1])
        frames = sum(1 for s in stamps if s / 1e6 <= last) - 1
        spent = np.interp(last, walls, cpus) - np.interp(first, walls, cpus)
        cpu_ms = spent * 1e3 / frames if frames > 0 else math.nan
    return {
        "cpu_ms_per_frame": cpu_ms,
        "frames": len(stamps),
        "frames_logged": result["frames_logged"],
        "fps": (len(stamps) - 1) / span if span > 0 else math.nan,
        "latency_p50": pct(latency, 50),
        "latency_p99": pct(latency, 99),
        "rc": result["daemon_rc"],
        "endpoint": result.get("endpoint", {}),
    }


def paced_daemon(bus: Bus, work: Path, video: Path, *extra: str, endpoint: bool = True) -> dict:
    """The daemon at the video's own 30 fps (endpoint running unless told otherwise):
    capture -> wire latency."""
    run = Run(bus, work, "paced_video" + "_".join(extra) + ("" if endpoint else "_alone"))
    if endpoint:
        run.start_endpoint()
    run.start_daemon(video, *extra)
    result = run.finish()
    groups = result["groups"]
    latencies = frame_latencies(groups, frame_origin_us(groups))
    values = list(latencies.values())
    span = (max(latencies) - min(latencies)) / 1e6 if len(latencies) > 1 else math.nan
    return {
        "frames": len(values),
        "fps": (len(values) - 1) / span if span > 0 else math.nan,
        "latency_p50": pct(values, 50),
        "latency_p99": pct(values, 99),
        "latency_max": max(values, default=math.nan),
        "endpoint": result.get("endpoint", {}),
        "rc": result["daemon_rc"],
    }


def paced_repeats(bus: Bus, work: Path, video: Path, repeats: int) -> int:
    """`--paced-only`: the run-to-run spread of the paced latency."""
    for i in range(repeats):
        for variant in ("full", "lite"):
            for endpoint in (True, False):
                folder = work / f"paced{i}_{variant}_{int(endpoint)}"
                folder.mkdir()
                row = paced_daemon(bus, folder, video, "--model-variant", variant,
                                   endpoint=endpoint)  # fmt: skip
                print(f"  #{i} {variant:4s} {'endpoint' if endpoint else 'alone   '}: "
                      f"{row['frames']} frames, {row['fps']:.1f} fps, capture->wire p50 "
                      f"{row['latency_p50']:.1f} ms, p99 {row['latency_p99']:.1f} ms, "
                      f"max {row['latency_max']:.1f} ms", flush=True)  # fmt: skip
    return 0


def reel_onsets(bus: Bus, work: Path, *extra: str) -> dict:
    """husky_drive reel, paced: gesture onset (ground truth) -> first command showing it."""
    from gesture_teleop.tools.reels import ensure_reel, read_truth

    reel = ensure_reel("husky_drive", data_dir=DATA)
    truth = read_truth(reel.truth)
    starts: dict[str, float] = {}
    for segment in truth.segments:
        starts[segment.track] = min(starts.get(segment.track, math.inf), segment.start)
    run = Run(bus, work, "reel_onset" + "_".join(extra))
    run.start_endpoint()
    run.start_daemon(Path(reel.video), *extra)
    result = run.finish()
    groups = result["groups"]
    t0 = frame_origin_us(groups) / 1e6  # frame 0's capture time

    def first_after(type_name: str, predicate, after: float) -> float | None:
        times = [
            r["recv_wall"]
            for r in groups.get(type_name, [])
            if r["recv_wall"] >= after and r.get("valid", True) and predicate(r)
        ]
        return min(times) if times else None

    fist_on = t0 + starts["left_fist"]
    active = first_after("ModeState", lambda r: r["mode"] == "ACTIVE", fist_on)
    close_on = t0 + starts["right_fist"]
    close = first_after("Gripper", lambda r: r["action"] == "CLOSE", close_on)
    palm_on = t0 + starts["right_palm"]
    opened = first_after("Gripper", lambda r: r["action"] == "OPEN", palm_on)
    stamps = sorted(frame_latencies(groups, int(t0 * 1e6)))
    frames = len(stamps)
    return {
        "fps": frames / (max(stamps) / 1e6 - t0) if len(stamps) > 1 else math.nan,
        "left_fist_to_active_ms": (active - fist_on) * 1e3 if active else math.nan,
        "right_palm_to_open_ms": (opened - palm_on) * 1e3 if opened else math.nan,
        "right_fist_to_close_ms": (close - close_on) * 1e3 if close else math.nan,
        "endpoint": result.get("endpoint", {}),
        "rc": result["daemon_rc"],
    }


def switch_and_quit_times(bus: Bus, work: Path, variant: str) -> dict:
    """Issue 14: gesture switches of a resting hand and the two-palms quit, paced at 30 fps,
    real MediaPipe (``variant``: full | lite) on real hand photos; each time is from the
    reel's ground-truth onset (the first frame of the new shape, its capture time) to the
    receive time of the first command that shows it.

    * `switches` reel, husky_vx300: right palm -> fist -> first Gripper CLOSE (twice),
      fist -> pointing up -> first ModeState with the waist mode (LIFT bit),
      pointing up -> palm -> first Gripper OPEN;
    * `stretch_menu` reel, stretch (menu dwell 1.0 s so a loaded machine still gets through
      the menu; the quit does not depend on it): the two open palms' onset -> the first
      ModeState MENU after ACTIVE.
    """
    from gesture_teleop.tools.reels import ensure_reel, read_truth

    model = ("--model-variant", variant)
    starts: dict[str, float] = {}
    reel = ensure_reel("switches", data_dir=DATA)
    for segment in read_truth(reel.truth).segments:
        starts[segment.track] = min(starts.get(segment.track, math.inf), segment.start)
    run = Run(bus, work, f"switches_{variant}")
    run.start_endpoint()
    run.start_daemon(Path(reel.video), *model)
    groups = run.finish()["groups"]
    t0 = frame_origin_us(groups) / 1e6

    def first_after(type_name: str, predicate, after: float) -> float:
        times = [r["recv_wall"] for r in groups.get(type_name, [])
                 if r["recv_wall"] >= after and r.get("valid", True) and predicate(r)]  # fmt: skip
        return min(times) if times else math.nan

    lift = 2  # Subsystem.LIFT: the husky waist mode (PointingUp)
    close = lambda r: r["action"] == "CLOSE"  # noqa: E731
    opened = lambda r: r["action"] == "OPEN"  # noqa: E731
    onsets = {
        "palm_to_fist_close_ms": ("right_fist", "Gripper", close),
        "fist_to_pointing_mode_ms": ("right_point", "ModeState", lambda r: r["subsystems"] & lift),
        "pointing_to_palm_open_ms": ("right_palm_again", "Gripper", opened),
        "palm_to_fist_again_close_ms": ("right_fist_again", "Gripper", close),
    }
    result: dict = {}
    for key, (track, type_name, predicate) in onsets.items():
        onset = t0 + starts[track]
        result[key] = (first_after(type_name, predicate, onset) - onset) * 1e3
    stamps = sorted(frame_latencies(groups, int(t0 * 1e6)))
    result["switches_fps"] = len(stamps) / (stamps[-1] / 1e6 - t0) if stamps else math.nan

    menu = ensure_reel("stretch_menu", data_dir=DATA)
    palms = min(s.start for s in read_truth(menu.truth).segments if s.track == "left_palm")
    run = Run(bus, work, f"quit_{variant}")
    run.start_endpoint("stretch")
    run.start_daemon(Path(menu.video), "--profile", "stretch", "--gain", "menu.dwell_s=1.0",
                     *model)  # fmt: skip
    groups = run.finish(timeout=240.0)["groups"]
    t0 = frame_origin_us(groups) / 1e6
    onset = t0 + palms
    modes = groups.get("ModeState", [])
    # the quit: ACTIVE -> MENU after the palms' onset. ACTIVE must last until the palms: a
    # stop for frames older than frame_timeout also returns to the menu (a loaded machine).
    exits = [b["recv_wall"] for a, b in itertools.pairwise(modes)
             if a["mode"] == "ACTIVE" and b["mode"] == "MENU"]  # fmt: skip
    was_active = any(m["mode"] == "ACTIVE" for m in modes if m["recv_wall"] < onset)
    active_at_onset = was_active and not any(t < onset for t in exits)
    quits = [t for t in exits if t >= onset]
    quit_ms = (quits[0] - onset) * 1e3 if quits and active_at_onset else math.nan
    result["two_palms_quit_ms"] = quit_ms
    result["quit_was_active"] = active_at_onset
    stamps = sorted(frame_latencies(groups, int(t0 * 1e6)))
    result["quit_fps"] = len(stamps) / (stamps[-1] / 1e6 - t0) if stamps else math.nan
    return result


def switch_rows(results: dict[str, dict]) -> list[tuple[str, str, str]]:
    """Table rows for switch_and_quit_times results per model variant."""

    def verdict(value: float, limit: float) -> str:
        return f"<= {limit:.0f}: {'met' if value <= limit else 'MISSED'}"

    rows = []
    for variant, r in results.items():
        closes = (r["palm_to_fist_close_ms"], r["palm_to_fist_again_close_ms"])
        mode, opened, quit_ms = (
            r["fist_to_pointing_mode_ms"],
            r["pointing_to_palm_open_ms"],
            r["two_palms_quit_ms"],
        )
        quit_note = f"{verdict(quit_ms, 300)}; seed 002: 290 ms; at {r['quit_fps']:.1f} fps"
        if not r["quit_was_active"]:
            quit_note += "; not ACTIVE when the palms came (menu not completed, or a stall stop)"
        rows += [
            (f"switch palm -> fist -> CLOSE ({variant})",
             f"{closes[0]:.0f} / {closes[1]:.0f} ms", verdict(max(closes), 100)),
            (f"switch fist -> pointing: waist mode ({variant})", f"{mode:.0f} ms",
             f"{verdict(mode, 100)}; at {r['switches_fps']:.1f} fps"),
            (f"switch pointing -> palm -> OPEN ({variant})", f"{opened:.0f} ms",
             verdict(opened, 100)),
            (f"two palms -> MENU ({variant})", f"{quit_ms:.0f} ms", quit_note),
        ]  # fmt: skip
    return rows


def deadman(bus: Bus, work: Path, kill_at_s: float = 2.6) -> dict:
    """kill -9 the daemon while the reel drives the base; time until the base stands."""
    from gesture_teleop.tools.reels import ensure_reel

    reel = ensure_reel("husky_drive", data_dir=DATA)
    run = Run(bus, work, "deadman")
    run.start_endpoint()
    run.start_daemon(Path(reel.video))
    first = lambda: next(  # noqa: E731
        (r for r in run.tail.read() if r["type"] == "BaseVelocity"), None
    )
    wait_until(lambda: first() is not None, 60, "the first command", [run.daemon])
    t0 = first()["stamp_us"] / 1e6
    time.sleep(max(0.0, t0 + kill_at_s - time.time()))
    os.kill(real_pid(run.daemon), signal.SIGKILL)
    killed = time.time()
    time.sleep(1.5)
    result = run.finish()
    groups = result["groups"]
    last_cmd = max(r["recv_wall"] for r in groups["BaseVelocity"] if r["recv_wall"] <= killed)
    moving = [s for s in groups["RobotState"] if s["recv_wall"] <= killed]
    speed_at_kill = moving[-1]["base_v"] if moving else math.nan
    stood = [
        s["recv_wall"]
        for s in groups["RobotState"]
        if s["recv_wall"] > last_cmd and abs(s["base_v"]) < 0.01
    ]
    tripped = [
        s["recv_wall"]
        for s in groups["RobotState"]
        if s["recv_wall"] > last_cmd and s["watchdog"] == "TRIPPED"
    ]
    return {
        "speed_at_kill": speed_at_kill,
        "stop_ms": (min(stood) - last_cmd) * 1e3 if stood else math.nan,
        "tripped_ms": (min(tripped) - last_cmd) * 1e3 if tripped else math.nan,
    }


def endpoint_child(robot: str, lcm_url: str) -> int:
    """The sim endpoint (same loop as gesture-sim, realtime); prints its latency stats."""
    from gesture_teleop.protocol.transports import open_transport
    from gesture_teleop.sim_endpoint.config import EndpointConfig
    from gesture_teleop.sim_endpoint.endpoint import Endpoint

    transport = open_transport("lcm", url=lcm_url)
    endpoint = Endpoint(EndpointConfig(robot=robot), transport)
    signal.signal(signal.SIGTERM, lambda *_: endpoint.request_stop())
    stats = endpoint.run()
    print(json.dumps({"apply": stats.latency_summary_ms("apply"), "applied": stats.applied}))
    sys.stdout.flush()
    endpoint.close()
    transport.close()
    return 0


def accuracy(variant: str) -> dict:
    import accuracy as acc
    from gesture_teleop.daemon.perception.classifier import GestureClassifier
    from gesture_teleop.daemon.perception.models import ensure_models

    result = acc.evaluate(DATA, GestureClassifier.load(), ensure_models(variant=variant).hand)
    confusion = result["confusion"]
    per_class = {str(g): confusion[g][g] / sum(confusion[g].values()) for g in confusion}
    hands = sum(sum(c.values()) for c in confusion.values())
    correct = sum(confusion[g][g] for g in confusion)
    missed = sum(v for (g, is_no_hand), v in result["no_hand"].items() if not is_no_hand)
    return {"per_class": per_class, "overall": correct / hands, "hands": hands, "no_hand": missed}


def perf_only(bus: Bus, work: Path, video: Path, args) -> int:
    """``--perf-only``: the issue-17 rows alone (bench/e2e_perf.py)."""
    began, load_before = time.monotonic(), uptime()
    perf = perf_runs(bus, work, video, VIDEO, args.repeats)
    print(f"\nbefore: {load_before}\nafter: {uptime()}\nwall time "
          f"{time.monotonic() - began:.0f} s\n")  # fmt: skip
    table = perf_rows(perf, 0.0, 0.0, 0.0)
    width = max(len(r[0]) for r in table)
    for name, value, note in table:
        print(f"{name:<{width}}  {value:>26}  {note}")
    if args.json:
        out = {"machine": machine(), "uptime_before": load_before, "uptime_after": uptime()}
        args.json.write_text(json.dumps({**out, "perf": perf}, indent=2, default=str))
    return 0


# -- main ---------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300, help="frames of the video")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--skip-accuracy", action="store_true")
    parser.add_argument(
        "--paced-only",
        action="store_true",
        help="only the paced capture -> wire runs (both models, with and without the "
        "endpoint), --repeats times each",
    )
    parser.add_argument(
        "--switches-only",
        action="store_true",
        help="only the gesture switch and two-palms quit times (full and lite)",
    )
    parser.add_argument("--perf-only", action="store_true", help="only the issue-17 rows")
    parser.add_argument("--skip-perf", action="store_true", help="without the issue-17 rows")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--endpoint-child", metavar="ROBOT", help="(internal)")
    parser.add_argument("--lcm-url", help="(internal)")
    args = parser.parse_args(argv)
    if args.endpoint_child:
        return endpoint_child(args.endpoint_child, args.lcm_url)

    from gesture_teleop.daemon.perception.models import ensure_models

    began = time.monotonic()
    load_before = uptime()
    print(f"machine: {machine()}\nbefore: {load_before}", flush=True)
    models = {v: ensure_models(variant=v).hand for v in ("full", "lite")}
    out: dict = {"machine": machine(), "uptime_before": load_before}
    with tempfile.TemporaryDirectory(prefix="gt-e2e-") as tmp:
        work = Path(tmp)
        video = two_hand_video(args.frames, work / "two_hands.avi")
        bus = Bus.open()
        print(f"bus: {bus.describe()}", flush=True)
        if args.paced_only:
            try:
                return paced_repeats(bus, work, video, args.repeats)
            finally:
                bus.close()
        if args.switches_only:
            try:
                switches = {v: switch_and_quit_times(bus, work, v) for v in ("full", "lite")}
            finally:
                bus.close()
            print(f"after: {uptime()}")
            for name, value, note in switch_rows(switches):
                print(f"{name:<48}  {value:>14}  {note}")
            if args.json:
                args.json.write_text(json.dumps(switches, indent=2))
            return 0
        if args.perf_only:
            try:
                return perf_only(bus, work, video, args)
            finally:
                bus.close()
        rows: dict[str, list[dict]] = {}
        try:
            for i in range(args.repeats):
                for key, step in (
                    ("bare_full", lambda: bare_loop(video, models["full"])),
                    (
                        "daemon_full_single",
                        lambda i=i: fast_daemon(
                            bus, work, f"fs{i}", video, False, "--hand-tracker", "single"
                        ),
                    ),
                    ("daemon_full", lambda i=i: fast_daemon(bus, work, f"f{i}", video, False)),
                    ("daemon_full_ep", lambda i=i: fast_daemon(bus, work, f"fe{i}", video, True)),
                    ("bare_lite", lambda: bare_loop(video, models["lite"])),
                    (
                        "daemon_lite_ep",
                        lambda i=i: fast_daemon(
                            bus, work, f"le{i}", video, True, "--model-variant", "lite"
                        ),
                    ),
                ):
                    row = step()
                    rows.setdefault(key, []).append(row)
                    print(f"  {key:15s} #{i}: {row['fps']:.1f} fps ({row['frames']} frames)")
            paced = paced_daemon(bus, work, video)
            print(f"  paced video: p50 {paced['latency_p50']:.1f} ms", flush=True)
            lite_paced = paced_daemon(bus, work, video, "--model-variant", "lite")
            print(f"  paced lite: p50 {lite_paced['latency_p50']:.1f} ms", flush=True)
            # as deployed: the robot's controller runs elsewhere, not on the daemon's cores
            alone = paced_daemon(bus, work, video, endpoint=False)
            lite_alone = paced_daemon(bus, work, video, "--model-variant", "lite", endpoint=False)
            print(f"  paced alone: p99 {alone['latency_p99']:.1f} / "
                  f"{lite_alone['latency_p99']:.1f} ms", flush=True)  # fmt: skip
            onsets = reel_onsets(bus, work)
            print(f"  reel onsets: {onsets['right_fist_to_close_ms']:.0f} ms", flush=True)
            lite_onsets = reel_onsets(bus, work, "--model-variant", "lite")
            print(f"  lite onsets: {lite_onsets['right_fist_to_close_ms']:.0f} ms", flush=True)
            stop = deadman(bus, work)
            print(f"  deadman: {stop['stop_ms']:.0f} ms", flush=True)
            switches = {v: switch_and_quit_times(bus, work, v) for v in ("full", "lite")}
            perf = {} if args.skip_perf else perf_runs(bus, work, video, VIDEO, args.repeats)
        finally:
            bus.close()
    acc = {} if args.skip_accuracy else {v: accuracy(v) for v in ("full", "lite")}
    load_after = uptime()
    wall = time.monotonic() - began

    def med(key: str, field: str) -> float:
        return float(np.median([r[field] for r in rows[key]]))

    bare, single, daemon, daemon_ep = (
        med("bare_full", "fps"),
        med("daemon_full_single", "fps"),
        med("daemon_full", "fps"),
        med("daemon_full_ep", "fps"),
    )
    mp_ms = med("bare_full", "detect_ms_p50")
    apply = [r["endpoint"].get("apply", {}) for k in ("daemon_full_ep",) for r in rows[k]]
    apply += [r["endpoint"].get("apply", {}) for r in (paced, lite_paced, onsets)]
    apply_p50 = max((a.get("median", math.nan) for a in apply if a), default=math.nan)
    apply_p99 = max((a.get("p99", math.nan) for a in apply if a), default=math.nan)

    def verdict(ok: bool) -> str:
        return "met" if ok else "MISSED"

    bare_cpu, daemon_cpu, parallel_cpu = (
        med("bare_full", "cpu_ms_per_frame"),
        med("daemon_full_single", "cpu_ms_per_frame"),
        med("daemon_full", "cpu_ms_per_frame"),
    )
    cpu_ratio = bare_cpu / daemon_cpu
    lite_bare, lite_ep = med("bare_lite", "fps"), med("daemon_lite_ep", "fps")
    fast_p50, fast_p99 = med("daemon_full_ep", "latency_p50"), med("daemon_full_ep", "latency_p99")
    p50, p99 = paced["latency_p50"], paced["latency_p99"]
    lite_p50, lite_p99 = lite_paced["latency_p50"], lite_paced["latency_p99"]
    lite_ms = med("bare_lite", "detect_ms_p50")
    on_active = onsets["left_fist_to_active_ms"]
    on_open = onsets["right_palm_to_open_ms"]
    on_close = onsets["right_fist_to_close_ms"]
    first_full, first_lite = rows["bare_full"][0], rows["bare_lite"][0]
    table = [
        ("bare MediaPipe fps (full, its own 2-hand landmarker)", f"{bare:.1f}", ""),
        ("daemon fps, no endpoint, --hand-tracker single", f"{single:.1f}", ""),
        ("(1) overhead ratio daemon(single)/bare", f"{single / bare:.3f}",
         f">= 0.95: {verdict(single / bare >= 0.95)}"),
        ("daemon fps, no endpoint, parallel tracker (default)", f"{daemon:.1f}",
         f"{daemon / bare:.2f}x bare MediaPipe"),
        ("(2) daemon fps with endpoint, 640x480, 2 hands", f"{daemon_ep:.1f}",
         f">= 30: {verdict(daemon_ep >= 30)}"),
        ("    vs seed 000's 15 fps", f"{daemon_ep / SEED_000_FPS:.2f}x",
         f">= 2x: {verdict(daemon_ep >= 2 * SEED_000_FPS)}"),
        ("CPU ms per frame: bare / daemon single (load-robust)",
         f"{bare_cpu:.1f} / {daemon_cpu:.1f}",
         f"ratio bare/daemon {cpu_ratio:.3f} (>= 0.95: {verdict(cpu_ratio >= 0.95)})"),
        ("CPU ms per frame: daemon parallel", f"{parallel_cpu:.1f}", "spread over 2 cores"),
        ("MediaPipe per-frame time p50 (bare detect)", f"{mp_ms:.1f} ms", ""),
        ("(3) capture->wire p50, paced 30 fps + endpoint", f"{p50:.1f} ms",
         f"<= 1.15 x {mp_ms:.1f} = {1.15 * mp_ms:.1f}: {verdict(p50 <= 1.15 * mp_ms)}"),
        ("    capture->wire p99, paced", f"{p99:.1f} ms", f"<= 50: {verdict(p99 <= 50)}"),
        ("    paced run: frames processed, fps", f"{paced['frames']}, {paced['fps']:.1f}", ""),
        ("    lite: capture->wire p50 / p99, paced", f"{lite_p50:.1f} / {lite_p99:.1f} ms",
         f"<= 1.15 x {lite_ms:.1f} = {1.15 * lite_ms:.1f}: {verdict(lite_p50 <= 1.15 * lite_ms)};"
         f" p99 <= 50: {verdict(lite_p99 <= 50)}"),
        ("    lite paced run: frames, fps", f"{lite_paced['frames']}, {lite_paced['fps']:.1f}", ""),
        ("    without the endpoint on this machine: full p50 / p99",
         f"{alone['latency_p50']:.1f} / {alone['latency_p99']:.1f} ms",
         f"p99 <= 50: {verdict(alone['latency_p99'] <= 50)}"),
        ("    without the endpoint: lite p50 / p99",
         f"{lite_alone['latency_p50']:.1f} / {lite_alone['latency_p99']:.1f} ms",
         f"p99 <= 50: {verdict(lite_alone['latency_p99'] <= 50)}"),
        ("    release->wire p50/p99, as fast as possible", f"{fast_p50:.1f} / {fast_p99:.1f} ms",
         ""),
        ("(3) onset -> first command: left fist -> ACTIVE", f"{on_active:.0f} ms",
         f"<= 100: {verdict(on_active <= 100)}"),
        ("    right palm -> gripper OPEN", f"{on_open:.0f} ms",
         f"<= 100: {verdict(on_open <= 100)}"),
        ("    right fist (after palm) -> gripper CLOSE", f"{on_close:.0f} ms",
         f"<= 100: {verdict(on_close <= 100)}"),
        ("    reel run: fps", f"{onsets['fps']:.1f}", "paced at 30"),
        ("    lite: left fist -> ACTIVE / palm -> OPEN / fist -> CLOSE",
         f"{lite_onsets['left_fist_to_active_ms']:.0f} / {lite_onsets['right_palm_to_open_ms']:.0f}"
         f" / {lite_onsets['right_fist_to_close_ms']:.0f} ms",
         f"at {lite_onsets['fps']:.1f} fps"),
        ("(4) endpoint receive -> applied p50 / p99 (worst run)",
         f"{apply_p50:.2f} / {apply_p99:.2f} ms", "one tick is 4.2 ms"),
        ("    deadman: last command -> base_v < 0.01", f"{stop['stop_ms']:.0f} ms",
         f"from {stop['speed_at_kill']:.2f} m/s; watchdog tripped at {stop['tripped_ms']:.0f} ms"),
        ("lite: bare fps / daemon fps with endpoint", f"{lite_bare:.1f} / {lite_ep:.1f}",
         f"full: {bare:.1f} / {daemon_ep:.1f}"),
        ("lite: MediaPipe per-frame p50", f"{med('bare_lite', 'detect_ms_p50'):.1f} ms",
         f"full: {mp_ms:.1f} ms"),
        ("two-hand frames found, full / lite",
         f"{first_full['two_hand_frames']} / {first_lite['two_hand_frames']}",
         f"of {first_full['frames']}"),
    ]  # fmt: skip
    table += switch_rows(switches)
    table += perf_rows(perf, bare, single, daemon)
    for variant, a in acc.items():
        classes = ", ".join(f"{k} {v:.1%}" for k, v in sorted(a["per_class"].items()))
        table.append(
            (f"accuracy {variant} (detected hands)", f"{a['overall']:.1%} of {a['hands']}",
             f"{classes}; no hand on {a['no_hand']} gesture images")
        )  # fmt: skip
    print(f"\nafter: {load_after}\nwall time {wall:.0f} s\n")
    width = max(len(r[0]) for r in table)
    for name, value, note in table:
        print(f"{name:<{width}}  {value:>18}  {note}")
    out.update(
        {
            "uptime_after": load_after,
            "wall_s": wall,
            "rows": rows,
            "paced": paced,
            "lite_paced": lite_paced,
            "paced_alone": alone,
            "lite_paced_alone": lite_alone,
            "onsets": onsets,
            "lite_onsets": lite_onsets,
            "deadman": stop,
            "switches": switches,
            "perf": perf,
            "accuracy": acc,
            "table": table,
        }
    )
    if args.json:
        args.json.write_text(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
