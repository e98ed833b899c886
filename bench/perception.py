"""Per-frame cost of the perception stage on the real videos, at 640x480 with two hands.

    .venv/bin/python bench/perception.py [--max-frames N] [--variants full lite]

Frames: every frame of ../shared/data/videos/*.mp4, decoded once up front (decoding is
not timed), resized to 640x480. The videos show one hand, so each benchmark frame is the
centre half of that frame (columns 160-479) beside its horizontal mirror image: a real
640x480 image with a left and a right hand of the same size as in the source. Frames
where MediaPipe finds fewer hands are counted and reported.

Timed steps, each frame, in one run (time.perf_counter_ns):
- mediapipe: HandLandmarker.detect_for_video alone (MediaPipe's own time);
- tracking: HandTracker work around it (BGR->RGB + mp.Image, result -> observations,
  handedness continuity) plus the mediapipe step = what HandTracker.detect costs;
- filter: HandFilterBank.apply (One Euro, both hands);
- classify: GestureClassifier.classify_batch + HandDebouncers.apply, if the classifier
  module is present (else reported as absent);
- stage: the sum, image in -> filtered, classified Observation out.
Each step is timed twice: wall time, and this process's CPU time (all threads,
time.process_time_ns). On a shared machine the wall time includes waiting for a core;
the CPU time is the cost itself. Target: filter + classify under 3 % of the mediapipe step.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"


def mirror_pair(image: np.ndarray) -> np.ndarray:
    crop = image[:, 160:480]
    return np.ascontiguousarray(np.hstack([crop, cv2.flip(crop, 1)]))


def load_frames(max_frames: int) -> list[tuple[str, np.ndarray, float]]:
    from gesture_teleop.daemon.sources import open_source

    frames = []
    for video in sorted((DATA / "videos").glob("*/*.mp4")):
        with open_source(video, width=640, height=480) as source:
            for frame in source:
                frames.append((video.name, mirror_pair(frame.image), frame.t))
                if max_frames and len([f for f in frames if f[0] == video.name]) >= max_frames:
                    break
    return frames


def stats(ns: list[int]) -> tuple[float, float]:
    ms = np.asarray(ns, dtype=np.float64) / 1e6
    return float(np.median(ms)), float(np.percentile(ms, 99))


def load_classifier():
    try:
        from gesture_teleop.daemon.perception.classifier import GestureClassifier
        from gesture_teleop.daemon.perception.debounce import HandDebouncers
    except ImportError as exc:
        return None, None, f"absent ({exc})"
    return GestureClassifier.load(), HandDebouncers(), "GestureClassifier + HandDebouncers"


def run_variant(variant: str, frames, classifier_factory) -> dict:
    from gesture_teleop.daemon.perception.filters import HandFilterBank
    from gesture_teleop.daemon.perception.hands import HandTracker, to_mp_image
    from gesture_teleop.daemon.perception.models import ensure_models
    from gesture_teleop.daemon.perception.types import Observation

    paths = ensure_models(variant=variant)
    classifier, debouncers, classifier_name = classifier_factory()
    steps = ("mediapipe", "tracking", "filter", "classify")
    timings: dict[str, list[int]] = {k: [] for k in steps}
    cpu: dict[str, list[int]] = {k: [] for k in steps}
    cpu_clock = time.process_time_ns
    hands_found = []
    clock = time.perf_counter_ns
    offset_ms = 0
    last_video = None
    with HandTracker(paths.hand, num_hands=2) as tracker:
        bank = HandFilterBank()
        for video, image, t in frames:
            if video != last_video:  # next video: keep VIDEO-mode time increasing
                offset_ms = (tracker._timestamps.last_ms or 0) + 1000
                last_video = video
                tracker.reset()
                bank.reset()
            t_ms = offset_ms + round(t * 1000)
            a, ca = clock(), cpu_clock()
            mp_image = to_mp_image(image)
            b, cb = clock(), cpu_clock()
            result = tracker.landmarker.detect_for_video(mp_image, tracker._timestamps(t_ms))
            c, cc = clock(), cpu_clock()
            hands = tracker.observations(result, t_ms)
            d, cd = clock(), cpu_clock()
            obs = Observation(
                t=t_ms / 1000, stamp_us=0, index=0, image_size=(640, 480), hands=hands
            )
            obs = bank.apply(obs)
            e, ce = clock(), cpu_clock()
            if classifier is not None:
                raw = classifier.classify_batch(obs.hands, obs.image_size)
                debouncers.apply(obs.hands, raw)
            f, cf = clock(), cpu_clock()
            for store, (t0, t1, t2, t3, t4, t5) in (
                (timings, (a, b, c, d, e, f)),
                (cpu, (ca, cb, cc, cd, ce, cf)),
            ):
                store["mediapipe"].append(t2 - t1)
                store["tracking"].append(t3 - t0)
                store["filter"].append(t4 - t3)
                store["classify"].append(t5 - t4)
            hands_found.append(len(hands))
    for store in (timings, cpu):
        parts = zip(store["tracking"], store["filter"], store["classify"], strict=True)
        store["stage"] = [sum(x) for x in parts]
    return {
        "variant": variant,
        "timings": {k: stats(v) for k, v in timings.items()},
        "cpu": {k: stats(v) for k, v in cpu.items()},
        "cpu_overhead": float(
            (np.mean(cpu["filter"]) + np.mean(cpu["classify"])) / np.mean(cpu["mediapipe"])
        ),
        "overhead": float(
            (np.median(timings["filter"]) + np.median(timings["classify"]))
            / np.median(timings["mediapipe"])
        ),
        "mean_overhead": float(
            (np.mean(timings["filter"]) + np.mean(timings["classify"]))
            / np.mean(timings["mediapipe"])
        ),
        "fps_tracking": 1000.0 / stats(timings["tracking"])[0],
        "hands": np.bincount(hands_found, minlength=3).tolist(),
        "classifier": classifier_name,
        "has_classifier": classifier is not None,
    }


def parallel_tracking(variant: str, frames) -> tuple[float, float, list[int]]:
    """ParallelHandTracker.detect (the daemon's default) on the same frames: wall median
    and p99 ms, and the frames on which a slot searched (palm detection)."""
    from gesture_teleop.daemon.perception.models import ensure_models
    from gesture_teleop.daemon.perception.parallel_hands import ParallelHandTracker

    ms, searched = [], []
    offset_ms, last_video = 0, None
    with ParallelHandTracker(ensure_models(variant=variant).hand) as tracker:
        for index, (video, image, t) in enumerate(frames):
            if video != last_video:
                offset_ms += 100_000
                last_video = video
            before = tracker.search_runs
            begin = time.perf_counter_ns()
            tracker.detect(image, offset_ms + round(t * 1000))
            ms.append(time.perf_counter_ns() - begin)
            if tracker.search_runs > before:
                searched.append(index)
    median, p99 = stats(ms)
    return median, p99, searched


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-frames", type=int, default=0, help="per video (0: all)")
    parser.add_argument("--variants", nargs="+", default=["full", "lite"])
    args = parser.parse_args(argv)
    frames = load_frames(args.max_frames)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}, {platform.platform()}"
    )
    print(f"frames: {len(frames)} two-hand 640x480 frames from {DATA / 'videos'}")
    print(f"load average at start: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    results = [run_variant(v, frames, load_classifier) for v in args.variants]
    for r in results:
        print(f"\n== hand model: {r['variant']}  (frames with 0/1/2 hands: {r['hands']})")
        print(f"classifier: {r['classifier']}")
        print(f"{'step':<10} {'median ms':>10} {'p99 ms':>10} {'cpu median':>11} {'cpu p99':>9}")
        for step in ("mediapipe", "tracking", "filter", "classify", "stage"):
            median, p99 = r["timings"][step]
            cpu_median, cpu_p99 = r["cpu"][step]
            note = "" if step != "classify" or r["has_classifier"] else "  (no classifier)"
            print(
                f"{step:<10} {median:>10.3f} {p99:>10.3f} {cpu_median:>11.3f} {cpu_p99:>9.3f}{note}"
            )
        print(f"tracking fps (1 / median): {r['fps_tracking']:.1f}")
        median, p99, searched = parallel_tracking(r["variant"], frames)
        print(
            f"parallel tracker (daemon default): median {median:.1f} ms, p99 {p99:.1f} ms, "
            f"{1000.0 / median:.1f} fps; palm search on {len(searched)} frames {searched[:8]}"
        )
        verdict = "meets" if r["overhead"] < 0.03 else "MISSES"
        print(
            f"filter + classify vs mediapipe: {100 * r['overhead']:.2f} % of the median "
            f"({100 * r['mean_overhead']:.2f} % of the mean; CPU time "
            f"{100 * r['cpu_overhead']:.2f} % of the mean); {verdict} the < 3 % target"
        )
    if len(results) == 2:
        full, lite = results
        speedup = full["timings"]["tracking"][0] / lite["timings"]["tracking"][0]
        print(
            f"\nlite vs full tracking: {lite['fps_tracking']:.1f} vs "
            f"{full['fps_tracking']:.1f} fps ({speedup:.2f}x)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
