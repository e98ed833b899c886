"""Sim endpoint: real-time factor per robot and scene, and receive -> apply latency.

    .venv/bin/python bench/sim_rtf.py [--seconds 10] [--repeats 3] [--cpu 0]
    .venv/bin/python bench/sim_rtf.py --skip-rtf --skip-latency   # realtime CPU only

1. Real-time factor: each (robot, scene, load) case runs in a fresh process pinned
   to one core, headless (PyBullet DIRECT), physics at 240 Hz, stepping as fast as
   possible for `--seconds` of sim time. Loads: `idle` (no commands), `joint`
   (base twist + joint targets + gripper/hand at 50 Hz sim, as a daemon streams
   them) and `cartesian` (base twist + a moving end-effector target at 50 Hz,
   one IK solve per command). RTF = sim seconds / CPU seconds of the process (what
   one core can do, independent of other load on a shared machine); the wall-clock
   RTF is printed too. Medians of the repeats. Target: >= 3x for every robot.
2. Realtime CPU (needs root): the real `gesture-sim` process, realtime (240 Hz physics,
   RobotState at 50 Hz), in a private network namespace, fed a daemon-like 30 Hz stream
   (BaseVelocity + ArmTarget + Gripper + ModeState) by a script_sender process that also
   records every RobotState. Endpoint CPU = its process CPU time over the stream's wall
   time (% of one core), per robot, median of the repeats; with the received state rate
   and the spacing of the states' stamps (20 ms when the loop keeps real time). Also
   `idle` (no commands). Target: <= 15 % of a core for the Husky.
3. Latency (needs root for a private network namespace): a realtime endpoint
   process receives a 50 Hz command stream from a script_sender process over LCM
   udpm; it reports wire latency (sender stamp -> callback) and receive ->
   actuated (callback -> the physics step that applies it), in ms.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = [
    ("husky_vx300", "floor"),
    ("stretch", "floor"),
    ("kinova_rh8d", "cubes"),
    ("kinova_softhand", "tray"),
]
LOADS = ("idle", "joint", "cartesian")
# a reachable end-effector point per robot (robot base frame) the cartesian load circles
EE_CENTRE = {
    "husky_vx300": (0.6, 0.0, 0.35),
    "stretch": (0.05, -0.65, 0.6),
    "kinova_rh8d": (0.45, 0.0, 0.3),
    "kinova_softhand": (0.45, 0.0, 0.3),
}
LCM_URL = "udpm://239.255.76.67:7667?ttl=0"


def run_case(robot: str, scene: str, load: str, seconds: float) -> dict:
    from gesture_teleop.protocol.messages import (
        ArmMode,
        ArmTarget,
        BaseVelocity,
        Gripper,
        HandJoints,
    )
    from gesture_teleop.sim_endpoint.config import EndpointConfig
    from gesture_teleop.sim_endpoint.endpoint import Endpoint

    t_load = time.perf_counter()
    ep = Endpoint(EndpointConfig(robot=robot, scene=scene, realtime=False))
    load_s = time.perf_counter() - t_load
    home = ep.publish_state().joint_positions
    n = ep.publish_state().n_joints
    ticks = round(seconds * ep.config.physics_hz)
    commands_every = round(ep.config.physics_hz / 50)
    cx, cy, cz = EE_CENTRE[robot]
    start, cpu_start = time.perf_counter(), time.process_time()
    for k in range(ticks):
        if load != "idle" and k % commands_every == 0:
            t = k / ep.config.physics_hz
            ep.handle(BaseVelocity(v=0.2 * math.sin(t), omega=0.3 * math.cos(t)))
            if load == "joint":
                q = tuple(home[i] + 0.2 * math.sin(t + i) for i in range(n)) + (0.0,) * (7 - n)
                ep.handle(ArmTarget(mode=ArmMode.JOINT, joint_mask=(1 << n) - 1, joint_positions=q))
            else:
                target = (cx, cy + 0.08 * math.sin(t), cz + 0.05 * math.cos(t))
                ep.handle(ArmTarget(mode=ArmMode.CARTESIAN, ee_position=target))
            ep.handle(Gripper(opening=0.5 + 0.5 * math.sin(t)))
            ep.handle(HandJoints(positions=(0.5 + 0.5 * math.sin(t),) * 5 + (0.0, 0.0)))
        ep.tick()
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    ep.close()
    return {
        "rtf": seconds / wall,
        "rtf_cpu": seconds / cpu,
        "load_s": load_s,
        "ms_per_tick": 1000 * wall / ticks,
        "cpu_ms_per_tick": 1000 * cpu / ticks,
    }


def available(robot: str) -> str | None:
    from gesture_teleop.sim_endpoint.robots import robot_config

    try:
        robot_config(robot).build()
    except Exception as exc:  # another helper's robot may not exist yet
        return f"{type(exc).__name__}: {exc}"
    return None


def bench_rtf(args) -> list[dict]:
    rows = []
    for robot, scene in CASES:
        problem = available(robot)
        if problem:
            print(f"skip {robot}: not available ({problem})")
            continue
        for load in LOADS:
            results = []
            for _ in range(args.repeats):
                out = subprocess.run(
                    [
                        sys.executable,
                        __file__,
                        "--case",
                        robot,
                        scene,
                        load,
                        "--seconds",
                        str(args.seconds),
                        "--cpu",
                        str(args.cpu),
                    ],
                    capture_output=True,
                    text=True,
                    cwd=ROOT,
                    check=True,
                )
                results.append(json.loads(out.stdout.strip().splitlines()[-1]))
            row = {"robot": robot, "scene": scene, "load": load}
            for key in ("rtf", "rtf_cpu", "ms_per_tick", "cpu_ms_per_tick", "load_s"):
                row[key] = statistics.median(r[key] for r in results)
            rows.append(row)
            print(
                f"{robot:16s} {scene:6s} {load:9s} RTF {row['rtf_cpu']:6.2f}x per CPU-second "
                f"({row['cpu_ms_per_tick']:.3f} ms CPU/tick), wall RTF {row['rtf']:5.2f}x, "
                f"load {row['load_s']:.2f} s",
                flush=True,
            )
    return rows


def latency_endpoint(robot: str, seconds: float) -> None:
    """Child: a realtime endpoint on LCM for `seconds`; prints its latency stats as JSON."""
    from gesture_teleop.protocol.transports import open_transport
    from gesture_teleop.sim_endpoint.config import EndpointConfig
    from gesture_teleop.sim_endpoint.endpoint import Endpoint

    transport = open_transport("lcm", url=LCM_URL)
    ep = Endpoint(EndpointConfig(robot=robot, duration_s=seconds), transport)
    stats = ep.run()
    print(
        json.dumps(
            {
                "apply": stats.latency_summary_ms("apply"),
                "wire": stats.latency_summary_ms("wire"),
                "overruns": stats.overruns,
                "applied": stats.applied,
            }
        )
    )
    ep.close()
    transport.close()


def bench_latency(args) -> list[dict]:
    if os.geteuid() != 0:
        print("latency: skipped (needs root for a private network namespace)")
        return []
    sys.path.insert(0, str(ROOT))
    from tests.support.netns import NetNamespace

    rows = []
    for robot in ("husky_vx300", "stretch"):
        with NetNamespace() as ns, tempfile.TemporaryDirectory() as tmp:
            script = Path(tmp) / "stream.json"
            stream = [
                {"type": "BaseVelocity", "v": 0.1},
                {"type": "ArmTarget", "joint_mask": 1, "joint_positions": [0.1] + [0] * 6},
            ]
            script.write_text(
                json.dumps(
                    {
                        "rate_hz": 50,
                        "segments": [{"duration": args.latency_seconds, "messages": stream}],
                    }
                )
            )
            endpoint = ns.popen(
                [
                    sys.executable,
                    __file__,
                    "--latency-endpoint",
                    robot,
                    "--seconds",
                    str(args.latency_seconds + 4),
                ],
                cwd=ROOT,
                stdout=subprocess.PIPE,
                text=True,
            )
            ns.run(
                [
                    sys.executable,
                    "-m",
                    "tests.support.script_sender",
                    "--transport",
                    "lcm",
                    "--lcm-url",
                    LCM_URL,
                    "--wait-state",
                    "20",
                    str(script),
                ],
                cwd=ROOT,
                capture_output=True,
            )
            out, _ = endpoint.communicate(timeout=args.latency_seconds + 30)
            result = json.loads(out.strip().splitlines()[-1])
        apply, wire = result["apply"], result["wire"]
        rows.append(
            {
                "robot": robot,
                **{f"apply_{k}": v for k, v in apply.items()},
                **{f"wire_{k}": v for k, v in wire.items()},
                "overruns": result["overruns"],
            }
        )
        print(
            f"{robot:16s} receive->actuated median {apply['median']:.2f} ms, "
            f"p99 {apply['p99']:.2f} ms, max {apply['max']:.2f} ms | "
            f"wire median {wire['median']:.3f} ms, p99 {wire['p99']:.3f} ms "
            f"({apply['n']} commands, {result['overruns']} overruns)"
        )
    return rows


STREAM = [
    {"type": "BaseVelocity", "v": 0.1, "omega": 0.05},
    {"type": "ArmTarget", "joint_mask": 1, "joint_positions": [0.1] + [0] * 6},
    {"type": "Gripper", "opening": 0.5},
    {"type": "ModeState", "mode": "ACTIVE"},
]


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def realtime_cpu(
    robot: str,
    seconds: float,
    load: str = "stream",
    work: Path | None = None,
    *extra: str,
):
    """One realtime gesture-sim process for ``seconds`` of a 30 Hz stream (or ``idle``):
    its CPU (% of one core), the RobotState rate received and the states' stamp spacing.
    `extra`: more gesture-sim flags (e.g. ``--view-rate 0``)."""
    sys.path.insert(0, str(ROOT))
    from tests.support.netns import NetNamespace

    sim = Path(sys.executable).parent / "gesture-sim"
    with NetNamespace() as ns, tempfile.TemporaryDirectory(dir=work) as tmp:
        script, states = Path(tmp) / "stream.json", Path(tmp) / "states.jsonl"
        messages = STREAM if load == "stream" else []
        script.write_text(json.dumps({"rate_hz": 30, "segments": [
            {"duration": seconds, "messages": messages}]}))  # fmt: skip
        endpoint = ns.popen([str(sim), "--transport", "lcm", "--lcm-url", LCM_URL, "--robot",
                             robot, *extra], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
        sender = ns.popen([sys.executable, "-m", "tests.support.script_sender", "--transport",
                           "lcm", "--lcm-url", LCM_URL, "--wait-state", "60", "--record",
                           str(states), str(script)], cwd=ROOT, stdout=subprocess.DEVNULL,
                          stderr=subprocess.DEVNULL)  # fmt: skip
        deadline = time.monotonic() + 90
        while not (states.exists() and states.stat().st_size) and time.monotonic() < deadline:
            time.sleep(0.02)  # the first RobotState: the endpoint is up, the stream starts
        cpu0, t0 = _cpu_seconds(endpoint.pid), time.monotonic()
        sender.wait(timeout=seconds + 120)
        cpu1, t1 = _cpu_seconds(endpoint.pid), time.monotonic()
        endpoint.terminate()
        endpoint.wait(timeout=30)
        rows = [json.loads(x) for x in states.read_text().splitlines() if x.strip()]
    # states go out every 4.8 ticks (every 4th or 5th): rate from the first and last stamp
    stamps = [r["stamp_us"] / 1e6 for r in rows]
    span = stamps[-1] - stamps[0] if len(stamps) > 1 else math.nan
    return {
        "robot": robot,
        "load": load,
        "cpu_pct": 100 * (cpu1 - cpu0) / (t1 - t0),
        "state_hz": (len(stamps) - 1) / span if span > 0 else math.nan,
        "states": len(stamps),
    }


def bench_realtime_cpu(args) -> list[dict]:
    if os.geteuid() != 0:
        print("realtime CPU: skipped (needs root for a private network namespace)")
        return []
    rows = []
    for robot, _scene in CASES:
        if available(robot):
            continue
        for load in ("stream", "idle"):
            runs = [realtime_cpu(robot, args.realtime_seconds, load) for _ in range(args.repeats)]
            row = {"robot": robot, "load": load}
            for key in ("cpu_pct", "state_hz"):
                row[key] = statistics.median(r[key] for r in runs)
            row["cpu_pct_runs"] = [r["cpu_pct"] for r in runs]
            rows.append(row)
            print(f"{robot:16s} realtime {load:6s}: {row['cpu_pct']:5.1f} % of a core "
                  f"(runs {', '.join(f'{c:.1f}' for c in row['cpu_pct_runs'])}), RobotState "
                  f"{row['state_hz']:.2f} Hz (by their stamps; 50 when the loop keeps real time)",
                  flush=True)  # fmt: skip
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="sim seconds per RTF run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cpu", type=int, default=0, help="core the RTF runs are pinned to")
    parser.add_argument("--latency-seconds", type=float, default=10.0)
    parser.add_argument("--skip-latency", action="store_true")
    parser.add_argument("--skip-rtf", action="store_true")
    parser.add_argument("--skip-realtime-cpu", action="store_true")
    parser.add_argument("--realtime-seconds", type=float, default=10.0)
    parser.add_argument("--json", type=Path, help="also write the results here")
    parser.add_argument("--case", nargs=3, metavar=("ROBOT", "SCENE", "LOAD"), help="(internal)")
    parser.add_argument("--latency-endpoint", metavar="ROBOT", help="(internal)")
    args = parser.parse_args()
    if args.case:
        os.sched_setaffinity(0, {args.cpu})
        print(json.dumps(run_case(*args.case, args.seconds)))
        return 0
    if args.latency_endpoint:
        latency_endpoint(args.latency_endpoint, args.seconds)
        return 0
    print(
        f"sim endpoint benchmark: {os.cpu_count()} cores, pinned to core {args.cpu}, "
        f"240 Hz physics, {args.seconds:g} s sim per run, median of {args.repeats}"
    )
    rtf = [] if args.skip_rtf else bench_rtf(args)
    realtime = [] if args.skip_realtime_cpu else bench_realtime_cpu(args)
    latency = [] if args.skip_latency else bench_latency(args)
    if args.json:
        out = {"rtf": rtf, "realtime_cpu": realtime, "latency": latency}
        args.json.write_text(json.dumps(out, indent=2))
    print(f"load average: {os.getloadavg()[0]:.1f}")
    for r in rtf:
        if r["rtf_cpu"] < 3.0:
            print(f"BELOW TARGET: {r['robot']} {r['scene']} {r['load']} {r['rtf_cpu']:.2f}x < 3x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
