"""Recording cost: endpoint real-time factor with and without --record-dataset, dropped
frames at 30 Hz in real time, and dataset size per minute per camera.

    .venv/bin/python bench/record.py [--seconds 10] [--repeats 3] [--realtime-seconds 60]

1. Real-time factor (as bench/sim_rtf.py): a fresh process per case, the endpoint pinned
   to core 0 and the recorder's worker to core 1, stepping as fast as possible for
   `--seconds` of sim time under the `joint` load (base twist, all arm joints, gripper /
   hand at 50 Hz, ModeState ACTIVE). RTF = sim seconds / CPU seconds of the endpoint's
   process (the hook, the state reads and the queue hand-over; the worker's rendering and
   encoding run in its own process and are reported as worker CPU per sim second; the
   worker's start-up, about 2 CPU-s, is in it). The hook's own CPU on the physics thread
   (`on_tick` + `on_message`, thread time) is measured directly too: it does not drift
   with the machine's load as the whole-process figures do. Cases:
   `off`, `dataset`, `dataset+mcap`, interleaved repeat by repeat. Target: `dataset` at
   most 20 % slower than `off`.
   (As fast as possible the hook waits for the worker, so wall time follows the worker.)
2. Real time: a realtime endpoint (240 Hz, paced to the wall clock) recording an episode
   of `--realtime-seconds` under the same load: frames dropped (target 0), loop overruns,
   worker CPU share, and the dataset's MP4 bytes per minute per camera.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ("husky_vx300", "kinova_rh8d")
CASES = ("off", "dataset", "dataset+mcap")
PROFILE = {"husky_vx300": "HUSKY_VX300", "kinova_rh8d": "KINOVA_RH8D"}


def loader(endpoint):
    """The `joint` load of bench/sim_rtf.py plus an engaged ModeState, every 1/50 s."""
    from gesture_teleop.protocol.messages import (
        ArmMode,
        ArmTarget,
        BaseVelocity,
        Gripper,
        HandJoints,
        ModeState,
        ProfileId,
        TeleopMode,
    )

    home = endpoint.publish_state().joint_positions
    n = endpoint.publish_state().n_joints
    every = round(endpoint.config.physics_hz / 50)
    profile = ProfileId[PROFILE[endpoint.config.robot]]

    def feed() -> None:
        k = endpoint.world.tick
        if k % every:
            return
        t = k / endpoint.config.physics_hz
        endpoint.handle(ModeState(profile=profile, mode=TeleopMode.ACTIVE, subsystems=1))
        endpoint.handle(BaseVelocity(v=0.2 * math.sin(t), omega=0.3 * math.cos(t)))
        q = tuple(home[i] + 0.2 * math.sin(t + i) for i in range(n)) + (0.0,) * (7 - n)
        endpoint.handle(ArmTarget(mode=ArmMode.JOINT, joint_mask=(1 << n) - 1, joint_positions=q))
        endpoint.handle(Gripper(opening=0.5 + 0.5 * math.sin(t)))
        endpoint.handle(HandJoints(n_channels=7, positions=(0.5 + 0.5 * math.sin(t),) * 7))

    return feed


def make(robot: str, case: str, out: Path, *, realtime: bool, seconds: float):
    from gesture_teleop.sim_endpoint.config import EndpointConfig
    from gesture_teleop.sim_endpoint.endpoint import Endpoint
    from gesture_teleop.sim_endpoint.recorder import RecordConfig, Recorder
    from gesture_teleop.sim_endpoint.recorder.episodes import EpisodeRules

    recorder = None
    if case != "off":
        recorder = Recorder(
            RecordConfig(
                dataset_dir=out / "dataset",
                task="bench",
                mcap_path=out / "session.mcap" if "mcap" in case else None,
                episodes=EpisodeRules(timeout_s=seconds + 60),
            )
        )
    config = EndpointConfig(robot=robot, realtime=realtime, duration_s=seconds)
    return Endpoint(config, recorder=recorder), recorder


def timed(method, total: list[float]):
    """`method` with its main-thread CPU time added to total[0]."""

    def wrapper(*args):
        begin = time.thread_time()
        try:
            return method(*args)
        finally:
            total[0] += time.thread_time() - begin

    return wrapper


def run_cpu_case(robot: str, case: str, seconds: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        endpoint, recorder = make(robot, case, Path(tmp), realtime=False, seconds=seconds)
        hook = [0.0]  # the hook's own CPU on the physics thread
        if recorder is not None:
            recorder.on_tick = timed(recorder.on_tick, hook)
            recorder.on_message = timed(recorder.on_message, hook)
        os.sched_setaffinity(0, {0})
        if recorder is not None and recorder._process is not None:
            os.sched_setaffinity(recorder._process.pid, {1 % os.cpu_count()})
        feed = loader(endpoint)
        ticks = round(seconds * endpoint.config.physics_hz)
        start, cpu_start = time.perf_counter(), time.process_time()
        for _ in range(ticks):
            feed()
            endpoint.tick()
        cpu = time.process_time() - cpu_start
        wall = time.perf_counter() - start
        summary = recorder.close() if recorder is not None else {}
        endpoint.close()
        child = resource.getrusage(resource.RUSAGE_CHILDREN)
        return {
            "rtf_cpu": seconds / cpu,
            "cpu_ms_per_tick": 1e3 * cpu / ticks,
            "wall_rtf": seconds / wall,
            "worker_cpu_per_sim_s": (child.ru_utime + child.ru_stime) / seconds,
            "frames": summary.get("frames", 0),
            "dropped": summary.get("frames_dropped", 0),
            "hook_ms_per_frame": 1e3 * hook[0] / max(1, summary.get("frames_received", 1)),
            "hook_share": hook[0] / cpu,
        }


def run_realtime(robot: str, seconds: float, case: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        endpoint, recorder = make(robot, case, out, realtime=True, seconds=seconds)
        feed = loader(endpoint)
        wall, cpu = time.perf_counter(), time.process_time()
        stats = endpoint.run(on_tick=feed)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        summary = recorder.close() if recorder is not None else {}
        endpoint.close()
        child = resource.getrusage(resource.RUSAGE_CHILDREN)
        frames = summary.get("frames", 0)
        minutes = max(frames, 1) / 30 / 60
        sizes = {}
        for video in sorted((out / "dataset" / "videos").glob("*")):
            total = sum(f.stat().st_size for f in video.rglob("*.mp4"))
            sizes[video.name.removeprefix("observation.images.")] = total / minutes / 2**20
        data = sum(f.stat().st_size for f in (out / "dataset").glob("data/**/*.parquet"))
        return {
            "seconds": seconds,
            "wall_s": wall,
            "endpoint_cpu_share": cpu / wall,
            "worker_cpu_share": (child.ru_utime + child.ru_stime) / wall,
            "frames": frames,
            "expected_frames": round(seconds * 30) if recorder is not None else 0,
            # frames the endpoint could not hand over (each is a gap in the episode's
            # timestamps, counted in its dropped_frames as well)
            "dropped": summary.get("frames_dropped", 0),
            "overruns": stats.overruns,
            "mib_per_min": sizes,
            "data_mib_per_min": data / minutes / 2**20,
        }


def child(argv: list[str]) -> dict:
    proc = subprocess.run(
        [sys.executable, __file__, *argv], cwd=ROOT, capture_output=True, text=True, check=False
    )
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--realtime-seconds", type=float, default=60.0)
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS))
    parser.add_argument(
        "--case", nargs=3, metavar=("KIND", "ROBOT", "CASE"), help=argparse.SUPPRESS
    )
    args = parser.parse_args(argv)
    if args.case:
        kind, robot, case = args.case
        if kind == "cpu":
            result = run_cpu_case(robot, case, args.seconds)
        else:
            result = run_realtime(robot, args.realtime_seconds, case)
        print(json.dumps(result))
        return 0

    print(f"load average before: {Path('/proc/loadavg').read_text().split()[:3]}")
    print(f"\n1. real-time factor, joint load, {args.seconds:g} s sim, median of {args.repeats}")
    print(
        "| robot | recording | RTF per CPU-s | CPU ms / tick | slower | hook ms / frame "
        "| hook share of the loop's CPU | worker CPU-s / sim-s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for robot in args.robots:
        # the cases interleaved, repeat by repeat, so drifting load on a shared machine
        # affects them alike
        runs: dict[str, list[dict]] = {case: [] for case in CASES}
        for _ in range(args.repeats):
            for case in CASES:
                runs[case].append(
                    child(["--seconds", str(args.seconds), "--case", "cpu", robot, case])
                )
        base = statistics.median(r["rtf_cpu"] for r in runs["off"])
        for case in CASES:
            rtf = statistics.median(r["rtf_cpu"] for r in runs[case])
            slower = f"{100 * (base / rtf - 1):+.1f} %" if case != "off" else ""
            med = {k: statistics.median(r[k] for r in runs[case]) for k in runs[case][0]}
            hook = "" if case == "off" else f"{med['hook_ms_per_frame']:.3f}"
            share = "" if case == "off" else f"{100 * med['hook_share']:.1f} %"
            print(
                f"| {robot} | {case} | {rtf:.1f}x | {med['cpu_ms_per_tick']:.3f} | {slower} | "
                f"{hook} | {share} | {med['worker_cpu_per_sim_s']:.2f} |"
            )
    print(f"\n2. real time, {args.realtime_seconds:g} s (one episode when recording)")
    print(
        "| robot | recording | frames / expected | dropped | overruns | endpoint CPU "
        "| worker CPU | MiB / min per camera | parquet MiB / min |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for robot in args.robots:
        for case in ("off", "dataset"):
            r = child(
                ["--realtime-seconds", str(args.realtime_seconds), "--case", "rt", robot, case]
            )
            cams = ", ".join(f"{k} {v:.2f}" for k, v in r["mib_per_min"].items()) or "-"
            print(
                f"| {robot} | {case} | {r['frames']} / {r['expected_frames']} | {r['dropped']} | "
                f"{r['overruns']} | {100 * r['endpoint_cpu_share']:.0f} % | "
                f"{100 * r['worker_cpu_share']:.0f} % | {cams} | {r['data_mib_per_min']:.3f} |"
            )
    print(f"\nload average after: {Path('/proc/loadavg').read_text().split()[:3]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
