"""bench/e2e.py's issue-17 rows: overhead by CPU per frame, one-hand fps, second-hand
onset, endpoint CPU, start-up time, what --model-variant auto picks.

Each is a function called from e2e.main() (``perf_runs``) and turned into table rows
(``perf_rows``); run alone with ``bench/e2e.py --perf-only``. Methods:

* **overhead by CPU per frame**: bench/overhead.py (bare MediaPipe and the daemon with
  either tracker as fresh processes on the same two-hand frames; CPU from the process's
  own accounting after its ``running:`` line; ratios within a repeat, their median);
* **one-hand fps**: the daemon paced at 30 fps on the 1280x720 finger video as it is (one
  hand, 621 frames), full model, with and without the endpoint; fps from the frames whose
  commands reached the bus (bench/e2e.py ``paced_daemon``);
* **second-hand onset**: the ``second_hand`` reel (a left fist holds, a right palm
  appears four times) played like a camera: frames released at 30 fps into a newest-only
  slot, the daemon's tracker (parallel, the configured search cadence) on a worker thread
  taking the newest frame, the endpoint process running. Onset = wall time from the
  appearance frame's release to the end of the first ``detect`` that returns both hands;
  for ``palm_search_every`` 1 (a search on every frame, as MediaPipe's own tracker) and
  the default;
* **endpoint CPU**: bench/sim_rtf.py ``realtime_cpu`` (the real gesture-sim, Husky,
  realtime, a 30 Hz command stream);
* **start-up**: bench/startup.py (exec -> READY=1 and -> the first command from a camera
  frame, an MJPEG camera, models and bytecode cached; stderr lines that are not ours);
* **auto**: the variant ``--model-variant auto`` chose in a paced two-hand run, and its
  probe's medians.
"""

from __future__ import annotations

import math
import os
import re
import statistics
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("GESTURE_TELEOP_DATA") or ROOT.parent / "shared" / "data")
REEL = "second_hand"
BUDGET_MS = 100.0


def median(values) -> float:
    values = [v for v in values if v is not None and not math.isnan(v)]
    return float(statistics.median(values)) if values else math.nan


# -- second-hand onset --------------------------------------------------------------------


def _reel_frames() -> tuple[list[np.ndarray], list[int], float]:
    from gesture_teleop.tools.reels import ensure_reel, read_frames, read_truth

    built = ensure_reel(REEL, data_dir=DATA)
    truth = read_truth(built.truth)
    frames = read_frames(built.video)
    appear = sorted(s.first_frame for s in truth.segments if s.track.startswith("right_palm"))
    return frames, appear, float(truth.fps)


def camera_like_onsets(tracker, frames: list[np.ndarray], appear: list[int], fps: float):
    """Frames released at ``fps`` into a newest-only slot, ``tracker.detect`` on a worker
    thread; per appearance: release of that frame -> first detect with two hands, ms."""
    cond = threading.Condition()
    slot: list = [None]
    done: list[tuple[int, float, int]] = []  # (frame index, finished at, hands)
    finished = threading.Event()

    def work() -> None:
        while True:
            with cond:
                cond.wait_for(lambda: slot[0] is not None or finished.is_set())
                if slot[0] is None:
                    return
                index, image = slot[0]
                slot[0] = None
            hands = tracker.detect(image, int(index * 1000 / fps))
            done.append((index, time.monotonic(), len(hands)))

    worker = threading.Thread(target=work, daemon=True)
    worker.start()
    t0 = time.monotonic() + 0.2
    for index, image in enumerate(frames):
        time.sleep(max(0.0, t0 + index / fps - time.monotonic()))
        with cond:
            slot[0] = (index, image)
            cond.notify()
    time.sleep(0.5)
    finished.set()
    with cond:
        cond.notify()
    worker.join(timeout=10)
    onsets = []
    for first in appear:
        found = [t for i, t, n in done if i >= first and n == 2]
        onsets.append((min(found) - (t0 + first / fps)) * 1e3 if found else math.nan)
    processed = len(done)
    return {"onsets_ms": onsets, "processed": processed, "frames": len(frames)}


def second_hand_onsets(variant: str = "full", repeats: int = 3) -> dict:
    from gesture_teleop.daemon.config import PerceptionConfig
    from gesture_teleop.daemon.perception.models import ensure_models
    from gesture_teleop.daemon.perception.parallel_hands import (
        ParallelHandTracker,
        ParallelTrackingConfig,
    )

    frames, appear, fps = _reel_frames()
    model = ensure_models(variant=variant, allow_fetch=False).hand
    default_k = PerceptionConfig().palm_search_every
    out: dict = {"appear_frames": appear, "default_k": default_k}
    for k in sorted({1, default_k}):
        runs = []
        for _ in range(repeats):
            config = ParallelTrackingConfig(search_every=k)
            with ParallelHandTracker(model, config=config) as tracker:
                runs.append(camera_like_onsets(tracker, frames, appear, fps))
        every = [o for r in runs for o in r["onsets_ms"]]
        out[f"k{k}"] = {
            "onset_ms_median": median(every),
            "onset_ms_max": max(every, default=math.nan),
            "onsets_ms": every,
            "processed_fps": median(r["processed"] / (r["frames"] / fps) for r in runs),
        }
    return out


# -- the rest -----------------------------------------------------------------------------


def one_hand_fps(bus, work: Path, video: Path, repeats: int) -> dict:
    """The paced daemon (full model) on the 1280x720 finger video, with/without endpoint."""
    from e2e import paced_daemon

    out = {}
    for endpoint in (False, True):
        runs = []
        for i in range(repeats):
            folder = work / f"one_hand_{int(endpoint)}_{i}"
            folder.mkdir()
            runs.append(paced_daemon(bus, folder, video, endpoint=endpoint))
        out["endpoint" if endpoint else "alone"] = {
            "fps": median(r["fps"] for r in runs),
            "fps_runs": [r["fps"] for r in runs],
            "latency_p50": median(r["latency_p50"] for r in runs),
            "latency_p99": median(r["latency_p99"] for r in runs),
        }
    return out


AUTO_RE = re.compile(
    r"model variant auto: (full|lite) \(median frame full ([\d.]+) ms, lite ([\d.]+) ms"
)


def auto_choice(bus, work: Path, video: Path) -> dict:
    """--model-variant auto on the paced two-hand clip: what it picked and why."""
    from e2e import paced_daemon

    folder = work / "auto"
    folder.mkdir()
    row = paced_daemon(bus, folder, video, "--model-variant", "auto", endpoint=True)
    logs = list(folder.glob("*/daemon.log"))
    text = logs[0].read_text(errors="replace") if logs else ""
    match = AUTO_RE.search(text)
    return {
        "variant": match.group(1) if match else "?",
        "full_ms": float(match.group(2)) if match else math.nan,
        "lite_ms": float(match.group(3)) if match else math.nan,
        "fps": row["fps"],
    }


def perf_runs(bus, work: Path, two_hands: Path, finger_video: Path, repeats: int) -> dict:
    import overhead
    import sim_rtf
    import startup

    out: dict = {}
    print("  perf: overhead by CPU per frame", flush=True)
    out["overhead"] = overhead.overhead_runs(two_hands, "full", repeats, work, bus)
    out["overhead_lite"] = overhead.overhead_runs(two_hands, "lite", repeats, work, bus)
    print("  perf: one-hand fps (1280x720 finger video, paced)", flush=True)
    out["one_hand"] = one_hand_fps(bus, work, finger_video, repeats)
    print("  perf: second-hand onset (second_hand reel, camera-like, endpoint running)")
    from e2e import Run

    run = Run(bus, work, "onset_endpoint")
    run.start_endpoint()
    try:
        out["onset"] = second_hand_onsets("full", repeats)
        out["onset_lite"] = second_hand_onsets("lite", repeats)
    finally:
        run.finish(timeout=1)
    print("  perf: endpoint CPU (Husky, realtime, 30 Hz stream)", flush=True)
    # physics + state (the issue-17 figure: the view came later, issue 16), then as shipped
    # with the robot's view on at its default rate (its encoding is in this process)
    for key, extra in (("endpoint_cpu", ("--view-rate", "0")), ("endpoint_cpu_view", ())):
        cpu = [sim_rtf.realtime_cpu("husky_vx300", 10.0, "stream", None, *extra)
               for _ in range(repeats)]  # fmt: skip
        out[key] = {
            "cpu_pct": median(r["cpu_pct"] for r in cpu),
            "cpu_pct_runs": [r["cpu_pct"] for r in cpu],
            "state_hz": median(r["state_hz"] for r in cpu),
        }
    print("  perf: start-up", flush=True)
    out["startup"] = startup.startup_runs(repeats)
    print("  perf: --model-variant auto", flush=True)
    out["auto"] = auto_choice(bus, work, two_hands)
    return out


def perf_rows(perf: dict, bare_fps: float, single_fps: float, parallel_fps: float) -> list:
    """Table rows (name, value, note) for e2e's printout."""

    def verdict(ok: bool) -> str:
        return "met" if ok else "MISSED"

    rows = []
    for key, variant in (("overhead", "full"), ("overhead_lite", "lite")):
        o = perf.get(key)
        if not o:
            continue
        bare = o["bare"]
        for kind in ("single", "parallel"):
            ratio = o[kind]["cpu_ratio"]
            per = ", ".join(f"{r:.3f}" for r in o[kind]["cpu_ratio_per_repeat"])
            py = o[kind]["threads_ms_per_frame"].get("python", math.nan)
            py_bare = bare["threads_ms_per_frame"].get("python", math.nan)
            value = f"{o[kind]['cpu_ms_per_frame']:.2f} / {bare['cpu_ms_per_frame']:.2f} ms"
            note = f"{ratio:.3f}, <= 1.05: {verdict(ratio <= 1.05)} (repeats {per}); "
            note += f"python threads {py:.2f} vs {py_bare:.2f} ms"
            rows.append((f"(17.1) CPU/frame daemon {kind} / bare, {variant}", value, note))
    if bare_fps and single_fps:
        value = f"{single_fps / bare_fps:.3f}, {parallel_fps / bare_fps:.3f}"
        rows.append(("(17.1) fps daemon single / bare, parallel / bare", value, "no endpoint"))
    if "one_hand" in perf:
        alone, ep = perf["one_hand"]["alone"], perf["one_hand"]["endpoint"]
        value = f"{alone['fps']:.1f} / {ep['fps']:.1f}"
        note = f">= 30: {verdict(alone['fps'] >= 29.5)} / {verdict(ep['fps'] >= 29.5)}"
        note += f" (runs alone {', '.join(f'{f:.1f}' for f in alone['fps_runs'])})"
        rows.append(("(17.2) one hand 1280x720 paced, full: fps alone / + endpoint", value, note))
    for key, variant in (("onset", "full"), ("onset_lite", "lite")):
        on = perf.get(key)
        if not on:
            continue
        k = on["default_k"]
        d, one = on[f"k{k}"], on["k1"]
        value = f"{d['onset_ms_median']:.0f} / {d['onset_ms_max']:.0f} ms"
        note = f"<= 100: {verdict(d['onset_ms_max'] <= BUDGET_MS)}; k=1: "
        note += f"{one['onset_ms_median']:.0f} / {one['onset_ms_max']:.0f} ms; tracker "
        note += f"{d['processed_fps']:.1f} fps (k=1 {one['processed_fps']:.1f})"
        rows.append((f"(17.2) second-hand onset {variant}, k={k}: median / max", value, note))
    if "endpoint_cpu" in perf:
        e = perf["endpoint_cpu"]
        runs = ", ".join(f"{c:.1f}" for c in e["cpu_pct_runs"])
        note = f"<= 15 %: {verdict(e['cpu_pct'] <= 15)} (runs {runs}); "
        note += f"RobotState {e['state_hz']:.2f} Hz"
        rows.append(("(17.3) endpoint CPU, Husky realtime, 30 Hz stream, view off",
                     f"{e['cpu_pct']:.1f} % of a core", note))  # fmt: skip
    if "endpoint_cpu_view" in perf:
        e = perf["endpoint_cpu_view"]
        runs = ", ".join(f"{c:.1f}" for c in e["cpu_pct_runs"])
        rows.append(("(17.3) the same with the robot's view at its default rate",
                     f"{e['cpu_pct']:.1f} % of a core", f"(runs {runs}), renderer child "
                     "not included (bench/view_cost.py)"))  # fmt: skip
    if "startup" in perf:
        s = perf["startup"]
        value = f"{s['ready_s']:.2f} / {s['first_command_s']:.2f} s"
        note = f"<= 3 s: {verdict(s['first_command_s'] <= 3)}; cold bytecode "
        note += f"{s['cold_bytecode']['first_command_s']:.2f} s"
        rows.append(("(17.5) start-up warm, MJPEG camera: exec -> READY / command", value, note))
        value = f"{s['stderr_lines']:.0f}, {s['foreign_lines']:.0f}"
        note = f"only ours: {verdict(s['foreign_lines'] == 0)}"
        rows.append(("(17.5) stderr lines of a normal start, not ours", value, note))
    if "auto" in perf:
        a = perf["auto"]
        note = f"probe medians full {a['full_ms']:.1f} ms, lite {a['lite_ms']:.1f} ms; "
        note += f"{a['fps']:.1f} fps"
        rows.append(("(17.4) --model-variant auto picked (two hands, + endpoint)",
                     a["variant"], note))  # fmt: skip
    return rows
