"""The daemon's CPU per frame against bare MediaPipe's, on the same frames, in one run.

    .venv/bin/python bench/overhead.py [--frames 300] [--repeats 3] [--variant full]
    .venv/bin/python bench/overhead.py --profile DIR [--repeats 0]   # py-spy stacks too

Input: the two-hand 640x480 MJPG clip bench/e2e.py builds (the centre half of each frame
of videos/dex_retargeting/human_hand_video.mp4 beside its mirror image).

Each measurement is one fresh process on the same file:

* **bare**: this script's ``--bare-child``: decode (cv2) -> BGR->RGB -> mp.Image ->
  ``HandLandmarker.detect_for_video`` (VIDEO mode, 2 hands, the daemon's model bundle);
* **single**: ``gesture-daemon run --as-fast-as-possible --hand-tracker single`` over LCM
  (a private network namespace as root): decode, track, One Euro, classify, debounce,
  policy, encode, publish, heartbeats;
* **parallel**: the same with the default ``ParallelHandTracker``.

CPU per frame = (the process's CPU time, all threads, when it logged ``stopped``) - (its
CPU time when it logged ``running:``, i.e. after imports and model loading), divided by
the frames it logged at ``stopped``. Both kinds of process log those two lines, so
start-up and tear-down are excluded the same way for both (the log is polled every 5 ms,
so each end is read within a few ms of CPU). Tear-down is not per-frame work and it
differs: closing bare's two-hand landmarker and exiting took ~0.2 s of CPU here against
~0.1 s for the daemon, which had flattered the daemon by ~0.3 ms a frame over 300 frames
(``cpu_ms_per_frame_to_exit`` keeps the earlier figure, from ``wait4`` at exit).
Per-thread CPU (``/proc/PID/task``, sampled every 0.1 s and at ``stopped``) splits it into
MediaPipe's own graph threads and the Python threads. The order of
the three rotates from repeat to repeat; the ratios are taken within a repeat and their
median is reported, which is what stays put on a shared machine.

``--profile DIR`` records each kind once more under ``py-spy record`` (raw collapsed
stacks, viewable with speedscope or flamegraph.pl) and prints where the Python threads'
samples go, per frame. py-spy sees Python threads only: MediaPipe's graph threads
(``drishti``) do the inference and are the same for all three.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
PROFILE = "husky_vx300"
KINDS = ("bare", "single", "parallel")
RUNNING_RE = re.compile(r"running:")
STOPPED_RE = re.compile(r"stopped \(([^)]*)\): (\d+) frames")


# -- the bare child -----------------------------------------------------------------------


def bare_child(video: Path, model: Path, num_hands: int = 2) -> int:
    """decode -> RGB -> mp.Image -> detect_for_video, every frame (each step a function,
    so a profile names it); logs ``running:`` / ``stopped`` like the daemon."""
    import cv2
    import mediapipe as mp
    from mediapipe.tasks.python import BaseOptions, vision

    options = vision.HandLandmarkerOptions(
        base_options=BaseOptions(model_asset_path=str(model)),
        running_mode=vision.RunningMode.VIDEO,
        num_hands=num_hands,
        min_hand_detection_confidence=0.5,
        min_hand_presence_confidence=0.5,
        min_tracking_confidence=0.5,
    )

    def decode(capture):
        return capture.read()

    def to_image(bgr):
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        return mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb)

    def detect(landmarker, image, t_ms):
        return landmarker.detect_for_video(image, t_ms)

    with vision.HandLandmarker.create_from_options(options) as landmarker:
        capture = cv2.VideoCapture(str(video))
        fps = capture.get(cv2.CAP_PROP_FPS) or 30.0
        print("bare running: detect_for_video", file=sys.stderr, flush=True)
        index = 0
        while True:
            ok, image = decode(capture)
            if not ok:
                break
            detect(landmarker, to_image(image), int(index * 1000 / fps))
            index += 1
        capture.release()
        print(f"bare stopped (end of source): {index} frames", file=sys.stderr, flush=True)
    return 0


# -- measuring one process ----------------------------------------------------------------


def _proc_cpu(path: str, tick: int) -> float:
    fields = Path(path).read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / tick


def _minor_faults(path: str) -> int:
    """Page faults without I/O (fresh pages: the allocator's doing, daemon/allocator.py)."""
    return int(Path(path).read_text().rsplit(")", 1)[1].split()[7])


def _threads(pid: int, tick: int) -> dict[int, tuple[str, float]]:
    out = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        try:
            text = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
            name = text[text.index("(") + 1 : text.rindex(")")]
            out[int(tid)] = (name, _proc_cpu(f"/proc/{pid}/task/{tid}/stat", tick))
        except (OSError, ValueError):
            continue
    return out


def thread_group(name: str) -> str:
    """MediaPipe's graph threads are called ``drishti*``; the rest are Python threads
    (they keep the process's name)."""
    return "mediapipe graph" if name.startswith("drishti") else "python"


def measure(argv: list[str], log: Path, bus=None, timeout_s: float = 600.0) -> dict:
    """Run one process to its end: loop CPU per frame (see the module docstring)."""
    tick = os.sysconf("SC_CLK_TCK")
    full = list(argv)
    if bus is not None and bus.namespace:
        full = ["ip", "netns", "exec", bus.namespace, *full]
    with log.open("w") as handle:
        proc = subprocess.Popen(full, cwd=ROOT, stdout=handle, stderr=subprocess.STDOUT)
    pid = proc.pid  # `ip netns exec` execs the program in place
    began = time.monotonic()
    cpu0 = cpu1 = t0 = t1 = None
    faults0 = faults1 = 0
    at_start: dict[int, tuple[str, float]] = {}
    last: dict[int, tuple[str, float]] = {}
    next_threads = 0.0
    usage = None
    seen = 0  # how much of the log was read
    text = ""
    while True:
        done, status, usage = os.wait4(pid, os.WNOHANG)
        if done:
            break
        now = time.monotonic()
        if now - began > timeout_s:
            proc.kill()
        with log.open(errors="replace") as handle:  # only what was added since the last look
            handle.seek(seen)
            new_text = handle.read()
        seen += len(new_text.encode())
        text += new_text
        try:
            if cpu0 is None and RUNNING_RE.search(text):
                cpu0, at_start, t0 = _proc_cpu(f"/proc/{pid}/stat", tick), _threads(pid, tick), now
                faults0 = _minor_faults(f"/proc/{pid}/stat")
            elif cpu0 is not None and cpu1 is None and STOPPED_RE.search(text):
                cpu1, t1 = _proc_cpu(f"/proc/{pid}/stat", tick), now
                faults1 = _minor_faults(f"/proc/{pid}/stat")
                last.update(_threads(pid, tick))
            elif cpu0 is not None and cpu1 is None and now >= next_threads:
                last.update(_threads(pid, tick))
                next_threads = now + 0.1
        except OSError:  # exited in between: wait4 reaps it next
            continue
        time.sleep(0.005)
    rc = proc.returncode = os.waitstatus_to_exitcode(status)
    wall = (t1 or time.monotonic()) - (t0 or began)
    text = log.read_text(errors="replace")
    stopped = STOPPED_RE.search(text)
    frames = int(stopped.group(2)) if stopped else 0
    nan = float("nan")
    result = {"rc": rc, "frames": frames, "cpu_ms_per_frame": nan, "fps": nan}
    result["cpu_ms_per_frame_to_exit"] = nan
    if usage is None or cpu0 is None or frames == 0:
        return result
    to_exit = usage.ru_utime + usage.ru_stime - cpu0
    cpu = to_exit if cpu1 is None else cpu1 - cpu0
    groups: dict[str, float] = collections.defaultdict(float)
    for tid, (name, value) in last.items():
        groups[thread_group(name)] += value - at_start.get(tid, (name, 0.0))[1]
    result.update(
        cpu_ms_per_frame=cpu * 1e3 / frames,
        cpu_ms_per_frame_to_exit=to_exit * 1e3 / frames,
        fps=frames / wall,
        threads_ms_per_frame={k: v * 1e3 / frames for k, v in sorted(groups.items())},
        minor_faults_per_frame=(faults1 - faults0) / frames if cpu1 is not None else nan,
    )
    return result


def command(kind: str, video: Path, variant: str, lcm_url: str, models: dict) -> list[str]:
    if kind == "bare":
        return [sys.executable, __file__, "--bare-child", str(video), "--model",
                str(models[variant])]  # fmt: skip
    argv = [str(BIN / "gesture-daemon"), "run", "--transport", "lcm", "--lcm-url", lcm_url,
            "--source", str(video), "--profile", PROFILE, "--no-mirror", "--no-fetch",
            "--as-fast-as-possible", "--model-variant", variant]  # fmt: skip
    return argv + (["--hand-tracker", "single"] if kind == "single" else [])


def overhead_runs(video: Path, variant: str, repeats: int, work: Path, bus) -> dict:
    """``repeats`` x (bare, single, parallel), order rotated; per-kind rows and ratios."""
    from gesture_teleop.daemon.perception.models import ensure_models

    models = {variant: ensure_models(variant=variant).hand}
    rows: dict[str, list[dict]] = {k: [] for k in KINDS}
    for i in range(repeats):
        order = KINDS[i % 3 :] + KINDS[: i % 3]
        for kind in order:
            argv = command(kind, video, variant, bus.lcm_url, models)
            row = measure(argv, work / f"{kind}_{variant}_{i}.log", bus)
            rows[kind].append(row)
            print(f"  #{i} {variant} {kind:8s}: {row['cpu_ms_per_frame']:.2f} ms CPU/frame, "
                  f"{row['fps']:.1f} fps, {row['frames']} frames, "
                  f"{row.get('minor_faults_per_frame', float('nan')):.0f} minor faults/frame, "
                  f"threads {row.get('threads_ms_per_frame')}", flush=True)  # fmt: skip
    return summarise(rows)


def summarise(rows: dict[str, list[dict]]) -> dict:
    def med(kind: str, key: str = "cpu_ms_per_frame") -> float:
        return statistics.median(r[key] for r in rows[kind])

    out: dict = {"rows": rows}
    for kind in KINDS:
        out[kind] = {
            "cpu_ms_per_frame": med(kind),
            "cpu_ms_per_frame_to_exit": med(kind, "cpu_ms_per_frame_to_exit"),
            "fps": med(kind, "fps"),
        }
        groups = collections.defaultdict(list)
        for r in rows[kind]:
            for g, v in r.get("threads_ms_per_frame", {}).items():
                groups[g].append(v)
        out[kind]["threads_ms_per_frame"] = {g: statistics.median(v) for g, v in groups.items()}
    for kind in ("single", "parallel"):
        ratios = [
            d["cpu_ms_per_frame"] / b["cpu_ms_per_frame"]
            for d, b in zip(rows[kind], rows["bare"], strict=True)
        ]
        out[kind]["cpu_ratio_per_repeat"] = ratios
        out[kind]["cpu_ratio"] = statistics.median(ratios)
    return out


# -- profiles -----------------------------------------------------------------------------

# (bucket, frame-name prefixes): the first bucket with a frame in the stack wins, so the
# order runs from specific to general.
# fmt: off
BUCKETS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("garbage collection", ("gc_collect_main",)),
    ("decode (cv2)", ("VideoFileSource.read", "bare_child.<locals>.decode")),
    ("BGR->RGB, mp.Image", ("to_rgb ", "to_mp_image ", "mp_image ", "Image.__init__ ",
                            "bare_child.<locals>.to_image")),
    ("landmarks -> arrays, handedness", ("HandTracker.observations", "_hand_of ",
                                         "label_hands ")),
    ("MediaPipe call (Python side, hand-off)", ("HandLandmarker.detect_for_video",
                                                "dispatch_and_free")),
    ("slot tracker (pool, masks, duplicates)", ("SlotHandTracker.detect", "_Slot.")),
    ("One Euro filter", ("HandFilterBank.apply",)),
    ("classifier (features + MLP)", ("GestureClassifier.classify_batch",)),
    ("debounce", ("HandDebouncers.apply",)),
    ("policy", ("ProfilePolicy.step",)),
    ("encode + publish", ("Publisher.publish_commands", "TeleopLoop._heartbeat")),
    ("loop, stats, status", ("TeleopLoop.run",)),
)
# fmt: on
LOOP_MARKERS = ("TeleopLoop.run", "bare_child.<locals>.")
START_UP = ("_find_and_load", "create_from_options", "_Slot.__init__", "_Slot.ready_to_search")
WAITS = ("Condition.wait", "Event.wait", "Future.result", "select ", "sleep ")


def bucket_of(thread: str, frames: list[str]) -> str | None:
    """The bucket of one sample's stack (root first); None: start-up, shutdown or a wait."""
    names = [re.sub(r"0x[0-9a-f]+ ", "", f) for f in frames]
    if any(n.startswith(START_UP) for n in names) or any(n.startswith(WAITS) for n in names[-3:]):
        return None
    if "MainThread" in thread and not any(n.startswith(LOOP_MARKERS) for n in names):
        return None
    for bucket, prefixes in BUCKETS:
        if any(n.startswith(prefixes) for n in names):
            return bucket
    return "other" if "MainThread" in thread else None


def profile_buckets(raw: Path) -> collections.Counter:
    counts: collections.Counter = collections.Counter()
    for line in raw.read_text().splitlines():
        if not line.strip():
            continue
        stack, _, n = line.rpartition(" ")
        thread, *frames = stack.split(";")
        counts[bucket_of(thread, frames)] += int(n)
    return counts


def profile_runs(video: Path, variant: str, out_dir: Path, bus, native: bool, rate: int) -> dict:
    """Each kind once under py-spy: raw stacks in ``out_dir``, samples per frame by bucket."""
    from gesture_teleop.daemon.perception.models import ensure_models

    spy = shutil.which("py-spy", path=str(BIN)) or shutil.which("py-spy")
    if spy is None:
        raise SystemExit("py-spy is missing: uv sync --all-extras (it is in the dev group)")
    models = {variant: ensure_models(variant=variant).hand}
    out_dir.mkdir(parents=True, exist_ok=True)
    table: dict[str, dict[str, float]] = {}
    for kind in KINDS:
        raw = out_dir / f"{kind}_{variant}.txt"
        spy_argv = [spy, "record", "-r", str(rate), "-f", "raw", "-o", str(raw), "--threads"]
        spy_argv += ["--native"] if native else []  # native: py-spy tells waits by the OS state
        argv = [*spy_argv, "--", *command(kind, video, variant, bus.lcm_url, models)]
        full = ["ip", "netns", "exec", bus.namespace, *argv] if bus.namespace else argv
        log = out_dir / f"{kind}_{variant}.log"
        with log.open("w") as handle:
            subprocess.run(full, cwd=ROOT, stdout=handle, stderr=subprocess.STDOUT, check=False)
        stopped = STOPPED_RE.search(log.read_text(errors="replace"))
        frames = int(stopped.group(2)) if stopped else 0
        counts = profile_buckets(raw) if raw.exists() else collections.Counter()
        per_frame = 1e3 / rate / max(frames, 1)  # ms of one thread's samples per frame
        table[kind] = {b: n * per_frame for b, n in counts.items() if b is not None}
        print(f"  profiled {kind}: {frames} frames, {sum(counts.values())} samples -> {raw}")
    return table


def print_profile(table: dict[str, dict[str, float]]) -> None:
    buckets = [b for b, _ in BUCKETS] + ["other"]
    print("\nPython threads' samples, ms per frame (profiler-inflated; compare columns):")
    print(f"{'bucket':42s}" + "".join(f"{k:>10s}" for k in KINDS))
    for b in buckets:
        if any(table[k].get(b) for k in KINDS):
            print(f"{b:42s}" + "".join(f"{table[k].get(b, 0.0):10.2f}" for k in KINDS))
    print(f"{'total':42s}" + "".join(f"{sum(table[k].values()):10.2f}" for k in KINDS))


# -- main ---------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--variant", choices=("full", "lite"), default="full")
    parser.add_argument("--profile", type=Path, metavar="DIR", help="also profile with py-spy")
    parser.add_argument(
        "--python-only", action="store_true", help="py-spy without --native (no C frames)"
    )
    parser.add_argument("--rate", type=int, default=100, help="py-spy samples per second")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--bare-child", type=Path, metavar="VIDEO", help="(internal)")
    parser.add_argument("--model", type=Path, help="(internal)")
    args = parser.parse_args(argv)
    if args.bare_child:
        return bare_child(args.bare_child, args.model)

    sys.path.insert(0, str(ROOT / "demo"))
    sys.path.insert(0, str(ROOT / "bench"))
    from e2e import machine, two_hand_video, uptime
    from teleop_demo import Bus

    print(f"machine: {machine()}\nbefore: {uptime()}", flush=True)
    out: dict = {"machine": machine(), "uptime_before": uptime()}
    with tempfile.TemporaryDirectory(prefix="gt-overhead-") as tmp:
        work = Path(tmp)
        video = two_hand_video(args.frames, work / "two_hands.avi")
        bus = Bus.open()
        try:
            if args.repeats > 0:
                out["overhead"] = overhead_runs(video, args.variant, args.repeats, work, bus)
            if args.profile:
                out["profile"] = profile_runs(
                    video, args.variant, args.profile, bus, not args.python_only, args.rate
                )
        finally:
            bus.close()
    out["uptime_after"] = uptime()
    print(f"after: {out['uptime_after']}")
    if "overhead" in out:
        s = out["overhead"]
        print(f"\nCPU ms per frame, medians of {args.repeats} ({args.variant} model):")
        for kind in KINDS:
            extra = ""
            if kind != "bare":
                per = ", ".join(f"{r:.3f}" for r in s[kind]["cpu_ratio_per_repeat"])
                extra = f"  ratio to bare {s[kind]['cpu_ratio']:.3f} (per repeat {per})"
            print(f"  {kind:8s} {s[kind]['cpu_ms_per_frame']:6.2f} ms  "
                  f"{s[kind]['threads_ms_per_frame']}{extra}")  # fmt: skip
    if "profile" in out:
        print_profile(out["profile"])
    if args.json:
        args.json.write_text(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
