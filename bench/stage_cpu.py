"""Where the daemon's CPU goes, per stage and per thread, in ms of CPU per frame.

    .venv/bin/python bench/stage_cpu.py [--frames 300] [--hand-tracker single] [--variant full]
    .venv/bin/python bench/stage_cpu.py --child -- <gesture-daemon run arguments>  # (internal)

The daemon runs as it does in bench/overhead.py (``gesture-daemon run --as-fast-as-possible``
on the two-hand 640x480 clip, LCM in a private network namespace as root), in a process
whose stages are timed with ``time.thread_time()`` on the main thread: each row is the CPU
that thread spent inside that function (inclusive: a caller's row contains its callees'),
divided by the frames. Per-thread CPU (``/proc/self/task``) at the end of the loop splits the
rest: MediaPipe's graph (``drishti``), each Python thread by name, and the unnamed native
threads (codec, OpenCV and LiteRT pools), and the process's minor page faults per frame
(fresh pages: see daemon/allocator.py). The clock calls cost about 1 us each, a few tens of
us per frame in all; rows are exact, not sampled, so an A/B of two trees (``PYTHONPATH``) can
be read row by row even on a loaded machine. bench/overhead.py gives the ratio to bare
MediaPipe; this gives the reasons.
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# (module, class or None, function): the stages of one frame, outermost first
STAGES = (
    ("gesture_teleop.daemon.loop", "TeleopLoop", "_run"),
    ("gesture_teleop.daemon.feeds", "FastFeed", "wait"),
    ("gesture_teleop.daemon.loop", "TeleopLoop", "process"),
    ("gesture_teleop.daemon.pipeline", "Perception", "track"),
    ("gesture_teleop.daemon.perception.parallel_hands", "SlotHandTracker", "detect"),
    ("gesture_teleop.daemon.perception.hands", "HandTracker", "detect"),
    ("gesture_teleop.daemon.perception.parallel_hands", None, "to_rgb"),
    ("gesture_teleop.daemon.perception.parallel_hands", None, "mp_image"),
    ("gesture_teleop.daemon.perception.parallel_hands", "_Slot", "infer"),
    ("gesture_teleop.daemon.perception.parallel_hands", None, "_hand_of"),
    ("gesture_teleop.daemon.perception.parallel_hands", None, "_hands_of"),
    ("gesture_teleop.daemon.perception.parallel_hands", "SerialHandTracker", "_probe"),
    ("gesture_teleop.daemon.perception.parallel_hands", "SerialHandTracker", "_hand_over"),
    ("gesture_teleop.daemon.perception.parallel_hands", None, "label_hands"),
    ("gesture_teleop.daemon.perception.classifier", "GestureClassifier", "classify_batch"),
    ("gesture_teleop.daemon.perception.classifier", None, "hand_features_batch"),
    ("gesture_teleop.daemon.perception.mlp", "Ensemble", "predict_proba"),
    ("gesture_teleop.daemon.perception.filters", "HandFilterBank", "apply"),
    ("gesture_teleop.daemon.perception.debounce", "HandDebouncers", "apply"),
    ("gesture_teleop.daemon.perception.operator_frame", "OperatorFrame", "apply"),
    ("gesture_teleop.daemon.policy.engine", "ProfilePolicy", "step"),
    ("gesture_teleop.daemon.loop", "TeleopLoop", "_send"),
    ("gesture_teleop.daemon.publisher", "Publisher", "publish_commands"),
    ("gesture_teleop.daemon.loop", "TeleopLoop", "_holds"),
    ("gesture_teleop.daemon.loop", "TeleopLoop", "_heartbeat"),
    ("gesture_teleop.daemon.loop", "TeleopLoop", "_poll_robot"),
    ("gesture_teleop.daemon.loop", "TeleopLoop", "snapshot"),
)


def _per_thread() -> dict[int, tuple[str, float]]:
    names = {t.native_id: t.name for t in threading.enumerate()}
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            text = Path(f"/proc/self/task/{tid}/stat").read_text()
        except OSError:
            continue
        comm = text[text.index("(") + 1 : text.rindex(")")]
        fields = text.rsplit(")", 1)[1].split()
        name = names.get(int(tid)) or ("drishti" if comm.startswith("drishti") else "native")
        out[int(tid)] = (name, (int(fields[11]) + int(fields[12])) / tick)
    return out


def child(argv: list[str]) -> int:
    """Run ``gesture-daemon run ARGV`` with the stages timed; print the table at the end."""
    import importlib

    main_thread = threading.get_ident()
    spent: dict[str, float] = collections.defaultdict(float)
    calls: collections.Counter = collections.Counter()

    def timed(owner, name: str, label: str) -> None:
        original = getattr(owner, name)

        def wrapper(*args, **kwargs):
            if threading.get_ident() != main_thread:
                return original(*args, **kwargs)
            begin = time.thread_time()
            try:
                return original(*args, **kwargs)
            finally:
                spent[label] += time.thread_time() - begin
                calls[label] += 1

        setattr(owner, name, wrapper)

    for module_name, class_name, name in STAGES:
        module = importlib.import_module(module_name)
        owner = getattr(module, class_name, None) if class_name else module
        if owner is not None and hasattr(owner, name):  # (a tree without it: an A/B)
            timed(owner, name, f"{class_name}.{name}" if class_name else name)
    print(f"TREE {Path(module.__file__).parents[2]}", flush=True)

    from gesture_teleop.daemon.loop import TeleopLoop

    threads: dict[str, dict[int, tuple[str, float]]] = {}
    run = TeleopLoop.run

    faults: dict[str, int] = {}

    def minor_faults() -> int:  # the process's page faults without I/O (fresh pages)
        return int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[7])

    def run_measured(self):
        threads["start"] = _per_thread()
        faults["start"] = minor_faults()
        try:
            return run(self)
        finally:
            threads["end"] = _per_thread()
            faults["end"] = minor_faults()

    TeleopLoop.run = run_measured
    from gesture_teleop.daemon.cli import main

    sys.argv = ["gesture-daemon", "run", *argv]
    rc = main()
    frames = calls["TeleopLoop.process"]
    print(f"STAGES frames={frames}", flush=True)
    if frames:
        groups: dict[str, float] = collections.defaultdict(float)
        start = threads.get("start", {})
        for tid, (name, cpu) in threads.get("end", {}).items():
            groups[re.sub(r"\d+", "N", name)] += cpu - start.get(tid, (name, 0.0))[1]
        for group, cpu in sorted(groups.items()):
            print(f"THREAD {cpu * 1e3 / frames:8.3f} {group}")
        if faults:
            print(f"THREAD {(faults['end'] - faults['start']) / frames:8.3f} minor-faults")
        for _, class_name, name in STAGES:
            label = f"{class_name}.{name}" if class_name else name
            if calls[label]:
                per = spent[label] * 1e3 / frames
                print(f"STAGE {per:8.3f} {calls[label] / frames:6.2f} {label}")
    return rc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--hand-tracker", choices=("single", "parallel"), default="single")
    parser.add_argument("--variant", choices=("full", "lite"), default="full")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--child", action="store_true", help="(internal)")
    parser.add_argument("rest", nargs="*")
    args = parser.parse_args(argv)
    if args.child:
        return child(args.rest)

    sys.path.insert(0, str(ROOT / "demo"))
    sys.path.insert(0, str(ROOT / "bench"))
    from e2e import machine, two_hand_video, uptime
    from teleop_demo import Bus

    print(f"machine: {machine()}\nbefore: {uptime()}", flush=True)
    rows: dict[str, list[float]] = collections.defaultdict(list)
    with tempfile.TemporaryDirectory(prefix="gt-stages-") as tmp:
        video = two_hand_video(args.frames, Path(tmp) / "two_hands.avi")
        bus = Bus.open()
        try:
            for repeat in range(args.repeats):
                daemon = ["--transport", "lcm", "--lcm-url", bus.lcm_url, "--source", str(video),
                          "--profile", "husky_vx300", "--no-mirror", "--no-fetch",
                          "--as-fast-as-possible", "--model-variant", args.variant,
                          "--hand-tracker", args.hand_tracker]  # fmt: skip
                argv = [sys.executable, __file__, "--child", "--", *daemon]
                if bus.namespace:
                    argv = ["ip", "netns", "exec", bus.namespace, *argv]
                out = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, check=False)
                for line in out.stdout.splitlines():
                    kind, _, rest = line.partition(" ")
                    if kind == "TREE" and repeat == 0:
                        print(f"tree: {rest}")
                    if kind in ("THREAD", "STAGE"):
                        value, *_, label = rest.split()
                        rows[f"{kind.lower()} {label}"].append(float(value))
                if not any(k.startswith("stage") for k in rows):
                    print(out.stdout[-2000:], out.stderr[-2000:])
                    return 1
        finally:
            bus.close()
    print(f"after: {uptime()}")
    print(
        f"\nms of CPU per frame ({args.hand_tracker}, {args.variant}; medians of {args.repeats}):"
    )
    for label, values in rows.items():
        print(f"  {sorted(values)[len(values) // 2]:7.3f}  {label}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
