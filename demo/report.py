"""The demo's outputs from one recorded run: plot PNG, preview GIF, text summary.

Input is what gesture_teleop.tools.bus_recorder wrote (every bus message with its receive time, plus
the daemon's preview status and frames). Times on the plots are seconds of the source:
the daemon stamps every command with its frame's capture (due) time, so t = 0 is the
first frame.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

Record = dict[str, Any]
COMMAND_TYPES = ("BaseVelocity", "ArmTarget", "Gripper", "HandJoints", "ModeState", "EStop")
GESTURE_ROWS = ["None", "OpenPalm", "ClosedFist", "PointingUp", "FingerGun", "ThumbUp"]
GIF_WIDTH = 480
GIF_MAX_FRAMES = 220


def load(path: Path) -> list[Record]:
    records = []
    for line in path.read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            break  # a last line cut short by the recorder's exit
    return records


def by_type(records: Iterable[Record]) -> dict[str, list[Record]]:
    groups: dict[str, list[Record]] = defaultdict(list)
    for record in records:
        groups[record["type"]].append(record)
    return groups


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def frame_latencies(
    groups: dict[str, list[Record]], t0_us: int, fps: float = 30.0
) -> dict[int, float]:
    """Per processed frame (its capture stamp): capture -> first command received, ms.

    A frame's command set is published once when the frame is processed; repeats of it
    (no new frame yet) carry the same stamp and come later, and stops without a frame
    carry their send time, which is off the source's frame grid; both are left out."""
    first_recv: dict[int, float] = {}
    for type_name in COMMAND_TYPES:
        for record in groups.get(type_name, []):
            stamp = record["stamp_us"]
            recv = record["recv_wall"]
            if stamp not in first_recv or recv < first_recv[stamp]:
                first_recv[stamp] = recv
    period_us = 1e6 / fps
    result = {}
    for stamp, recv in first_recv.items():
        k = (stamp - t0_us) / period_us
        if stamp >= t0_us and abs(k - round(k)) * period_us < 3000:
            result[stamp] = (recv * 1e6 - stamp) / 1e3
    return result


def frame_origin_us(groups: dict[str, list[Record]], fps: float = 30.0) -> int:
    """Frame 0's capture stamp: the earliest command stamp that most later stamps sit on
    the frame grid of. Commands without a frame behind them come first or between: the
    holds before the robot grants the lease (stamp 0) and stops (their send time)."""
    stamps = sorted(
        {r["stamp_us"] for t in COMMAND_TYPES for r in groups.get(t, []) if r["stamp_us"] > 0}
    )
    period_us = 1e6 / fps

    def on_grid(t0: int) -> int:
        return sum(
            1
            for s in stamps
            if s >= t0 and abs((k := (s - t0) / period_us) - round(k)) * period_us < 3000
        )

    candidates = stamps[:90]
    return max(candidates, key=lambda t0: (on_grid(t0), -t0)) if candidates else 0


def path_length(states: list[Record]) -> tuple[float, float, float]:
    """(path length, net dx, net dy) of the odometry, m."""
    if not states:
        return 0.0, 0.0, 0.0
    xy = np.array([[s["base_x"], s["base_y"]] for s in states])
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=1) if len(xy) > 1 else np.zeros(1)
    return float(steps.sum()), float(xy[-1, 0] - xy[0, 0]), float(xy[-1, 1] - xy[0, 1])


def gripper_events(commands: list[Record], t0: float) -> list[tuple[float, str]]:
    """Changes of the commanded gripper action (the first command, then every change)."""
    events = []
    last = None
    for record in commands:
        key = (
            record["action"]
            if record["action"] != "POSITION"
            else f"POSITION {record['opening']:.2f}"
        )
        if key != last and record.get("valid", True):
            events.append((record["recv_wall"] - t0, key))
            last = key
    return events


def correlation(xs: np.ndarray, ys: np.ndarray) -> float:
    if len(xs) < 3 or np.std(xs) < 1e-6 or np.std(ys) < 1e-6:
        return math.nan
    return float(np.corrcoef(xs, ys)[0, 1])


def hand_tracking(groups: dict[str, list[Record]], t0: float) -> dict[str, Any]:
    """How the robot hand followed the commanded hand joints: per channel r and lag."""
    commands = [r for r in groups.get("HandJoints", []) if r.get("valid", True)]
    states = groups.get("RobotState", [])
    if not commands or not states:
        return {}
    n = min(commands[0]["n_channels"], len(states[0]["hand_positions"]))
    t_cmd = np.array([r["recv_wall"] - t0 for r in commands])
    t_state = np.array([s["recv_wall"] - t0 for s in states])
    result = {}
    for ch in range(n):
        cmd = np.array([r["positions"][ch] for r in commands])
        state = np.array([s["hand_positions"][ch] for s in states])
        inside = (t_state >= t_cmd[0]) & (t_state <= t_cmd[-1])
        if inside.sum() < 3:
            continue
        cmd_at_state = np.interp(t_state[inside], t_cmd, cmd)
        result[ch] = {
            "r": correlation(cmd_at_state, state[inside]),
            "cmd_range": float(cmd.max() - cmd.min()),
            "state_range": float(state.max() - state.min()),
        }
    return result


# -- pictures ---------------------------------------------------------------------------


def _gesture_panel(ax, statuses: list[Record], modes: list[Record], t0: float, fps: float):
    markers = {"Left": ("o", "tab:blue"), "Right": ("s", "tab:orange")}
    for side, (marker, colour) in markers.items():
        ts, ys = [], []
        for status in statuses:
            for hand in status.get("hands", []):
                if hand["handedness"] == side and hand["gesture"] in GESTURE_ROWS:
                    ts.append(status["recv_wall"] - t0)
                    ys.append(GESTURE_ROWS.index(hand["gesture"]))
        ax.scatter(ts, ys, s=12, marker=marker, color=colour, label=f"{side} hand (debounced)")
    ax.set_yticks(range(len(GESTURE_ROWS)), GESTURE_ROWS)
    ax.set_ylim(-0.6, len(GESTURE_ROWS) - 0.4)
    ax.set_ylabel("gesture")
    ax.grid(alpha=0.3)
    # the daemon's mode (from ModeState on the bus) as a coloured band on top
    colours = {"IDLE": "lightgrey", "MENU": "khaki", "ACTIVE": "palegreen", "ESTOP": "salmon"}
    spans = []
    for record in modes:
        t = record["recv_wall"] - t0
        if not spans or spans[-1][1] != record["mode"]:
            spans.append([t, record["mode"], t])
        spans[-1][2] = t
    top = len(GESTURE_ROWS) - 0.4
    for start, mode, end in spans:
        ax.axvspan(start, end, ymin=0.93, ymax=1.0, color=colours.get(mode, "lightblue"))
    for mode in dict.fromkeys(s[1] for s in spans):
        ax.bar(0, 0, color=colours.get(mode, "lightblue"), label=f"mode {mode}")
    ax.set_ylim(-0.6, top + 0.5)
    ax.legend(loc="upper left", fontsize=7, ncol=3)


def write_plot(run: dict, groups: dict[str, list[Record]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenario = run["scenario"]
    t0 = run["t0"]
    fps = 30.0
    states = groups.get("RobotState", [])
    ts = np.array([s["recv_wall"] - t0 for s in states])
    statuses = groups.get("PreviewStatus", [])
    mobile = scenario.kind in ("drive", "menu")
    fig, axes = plt.subplots(4, 1, figsize=(11, 11), sharex=True)
    _gesture_panel(axes[0], statuses, groups.get("ModeState", []), t0, fps)
    axes[0].set_title(
        f"{scenario.name}: {scenario.profile} -> {scenario.robot} (LCM, two processes)"
    )
    if mobile:
        base = groups.get("BaseVelocity", [])
        tb = [r["recv_wall"] - t0 for r in base]
        axes[1].step(tb, [r["v"] for r in base], where="post", label="command v (daemon)")
        axes[1].step(tb, [r["omega"] for r in base], where="post", label="command ω", alpha=0.6)
        axes[1].plot(ts, [s["base_v"] for s in states], label="robot base_v (endpoint)", lw=2)
        axes[1].plot(ts, [s["base_omega"] for s in states], label="robot base_ω", alpha=0.6)
        axes[1].set_ylabel("m/s, rad/s")
        axes[2].plot(ts, [s["base_x"] for s in states], label="odometry x")
        axes[2].plot(ts, [s["base_y"] for s in states], label="odometry y")
        axes[2].set_ylabel("m")
        if scenario.kind == "menu":
            modes = groups.get("ModeState", [])
            tm = [r["recv_wall"] - t0 for r in modes]
            axes[3].step(tm, [r["dwell_progress"] for r in modes], where="post",
                         label="dwell progress (ModeState)")  # fmt: skip
            axes[3].step(tm, [r["hover_button"] / 4 for r in modes], where="post", alpha=0.6,
                         label="hover button / 4 (0 base, 4 continue, -1 none)")  # fmt: skip
            axes[3].step(tm, [r["selected"] & 1 for r in modes], where="post",
                         label="'base' selected")  # fmt: skip
            axes[3].set_ylabel("hover menu")
        else:
            grip = groups.get("Gripper", [])
            levels = {"OPEN": 1.0, "CLOSE": 0.0}
            tg = [r["recv_wall"] - t0 for r in grip]
            yg = [levels.get(r["action"], r["opening"]) for r in grip]
            axes[3].step(tg, yg, where="post", label="command (OPEN=1, CLOSE=0)")
            axes[3].plot(ts, [s["gripper_opening"] for s in states], label="robot gripper_opening")
            axes[3].set_ylabel("gripper")
    else:
        hands = [r for r in groups.get("HandJoints", []) if r.get("valid", True)]
        th = [r["recv_wall"] - t0 for r in hands]
        n = hands[0]["n_channels"] if hands else 0
        colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for ch in range(n):
            colour = colours[ch % len(colours)]
            axes[1].plot(th, [r["positions"][ch] for r in hands], color=colour, label=f"cmd {ch}")
            axes[2].plot(
                ts, [s["hand_positions"][ch] for s in states], color=colour, label=f"robot {ch}"
            )
        axes[1].set_ylabel("HandJoints command")
        axes[2].set_ylabel("robot hand_positions")
        arm = [r for r in groups.get("ArmTarget", []) if r.get("valid", True)]
        ta = [r["recv_wall"] - t0 for r in arm]
        for i, axis in enumerate("xyz"):
            axes[3].plot(ta, [r["ee_position"][i] for r in arm], label=f"EE target {axis}")
        axes[3].set_ylabel("ArmTarget (m)")
    for ax in axes[1:]:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=7, ncol=4)
    axes[-1].set_xlabel("time since the first frame (s, wall clock)")
    axes[-1].set_xlim(left=-1.0)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_gif(frames_dir: Path, path: Path, fps: float = 10.0) -> int:
    from PIL import Image

    files = sorted(frames_dir.glob("*.jpg"))
    if len(files) > GIF_MAX_FRAMES:
        step = len(files) / GIF_MAX_FRAMES
        files = [files[int(i * step)] for i in range(GIF_MAX_FRAMES)]
    images = []
    for file in files:
        with Image.open(file) as image:
            image = image.convert("RGB")
            height = round(image.height * GIF_WIDTH / image.width)
            # fast octree: a tenth of the time of the default median cut, same look here
            small = image.resize((GIF_WIDTH, height))
            images.append(small.quantize(colors=128, method=Image.Quantize.FASTOCTREE))
    if not images:
        return 0
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return len(images)


# -- text -------------------------------------------------------------------------------


def daemon_log_facts(path: Path) -> str:
    lines = [line for line in path.read_text(errors="replace").splitlines() if "stopped (" in line]
    return lines[-1].split("stopped ", 1)[-1] if lines else "(no final line in the log)"


def write_scenario_report(run: dict, out: Path) -> dict:
    scenario = run["scenario"]
    records = load(run["bus"])
    groups = by_type(records)
    t0 = run["t0"]
    every_frame = "--as-fast-as-possible" in scenario.daemon_extra
    if every_frame:  # frames are released as fast as they are done: no capture clock to time
        lat = []
        done = run["daemon_done"]
        sent = {  # less the holds before the robot grants the lease (stamp 0)
            r["stamp_us"]
            for r in groups.get("ModeState", [])
            if r["recv_wall"] <= done and r["stamp_us"]
        }
        stamps = sorted(sent)[:-3]  # less the three stops the daemon sends as it exits
    else:
        latencies = frame_latencies(groups, int(t0 * 1e6))
        lat = list(latencies.values())
        stamps = sorted(latencies)
    span = (stamps[-1] - stamps[0]) / 1e6 if len(stamps) > 1 else math.nan
    fps = (len(stamps) - 1) / span if span and span > 0 else math.nan
    heartbeats = [h for h in groups.get("Heartbeat", []) if h["state"] == "RUNNING"]
    states = groups.get("RobotState", [])
    last_state = states[-1] if states else {}
    rejects = last_state.get("rejected", {})

    prefix = scenario.name
    plot_path = out / f"{prefix}_plot.png"
    gif_path = out / f"{prefix}_preview.gif"
    write_plot(run, groups, plot_path)
    gif_frames = write_gif(run["frames_dir"], gif_path)

    lines = [
        f"[{scenario.name}] {scenario.description}",
        f"  source: {scenario.source}",
        f"  daemon: {daemon_log_facts(run['daemon_log'])}; exit {run['daemon_rc']}",
        f"  frames processed (distinct frame stamps on the bus): {len(stamps)} over "
        f"{span:.1f} s = {fps:.1f} fps (source 30 fps, "
        f"{'every frame, as fast as possible' if every_frame else 'paced'})",
        f"  frame -> wire latency (capture stamp -> received by the recorder), {len(lat)} "
        f"frames: p50 {percentile(lat, 50):.1f} ms, p99 {percentile(lat, 99):.1f} ms, "
        f"max {max(lat, default=math.nan):.1f} ms"
        if lat
        else "  frame -> wire latency: not measured (every frame processed, none paced)",
    ]
    if heartbeats:
        hb_lat = [h["latency_ms"] for h in heartbeats]
        hb_fps = [h["fps"] for h in heartbeats]
        hb_track = [h["track_ms"] for h in heartbeats]
        lines.append(
            f"  daemon heartbeat (median of {len(heartbeats)}): fps {np.median(hb_fps):.1f}, "
            f"latency {np.median(hb_lat):.1f} ms, track {np.median(hb_track):.1f} ms, "
            f"dropped frames {heartbeats[-1]['dropped_frames']}, errors {heartbeats[-1]['errors']}"
        )
    ok = run["daemon_rc"] == 0
    facts, passed = KIND_FACTS[scenario.kind](groups, states, t0)
    lines += facts
    ok = ok and passed
    lines.append(robot_view_line(groups.get("PreviewStatus", [])))
    snaps = ", ".join(p.name for _, p in run["snapshots"])
    lines += [
        f"  endpoint: rejected {sum(rejects.values()) if rejects else 0} messages; "
        f"watchdog at the end {last_state.get('watchdog', '?')}",
        f"  snapshots: {snaps}",
        f"  plot: {plot_path.name}; preview GIF: {gif_path.name} ({gif_frames} frames)",
        f"  result: {'OK' if ok else 'NOT OK'}",
    ]
    text = "\n".join(lines)
    (out / f"{prefix}_summary.txt").write_text(text + "\n")
    return {"summary_text": text, "ok": ok, "plot": plot_path, "gif": gif_path}


def robot_view_line(statuses: list[Record]) -> str:
    """What the daemon showed the operator about the robot (the preview's robot panel,
    /status.json robot_state): the share of the run it had control, and its last panel."""
    views = [s["robot_state"] for s in statuses if s.get("robot_state")]
    if not views:
        return "  robot panel: none (no robot state in the preview)"
    control = sum(v.get("lease") == "this daemon" for v in views) / len(views)
    silent = sum(v.get("silent_s") is not None for v in views)
    last = " | ".join(views[-1].get("lines", [])[:5])
    return (
        f"  robot panel ({len(views)} statuses): this daemon in control {100 * control:.0f} %, "
        f"robot silent in {silent}; last: {last}"
    )


def drive_facts(groups: dict[str, list[Record]], states: list[Record], t0: float):
    """husky: forward > 0.3 m and a gripper CLOSE."""
    length, dx, dy = path_length(states)
    events = gripper_events(groups.get("Gripper", []), t0)
    lines = [
        f"  distance driven: {length:.2f} m path, net dx {dx:+.2f} m, dy {dy:+.2f} m "
        f"(forward is +x); peak base_v {max((s['base_v'] for s in states), default=0):.2f} m/s",
        "  gripper events (commanded): "
        + (", ".join(f"{t:.2f} s {a}" for t, a in events) or "none"),
    ]
    if states:
        openings = [s["gripper_opening"] for s in states]
        lines.append(
            f"  robot gripper_opening: start {openings[0]:.2f}, min {min(openings):.2f}, "
            f"end {openings[-1]:.2f}"
        )
    return lines, dx > 0.3 and any(a == "CLOSE" for _, a in events)


def menu_facts(groups: dict[str, list[Record]], states: list[Record], t0: float):
    """stretch: 'base' selected in the menu, continue -> ACTIVE, driven forward, two open
    palms -> MENU again with the base stopped."""
    modes = groups.get("ModeState", [])
    selected = next((m for m in modes if m["mode"] == "MENU" and m["selected"] & 1), None)
    active = [m for m in modes if m["mode"] == "ACTIVE"]
    back = [m for m in modes if active and m["recv_wall"] > active[-1]["recv_wall"]]
    length, dx, dy = path_length(states)
    peak = max((s["base_v"] for s in states), default=0.0)
    end_v = states[-1]["base_v"] if states else 0.0
    span = "never"
    if active:
        span = f"{active[0]['recv_wall'] - t0:.1f}-{active[-1]['recv_wall'] - t0:.1f} s"
    lines = [
        "  menu: 'base' selected at "
        + (f"{selected['recv_wall'] - t0:.1f} s" if selected else "never")
        + f", continue -> ACTIVE {span}, two palms -> "
        + (f"{back[0]['mode']} at {back[0]['recv_wall'] - t0:.1f} s" if back else "no quit"),
        f"  distance driven: {length:.2f} m path, net dx {dx:+.2f} m, dy {dy:+.2f} m; "
        f"peak base_v {peak:.2f} m/s; base_v at the end {end_v:.3f}",
    ]
    quit_ok = bool(back) and all(m["mode"] == "MENU" for m in back)
    stopped = bool(states) and abs(states[-1]["base_v"]) < 0.01
    return lines, bool(selected and active) and dx > 0.02 and quit_ok and stopped


def finger_facts(groups: dict[str, list[Record]], states: list[Record], t0: float):
    """kinova_rh8d: the robot hand follows the commanded joints (median r > 0.8)."""
    follow = hand_tracking(groups, t0)
    if not follow:
        return ["  no HandJoints commands: the hand never engaged"], False
    rs = [v["r"] for v in follow.values() if not math.isnan(v["r"])]
    detail = ", ".join(
        f"ch{ch} r={v['r']:.2f} range {v['cmd_range']:.2f}" for ch, v in follow.items()
    )
    median = float(np.median(rs)) if rs else math.nan
    lines = [f"  robot hand follows the commanded joints: median r {median:.2f} ({detail})"]
    return lines, bool(rs) and median > 0.8


def tray_facts(groups: dict[str, list[Record]], states: list[Record], t0: float):
    """kinova_softhand: the orange ends in the tray (RobotState.task_success of tray_orange)."""
    arm = [r for r in groups.get("ArmTarget", []) if r.get("valid", True)]
    hand = [r for r in groups.get("HandJoints", []) if r.get("valid", True)]
    lines = []
    if arm:
        ee = np.array([r["ee_position"] for r in arm])
        low, high = ee.min(axis=0), ee.max(axis=0)
        ranges = (f"{a} {low[i]:+.2f}..{high[i]:+.2f} m" for i, a in enumerate("xyz"))
        lines.append("  commanded end effector: " + ", ".join(ranges))
    if hand:
        lines.append(f"  commanded synergy: peak {max(r['positions'][0] for r in hand):.2f}")
    success = [s for s in states if s.get("task_success")]
    lines.append(
        "  the orange in the tray (RobotState.task_success): "
        + (f"yes, from {success[0]['recv_wall'] - t0:.1f} s" if success else "no")
        + f"; at the end: {'yes' if states and states[-1].get('task_success') else 'no'}"
    )
    return lines, bool(states) and bool(states[-1].get("task_success"))


KIND_FACTS = {"drive": drive_facts, "menu": menu_facts, "fingers": finger_facts, "tray": tray_facts}


def write_index(runs: list[dict], out: Path, wall_s: float, bus: str) -> Path:
    path = out / "summary.txt"
    body = [
        "gesture-teleop demo: gesture-daemon -> LCM -> gesture-sim, two real processes",
        f"bus: {bus}",
        f"wall time: {wall_s:.0f} s",
        "",
        *(run["summary_text"] + "\n" for run in runs),
        "raw recordings and process logs: logs/<scenario>/ (bus.jsonl, daemon.log, sim.log)",
    ]
    path.write_text("\n".join(body) + "\n")
    return path
