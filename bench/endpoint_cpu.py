"""gesture-sim CPU in real-time mode, per robot and transport, fed by the real daemon.

    .venv/bin/python bench/endpoint_cpu.py [--seconds 10] [--repeats 3]
        [--robots husky_vx300 ...] [--transports lcm can] [--view] [--no-key]
        [--ab OLD_PYTHONPATH]

Needs root (a private network namespace, tests/support/netns.py). Per case, in one fresh
namespace: the real `gesture-sim` (240 Hz physics, RobotState at 50 Hz, keyed, robot view
off unless --view) and the real `gesture-daemon run` on the demo's landmark trace
(demo/husky_drive_trace.jsonl: drive, arm, gripper; looped, paced at its 30 fps, with the
same key, the robot's profile), both over LCM udpm or CAN (python-can udp_multicast). The
daemon takes the lease with the nonces of the endpoint's RobotState and streams its
commands and heartbeats at 30 Hz, as in the field. Endpoint CPU = its process CPU time
(utime + stime, /proc) over the wall time of a window that starts once the daemon's
commands are applied, in % of one core; median of the repeats (cases interleaved by
repeat). Also printed, from the endpoint's stop line: the commands it applied over its
run, so a run where the stream did not reach it cannot pass unseen, and its loop overruns
(> 100 ms late: the clock re-anchored, ticks skipped): a starved endpoint runs fewer ticks,
so its CPU figure is low, not good; quote runs without overruns. Wake-ups/s = the
endpoint main thread's voluntary context switches (each block in select/sleep) over the
window. `--ab DIR` also runs every case with `PYTHONPATH=DIR` (a `gesture_teleop/` tree of
another commit, e.g. from `git archive`), interleaved with this tree's, as "old" / "new".

Target (issue 17): <= 15 % of one core for the Husky, view off.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TRACE = ROOT / "demo" / "husky_drive_trace.jsonl"
ROBOTS = ("husky_vx300", "stretch", "kinova_rh8d", "kinova_softhand")
TRANSPORTS = {
    "lcm": ("--transport", "lcm", "--lcm-url", "udpm://239.255.76.67:7667?ttl=0"),
    "can": (
        "--transport",
        "can",
        "--can-interface",
        "udp_multicast",
        "--can-channel",
        "239.74.163.2",
    ),
}
APPLIED_RE = re.compile(r"(\d+) commands applied")
OVERRUNS_RE = re.compile(r"(\d+) overruns")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds per thread name (utime + stime)."""
    out: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            name = (task / "comm").read_text().strip()
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # the thread has exited
        seconds = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        out[name] = out.get(name, 0.0) + seconds
    return out


def voluntary_switches(pid: int) -> int:
    """The main thread's voluntary context switches: how often it blocked (woke up)."""
    for line in Path(f"/proc/{pid}/task/{pid}/status").read_text().splitlines():
        if line.startswith("voluntary_ctxt_switches:"):
            return int(line.split()[1])
    return 0


def wait_for(path: Path, text: str, timeout: float, procs) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text(errors="replace"):
            return
        for proc in procs:
            if proc.poll() is not None:
                raise RuntimeError(f"exited early ({proc.returncode}): {path.read_text()[-2000:]}")
        time.sleep(0.05)
    raise RuntimeError(f"no {text!r} in {path} after {timeout} s")


def stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.terminate()
        try:
            return proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


def one_run(
    robot: str,
    transport: str,
    view: bool,
    seconds: float,
    keyed: bool,
    profile: Path | None,
    pythonpath: str | None = None,
) -> dict:
    sys.path.insert(0, str(ROOT))
    from tests.support.netns import NetNamespace

    wire = TRANSPORTS[transport]
    with NetNamespace() as ns, tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        key: tuple[str, ...] = ()
        if keyed:
            subprocess.run(
                [str(BIN / "gesture-daemon"), "keygen", str(tmp / "key")],
                check=True,
                capture_output=True,
            )
            key = ("--key-file", str(tmp / "key"))
        sim_log, daemon_log = tmp / "sim.log", tmp / "daemon.log"
        view_flags = () if view else ("--view-rate", "0")
        env = dict(os.environ)
        if pythonpath is not None:
            env["PYTHONPATH"] = pythonpath
        with sim_log.open("w") as out:
            sim = ns.popen(
                [str(BIN / "gesture-sim"), *wire, *key, "--robot", robot, *view_flags],
                cwd=ROOT,
                stdout=out,
                stderr=subprocess.STDOUT,
                env=env,
            )
        try:
            wait_for(sim_log, "Hz physics", 90, [sim])
            with daemon_log.open("w") as out:
                daemon = ns.popen(
                    [
                        str(BIN / "gesture-daemon"),
                        "run",
                        *wire,
                        *key,
                        "--source",
                        str(TRACE),
                        "--loop-source",
                        "--profile",
                        robot,
                        "--no-fetch",
                    ],
                    cwd=ROOT,
                    stdout=out,
                    stderr=subprocess.STDOUT,
                    env=env,
                )
            try:
                wait_for(sim_log, "control lease: held", 90, [sim, daemon])
                time.sleep(1.0)  # the daemon's start-up transient is over
                spy = None
                if profile is not None:  # py-spy's own CPU is its process, not the endpoint's
                    out = profile / f"{robot}_{transport}_view{int(view)}_{time.time_ns()}.txt"
                    spy = subprocess.Popen(
                        [
                            str(BIN / "py-spy"),
                            "record",
                            "--pid",
                            str(sim.pid),
                            "--duration",
                            str(round(seconds)),
                            "--rate",
                            "200",
                            "--format",
                            "raw",
                            "--nonblocking",
                            "-o",
                            str(out),
                        ],
                        stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL,
                    )
                cpu0, t0 = cpu_seconds(sim.pid), time.monotonic()
                wakes0, threads0 = voluntary_switches(sim.pid), thread_cpu(sim.pid)
                time.sleep(seconds)
                cpu1, t1 = cpu_seconds(sim.pid), time.monotonic()
                wakes1, threads1 = voluntary_switches(sim.pid), thread_cpu(sim.pid)
                if spy is not None:
                    spy.wait(timeout=60)
            finally:
                stop(daemon)
        finally:
            rc = stop(sim)
        text = sim_log.read_text(errors="replace")
        applied = APPLIED_RE.search(text)
        overruns = OVERRUNS_RE.search(text)
    if rc != 0 or applied is None:
        raise RuntimeError(f"gesture-sim {robot} {transport} exited {rc}: {text[-2000:]}")
    return {
        "robot": robot,
        "transport": transport,
        "view": view,
        "cpu_pct": 100 * (cpu1 - cpu0) / (t1 - t0),
        "wakeups_per_s": (wakes1 - wakes0) / (t1 - t0),
        "threads_pct": {
            name: 100 * (cpu - threads0.get(name, 0.0)) / (t1 - t0)
            for name, cpu in threads1.items()
        },
        "applied": int(applied.group(1)),
        "overruns": int(overruns.group(1)) if overruns else -1,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="measured window per run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--robots", nargs="+", choices=ROBOTS, default=list(ROBOTS))
    parser.add_argument(
        "--transports", nargs="+", choices=sorted(TRANSPORTS), default=["lcm", "can"]
    )
    parser.add_argument("--view", action="store_true", help="also run with the robot view on")
    parser.add_argument("--no-key", action="store_true", help="unauthenticated (no --key-file)")
    parser.add_argument("--json", type=Path, help="also write the results here")
    parser.add_argument(
        "--ab",
        metavar="OLD_PYTHONPATH",
        help="A/B: also run each case with PYTHONPATH=OLD_PYTHONPATH (another commit's "
        "gesture_teleop/ tree), interleaved, labelled old / new",
    )
    parser.add_argument(
        "--py-spy",
        type=Path,
        metavar="DIR",
        help="also sample each window with py-spy (collapsed stacks into DIR; "
        "--nonblocking, so the numbers stay close to an unprofiled run)",
    )
    args = parser.parse_args()
    if args.py_spy is not None:
        args.py_spy.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        print("endpoint_cpu: needs root (a private network namespace)", file=sys.stderr)
        return 2
    views = (False, True) if args.view else (False,)
    trees = (("old", args.ab), ("new", None)) if args.ab else (("", None),)
    cases = [
        (r, t, v, tree)
        for r in args.robots
        for t in args.transports
        for v in views
        for tree in trees
    ]
    print(
        f"gesture-sim realtime CPU: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f} "
        f"at start, {args.seconds:g} s window, median of {args.repeats}, daemon on "
        f"{TRACE.name} at 30 Hz, {'unkeyed' if args.no_key else 'keyed'}",
        flush=True,
    )
    runs: dict[tuple, list[dict]] = {c: [] for c in cases}
    for _ in range(args.repeats):
        for robot, transport, view, (_, path) in cases:
            runs[(robot, transport, view, (_, path))].append(
                one_run(robot, transport, view, args.seconds, not args.no_key, args.py_spy, path)
            )
    rows = []
    for (robot, transport, view, (label, _)), rs in runs.items():
        cpu = [r["cpu_pct"] for r in rs]
        wakes = [r["wakeups_per_s"] for r in rs]
        row = {
            "robot": robot,
            "transport": transport,
            "view": view,
            "tree": label,
            "cpu_pct": statistics.median(cpu),
            "cpu_pct_runs": cpu,
            "wakeups_per_s": statistics.median(wakes),
            "threads_pct": {
                name: statistics.median(r["threads_pct"].get(name, 0.0) for r in rs)
                for name in rs[0]["threads_pct"]
            },
            "applied": [r["applied"] for r in rs],
            "overruns": [r["overruns"] for r in rs],
        }
        rows.append(row)
        tag = f" {label}" if label else ""
        print(
            f"{robot:16s} {transport:3s} view {'on ' if view else 'off'}{tag}: "
            f"{row['cpu_pct']:5.1f} % of a core (runs {', '.join(f'{c:.1f}' for c in cpu)}), "
            f"{row['wakeups_per_s']:.0f} wake-ups/s; "
            f"commands applied per run {row['applied']}, loop overruns {row['overruns']}; "
            "threads "
            + ", ".join(f"{n} {c:.1f}" for n, c in row["threads_pct"].items() if c >= 0.05),
            flush=True,
        )
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
