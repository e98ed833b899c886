"""`make demo`: the real daemon drives the PyBullet endpoint, two processes over LCM udpm.

For each scenario it starts, on one private bus:

* `gesture-sim` (the endpoint, realtime, headless snapshots on SIGUSR1),
* a bus recorder (gesture_teleop.tools.bus_recorder: every message, plus the daemon's preview),
* `gesture-daemon run` on the scenario's input (paced at its own frame rate, or every frame
  as fast as it can for the hands + pose stretch profile),

takes snapshots before, during and after, and then writes plots, an annotated GIF of the
operator's view (the daemon's preview: a mirror view, the camera faces the operator) and a
text summary into demo-out/ (see docs/DEMO.md).

As root the bus is a private network namespace created here (`ip netns add`, lo up with
multicast, 224.0.0.0/4 via lo) and deleted at the end; otherwise LCM udpm with ttl=0 on
the host, on a port of its own.

Scenarios, all four robots: `husky_drive` (husky_vx300 on the husky_drive reel, real hand
photos), `kinova_fingers` (kinova_rh8d on the real finger-flexing video), `stretch_menu`
(stretch on the stretch_menu reel: hover menu -> continue -> drive -> two palms) and
`softhand_tray` (kinova_softhand puts the orange in the tray, from a scripted landmark
trace, demo/make_trace.py). Without ../shared/data: `husky_trace` (the committed trace
demo/husky_drive_trace.jsonl) and `softhand_tray`.

    .venv/bin/python demo/teleop_demo.py [--out demo-out] [--no-kinova] [--trace] [--only NAME]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import recordings  # demo/recordings.py, beside this script

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BIN = Path(sys.executable).parent
TRACE = HERE / "husky_drive_trace.jsonl"
FINGER_VIDEO = "videos/dex_retargeting/human_hand_video.mp4"
PREVIEW_PORT = 8765
MAX_WAIT_S = 60.0


@dataclass
class Scenario:
    name: str
    robot: str
    profile: str
    source: Path
    duration_s: float  # the source's length
    during_s: tuple[float, ...]  # source times of the "during" snapshots
    description: str
    kind: str = "drive"  # what the report checks: drive | fingers | menu | tray
    scene: str | None = None  # None: the robot's own (gesture-sim's default)
    mirror: bool = False
    truth: Path | None = None
    daemon_extra: tuple[str, ...] = ()
    fps: float = 30.0
    task: str = ""  # the recorded dataset's task text (demo/recordings.py)


@dataclass
class Bus:
    """Where the processes meet: a private namespace (root) or the host with ttl=0."""

    lcm_url: str
    namespace: str | None = None
    procs: list[subprocess.Popen] = field(default_factory=list)

    @classmethod
    def open(cls) -> Bus:
        if os.geteuid() == 0 and shutil.which("ip"):
            name = f"gt-demo-{uuid.uuid4().hex[:8]}"
            subprocess.run(["ip", "netns", "add", name], check=True)
            bus = cls("udpm://239.255.76.67:7667?ttl=0", name)
            try:
                for cmd in (
                    ["link", "set", "lo", "up"],
                    ["link", "set", "lo", "multicast", "on"],
                    ["route", "add", "224.0.0.0/4", "dev", "lo"],
                ):
                    subprocess.run(["ip", "-n", name, *cmd], check=True)
            except subprocess.CalledProcessError:
                bus.close()
                raise
            return bus
        port = random.randint(20000, 60000)  # not the default port: other LCM users on the host
        return cls(f"udpm://239.255.76.67:{port}?ttl=0")

    def describe(self) -> str:
        if self.namespace:
            return f"LCM udpm in private network namespace {self.namespace} ({self.lcm_url})"
        return f"LCM udpm on the host, ttl=0 ({self.lcm_url}); not root, so no namespace"

    def start(self, argv: Sequence[str], log: Path, **kwargs) -> subprocess.Popen:
        full = ["ip", "netns", "exec", self.namespace, *argv] if self.namespace else list(argv)
        with log.open("w") as handle:
            proc = subprocess.Popen(
                full, cwd=ROOT, stdout=handle, stderr=subprocess.STDOUT, **kwargs
            )
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
        self.procs.clear()
        if self.namespace:
            subprocess.run(["ip", "netns", "delete", self.namespace], capture_output=True)


def real_pid(proc: subprocess.Popen) -> int:
    """`ip netns exec` execs the program in place; make sure we signal the program."""
    try:
        if Path(f"/proc/{proc.pid}/comm").read_text().strip() != "ip":
            return proc.pid
        children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
        return int(children[0]) if children else proc.pid
    except OSError:
        return proc.pid


def stop_process(proc: subprocess.Popen, timeout: float = 10.0) -> int | None:
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(real_pid(proc), signal.SIGTERM)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait(timeout=5)


class Tail:
    """The complete JSON lines of a file that is still being written."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.records: list[dict] = []
        self._offset = 0
        self._partial = ""

    def read(self) -> list[dict]:
        if self.path.exists():
            with self.path.open() as handle:
                handle.seek(self._offset)
                chunk = handle.read()
                self._offset = handle.tell()
            lines = (self._partial + chunk).split("\n")
            self._partial = lines.pop()
            self.records.extend(json.loads(line) for line in lines if line.strip())
        return self.records

    def first(self, type_name: str) -> dict | None:
        return next((r for r in self.read() if r["type"] == type_name), None)


def wait_until(
    predicate: Callable[[], bool], timeout: float, what: str, watch: Sequence = ()
) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        dead = [p for p in watch if p.poll() is not None]
        if dead:
            raise RuntimeError(f"waiting for {what}: a process exited ({dead[0].args[-6:]})")
        if time.monotonic() > deadline:
            raise RuntimeError(f"waiting for {what}: timeout after {timeout:.0f} s")
        time.sleep(0.05)


class Snapshots:
    """SIGUSR1 to the endpoint -> one PNG in its snapshot dir, renamed to its label."""

    def __init__(self, sim: subprocess.Popen, raw_dir: Path, out_dir: Path, prefix: str) -> None:
        self.sim = sim
        self.raw_dir = raw_dir
        self.out_dir = out_dir
        self.prefix = prefix
        self.taken: list[tuple[str, Path]] = []

    def take(self, label: str, timeout: float = 15.0) -> Path | None:
        before = set(self.raw_dir.glob("*.png"))
        os.kill(real_pid(self.sim), signal.SIGUSR1)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.sim.poll() is None:
            new = sorted(set(self.raw_dir.glob("*.png")) - before)
            if new:
                target = self.out_dir / f"{self.prefix}_{len(self.taken)}_{label}.png"
                shutil.move(str(new[0]), target)
                self.taken.append((label, target))
                return target
            time.sleep(0.05)
        print(f"  warning: no snapshot for {label!r}", file=sys.stderr)
        return None


def softhand_scenario(work: Path) -> Scenario:
    from make_trace import softhand_tray_trace

    trace = softhand_tray_trace()
    path = trace.write_jsonl(work / "softhand_tray_trace.jsonl")
    return Scenario(
        "softhand_tray",
        "kinova_softhand",
        "kinova_softhand",
        path,
        len(trace.observations()) / trace.fps,
        (5.0, 8.6),
        "kinova_softhand on a scripted landmark trace (demo/make_trace.py): the left palm "
        "takes the forward axis and lowers it; the right palm engages, moves to its right "
        "and down over the orange, closes, lifts, carries to its left over the tray, opens",
        kind="tray",
        scene="tray_orange",
        task="put the orange in the tray",
    )


def scenarios(data_dir: Path | None, with_kinova: bool, work: Path) -> list[Scenario]:
    tray = [softhand_scenario(work)] if with_kinova else []
    if data_dir is None:
        return [
            Scenario(
                "husky_trace",
                "husky_vx300",
                "husky_vx300",
                TRACE,
                8.6,
                (3.2, 6.6),
                "husky_vx300 on the committed landmark trace (no ../shared/data here): "
                "left fist up -> drive forward; right open palm -> fist -> gripper closes",
                task="drive the husky forward, then close the gripper",
            ),
            *tray,
        ]
    os.environ.setdefault("GESTURE_TELEOP_DATA", str(data_dir))
    from gesture_teleop.tools.reels import ensure_reel

    reel = ensure_reel("husky_drive")
    menu = ensure_reel("stretch_menu")
    result = [
        Scenario(
            "husky_drive",
            "husky_vx300",
            "husky_vx300",
            Path(reel.video),
            7.6,
            (3.0, 6.9),
            "husky_vx300 on the husky_drive reel (real hand photos moved along scripted "
            "paths): left fist up -> drive forward; right open palm -> fist -> gripper closes",
            truth=Path(reel.truth),
            task="drive the husky forward, then close the gripper",
        ),
        Scenario(
            "stretch_menu",
            "stretch",
            "stretch",
            Path(menu.video),
            12.6,
            (6.0, 9.5),
            "stretch on the stretch_menu reel (real hand photos): hover 'base', hover "
            "'continue', rest the fingertip at the centre, raise it (drive forward), two "
            "open palms (back to the menu)",
            kind="menu",
            truth=Path(menu.truth),
            # hands + pose on every frame: below ~10 fps a paced run could not complete the
            # 2 s dwell inside the reel's 2.5 s hover, so every frame is processed (the
            # policy sees the reel's own 30 fps clock), as tests/hil/test_hil_stretch.py does
            daemon_extra=("--as-fast-as-possible",),
            task="choose base in the menu, drive the stretch forward, quit with two palms",
        ),
    ]
    video = data_dir / FINGER_VIDEO
    if with_kinova and video.exists():
        result.append(
            Scenario(
                "kinova_fingers",
                "kinova_rh8d",
                "kinova_rh8d",
                video,
                20.7,
                (7.0, 14.0),
                "kinova_rh8d on the real finger-flexing video (dex-retargeting's "
                "human_hand_video.mp4): RH8D fingers follow the operator's fingers",
                kind="fingers",
                task="flex the RH8D's fingers as the operator does",
            )
        )
    return result + tray


def find_data_dir() -> Path | None:
    for candidate in (os.environ.get("GESTURE_TELEOP_DATA"), ROOT.parent / "shared" / "data"):
        if candidate and (Path(candidate) / "MANIFEST.tsv").exists():
            return Path(candidate)
    return None


def run_scenario(bus: Bus, scenario: Scenario, out: Path, record: bool = True) -> dict:
    """The three processes on the bus; returns paths and the few facts the report needs."""
    work = out / "logs" / scenario.name
    work.mkdir(parents=True, exist_ok=True)
    raw_snaps = work / "snapshots"
    raw_snaps.mkdir(exist_ok=True)
    bus_path = work / "bus.jsonl"
    frames_dir = work / "preview_frames"
    lcm = ["--transport", "lcm", "--lcm-url", bus.lcm_url]
    port = PREVIEW_PORT if bus.namespace else random.randint(20000, 60000)
    preview = f"http://127.0.0.1:{port}"
    python = sys.executable

    recorder = bus.start(
        [python, "-m", "gesture_teleop.tools.bus_recorder", *lcm, "--out", str(bus_path),
         "--preview", preview, "--frames-dir", str(frames_dir), "--preview-hz", "10"],
        work / "recorder.log",
    )  # fmt: skip
    tail = Tail(bus_path)
    wait_until(bus_path.exists, 20, "the bus recorder", [recorder])
    scene = ["--scene", scenario.scene] if scenario.scene else []
    sim = bus.start(
        [str(BIN / "gesture-sim"), *lcm, "--robot", scenario.robot, *scene, "--realtime",
         "--snapshot-dir", str(raw_snaps),
         *(recordings.sim_record_args(out, scenario.name, scenario.task or scenario.description)
           if record else ())],
        work / "sim.log",
    )  # fmt: skip
    wait_until(lambda: tail.first("RobotState") is not None, MAX_WAIT_S, "RobotState", [sim])
    snaps = Snapshots(sim, raw_snaps, out, scenario.name)
    snaps.take("before")
    mirror = "--mirror" if scenario.mirror else "--no-mirror"
    daemon_started = time.time()
    daemon = bus.start(
        [str(BIN / "gesture-daemon"), "run", *lcm, "--source", str(scenario.source),
         "--profile", scenario.profile, mirror, "--preview-port", str(port),
         *scenario.daemon_extra],
        work / "daemon.log",
    )  # fmt: skip
    # The daemon's first frame is t = 0 of the source (its stamp is the frame's due time;
    # the holds it sends to take the robot's lease before that carry stamp 0).
    first_stamped = lambda: next(  # noqa: E731
        (
            r
            for r in tail.read()
            if r["type"] in ("BaseVelocity", "HandJoints") and r["stamp_us"] > 0
        ),
        None,
    )
    wait_until(lambda: first_stamped() is not None, MAX_WAIT_S, "the first command", [daemon])
    t0 = first_stamped()["stamp_us"] / 1e6

    def source_time() -> float:
        """How far into its input the daemon is (the preview's newest frame index)."""
        statuses = [r for r in tail.read() if r["type"] == "PreviewStatus"]
        return statuses[-1]["frame_index"] / scenario.fps if statuses else 0.0

    for at in scenario.during_s:
        while daemon.poll() is None and source_time() < at:
            time.sleep(0.05)
        if daemon.poll() is None:
            snaps.take(f"during_t{at:.1f}s")
    daemon_rc = daemon.wait(timeout=scenario.duration_s * 10 + MAX_WAIT_S)
    daemon_done = time.time()
    time.sleep(1.5)  # the endpoint settles on the daemon's final stop
    snaps.take("after")
    sim_rc = stop_process(sim, timeout=recordings.STOP_TIMEOUT_S)
    recorder_rc = stop_process(recorder)
    return {
        "scenario": scenario,
        "bus": bus_path,
        "frames_dir": frames_dir,
        "snapshots": snaps.taken,
        "daemon_log": work / "daemon.log",
        "daemon_rc": daemon_rc,
        "sim_rc": sim_rc,
        "recorder_rc": recorder_rc,
        "daemon_started": daemon_started,
        "daemon_done": daemon_done,
        "t0": t0,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="teleop_demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "demo-out")
    parser.add_argument("--no-kinova", action="store_true", help="only the husky scenario")
    parser.add_argument("--trace", action="store_true", help="use the committed trace anyway")
    parser.add_argument("--only", metavar="NAME", action="append", help="only these scenarios")
    parser.add_argument(
        "--no-record", action="store_true", help="no datasets (demo-out/datasets/ stays empty)"
    )
    args = parser.parse_args(argv)

    began = time.monotonic()
    sys.path.insert(0, str(HERE))

    import report

    data_dir = None if args.trace else find_data_dir()
    out: Path = args.out
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    print("gesture-teleop demo: gesture-daemon -> LCM -> gesture-sim (PyBullet)")
    print(f"input: {data_dir or 'no ../shared/data: the committed landmark trace'}")
    runs = []
    dataset_lines: list[str] = []
    bus = Bus.open()
    print(f"bus: {bus.describe()}")
    work = out / "logs"
    work.mkdir()
    try:
        for scenario in scenarios(data_dir, with_kinova=not args.no_kinova, work=work):
            if args.only and scenario.name not in args.only:
                continue
            print(f"== {scenario.name}: {scenario.description}")
            run = run_scenario(bus, scenario, out, record=not args.no_record)
            run.update(report.write_scenario_report(run, out))
            runs.append(run)
            print(run["summary_text"])
            if not args.no_record:
                root = recordings.dataset_dir(out, scenario.name)
                dataset_lines.append(recordings.summary_line(root))
                print(dataset_lines[-1])
    finally:
        bus.close()
    wall = time.monotonic() - began
    report.write_index(runs, out, wall, bus.describe())
    if dataset_lines:
        recordings.write_summary(out, dataset_lines)
    print(f"\ndemo finished in {wall:.0f} s; files in {out}/:")
    for path in sorted(out.glob("*")):
        if path.is_file():
            print(f"  {path.relative_to(out.parent) if out.parent in path.parents else path}")
    ok = all(r["daemon_rc"] == 0 for r in runs) and all(r.get("ok", True) for r in runs)
    print("demo:", "OK" if ok else "FAILED (see summary.txt and logs/)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
