"""What one hand costs on this CPU: MediaPipe per hand, and the bare models under it.

    .venv/bin/python bench/model_cost.py [--frames 120] [--variants full lite]

1. *MediaPipe, one tracked hand*: a ``num_hands=1`` VIDEO HandLandmarker (what each slot
   of the parallel tracker runs) on the first frames of the real finger video, at three
   image sizes. After the first frame it runs the landmark model only (no palm
   detection), so this is the per-hand, per-frame cost.
2. *MediaPipe, acquiring a hand*: the same landmarker in IMAGE mode (palm detection +
   landmarks every call), the cost of the frame on which a new hand appears.
3. *Bare models*: the landmark and palm-detection ``.tflite`` files out of the daemon's
   bundle, invoked directly with 1 and 2 XNNPACK threads. Needs a TFLite interpreter,
   which is not a dependency of the project: with ``ai-edge-litert`` importable (e.g.
   ``uv pip install --target /tmp/litert ai-edge-litert`` and ``--litert /tmp/litert``)
   the row is measured, else it is skipped. MediaPipe itself offers no thread setting:
   on Linux each of its graphs runs its models on one thread.

Medians of wall and CPU time (this process); the first 5 calls are warm-up.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("GESTURE_TELEOP_DATA") or ROOT.parent / "shared" / "data")
VIDEO = DATA / "videos/dex_retargeting/human_hand_video.mp4"
WARM_UP = 5


def frames(n: int, size: tuple[int, int]) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(VIDEO))
    out = []
    while len(out) < n:
        ok, image = capture.read()
        if not ok:
            break
        out.append(cv2.cvtColor(cv2.resize(image, size), cv2.COLOR_BGR2RGB))
    capture.release()
    if not out:
        raise SystemExit(f"cannot read {VIDEO}")
    return out


def timed(call, items) -> tuple[float, float, int]:
    walls, cpus, found = [], [], 0
    for item in items:
        w0, c0 = time.perf_counter(), time.process_time()
        found += call(item)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return 1e3 * float(np.median(walls[WARM_UP:])), 1e3 * float(np.median(cpus[WARM_UP:])), found


def mediapipe_rows(model: Path, images: list[np.ndarray], mode: str) -> tuple[float, float, int]:
    import mediapipe as mp
    from gesture_teleop.daemon.perception.hands import LandmarkerSettings

    landmarker = LandmarkerSettings(model, 0.5, 0.5, 0.5).create(mode, 1)
    clock = iter(range(0, 10**9, 33))
    try:

        def call(rgb: np.ndarray) -> int:
            image = mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb)
            if mode == "video":
                return len(landmarker.detect_for_video(image, next(clock)).hand_landmarks)
            return len(landmarker.detect(image).hand_landmarks)

        return timed(call, images)
    finally:
        landmarker.close()


def bare_rows(bundle: Path, litert: str | None) -> list[tuple[str, int, float, float]]:
    if litert:
        sys.path.insert(0, litert)
    try:
        from ai_edge_litert.interpreter import Interpreter
    except ImportError:
        return []
    rows = []
    with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(bundle) as archive:
        for member in ("hand_landmarks_detector.tflite", "hand_detector.tflite"):
            path = archive.extract(member, tmp)
            for threads in (1, 2):
                interpreter = Interpreter(model_path=path, num_threads=threads)
                interpreter.allocate_tensors()
                entry = interpreter.get_input_details()[0]
                data = np.random.default_rng(0).random(entry["shape"], dtype=np.float32)

                def call(_: int, interpreter=interpreter, entry=entry, data=data) -> int:
                    interpreter.set_tensor(entry["index"], data)
                    interpreter.invoke()
                    return 0

                wall, cpu, _ = timed(call, range(60))
                rows.append((member, threads, wall, cpu))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--variants", nargs="+", default=["full", "lite"])
    parser.add_argument("--litert", help="a folder holding ai_edge_litert (optional)")
    args = parser.parse_args(argv)
    from gesture_teleop.daemon.perception.models import ensure_models

    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    machine = f"{platform.machine()}, {os.cpu_count()} cores"
    print(f"machine: {machine}, python {platform.python_version()}, load {load}")
    for variant in args.variants:
        bundle = ensure_models(variant=variant).hand
        print(f"\n== {variant} ({bundle.name})")
        print(f"{'what':<44} {'wall ms':>8} {'cpu ms':>8}  hands found")
        for size in ((320, 240), (640, 480), (1280, 720)):
            images = frames(args.frames, size)
            wall, cpu, found = mediapipe_rows(bundle, images, "video")
            label = f"MediaPipe, one tracked hand, {size[0]}x{size[1]}"
            print(f"{label:<44} {wall:>8.1f} {cpu:>8.1f}  {found}/{len(images)}")
        images = frames(min(args.frames, 40), (640, 480))
        wall, cpu, found = mediapipe_rows(bundle, images, "image")
        label = "MediaPipe, acquiring (palm + landmarks)"
        print(f"{label:<44} {wall:>8.1f} {cpu:>8.1f}  {found}/{len(images)}")
        rows = bare_rows(bundle, args.litert)
        if not rows:
            print("bare models: skipped (no ai_edge_litert; see the docstring)")
        for member, threads, wall, cpu in rows:
            label = f"bare {member}, {threads} thread{'s' if threads > 1 else ''}"
            print(f"{label:<44} {wall:>8.1f} {cpu:>8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
