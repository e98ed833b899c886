"""Draw what the operator needs to see on a frame: landmarks, gestures, mode, command,
menu buttons with dwell progress, fps and latency. Runs only when the preview is on.

Everything is drawn in the operator's frame (daemon/perception/operator_frame.py): the
observation arrives there already, and the camera image is flipped to match when the
operator's right is the image's left, so a webcam in front of the operator shows a mirror
view with the menu where their fingertip points.

Text sits in panels (:class:`Panel`): lines with one colour, anchored to a corner. The
status and command panel is top-left, or bottom-left under the stretch menu (its buttons
use the top row and the bottom-right corner); the robot's state (:func:`robot_panel`: who
has control, watchdog, e-stop, refusals, task success, a silent robot, why the arm
holds) stacks on the right, below the menu row or the status panel.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import cv2
import numpy as np
from gesture_teleop.daemon.perception.types import Observation
from gesture_teleop.daemon.policy.base import Commands
from gesture_teleop.daemon.policy.menu import MenuButton
from gesture_teleop.protocol.messages import HAND_CHANNELS, ArmMode

# MediaPipe hand topology (21 landmarks).
HAND_CONNECTIONS = (
    (0, 1), (1, 2), (2, 3), (3, 4),
    (0, 5), (5, 6), (6, 7), (7, 8),
    (5, 9), (9, 10), (10, 11), (11, 12),
    (9, 13), (13, 14), (14, 15), (15, 16),
    (13, 17), (0, 17), (17, 18), (18, 19), (19, 20),
)  # fmt: skip
POSE_ARMS = ((11, 13), (13, 15), (12, 14), (14, 16), (11, 12))
COLORS = {"Left": (255, 160, 0), "Right": (0, 200, 255)}  # BGR
WHITE, GREEN, RED, GREY = (255, 255, 255), (60, 220, 60), (60, 60, 255), (90, 90, 90)
YELLOW = (60, 220, 240)
GREY_TEXT = (200, 200, 200)
FONT = cv2.FONT_HERSHEY_SIMPLEX


def blank_canvas(size: tuple[int, int]) -> np.ndarray:
    width, height = size
    canvas = np.full((height, width, 3), 32, dtype=np.uint8)
    cv2.putText(
        canvas, "landmark trace (no image)", (width - 230, int(height * 0.79)), FONT, 0.5, GREY, 1
    )
    return canvas


def _text(img: np.ndarray, text: str, org: tuple[int, int], color=WHITE, scale=0.5) -> None:
    # A 1 px drop shadow, not a thick outline: OpenCV 5 advances thicker glyphs further,
    # so an outline drawn at thickness 3 no longer lines up with the text.
    cv2.putText(img, text, (org[0] + 1, org[1] + 1), FONT, scale, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, text, org, FONT, scale, color, 1, cv2.LINE_AA)


def _pixels(points: np.ndarray, width: int, height: int) -> np.ndarray:
    xy = np.nan_to_num(points[:, :2].astype(np.float64)) * (width, height)
    return np.clip(xy, -10 * width, 10 * width).astype(np.int32)


def draw_hands(img: np.ndarray, obs: Observation) -> None:
    height, width = img.shape[:2]
    for hand in obs.hands:
        color = COLORS.get(hand.handedness, WHITE)
        pts = _pixels(hand.landmarks, width, height)
        for a, b in HAND_CONNECTIONS:
            cv2.line(img, tuple(pts[a]), tuple(pts[b]), color, 2, cv2.LINE_AA)
        for p in pts:
            cv2.circle(img, tuple(p), 3, WHITE, -1, cv2.LINE_AA)
        label = f"{hand.handedness}: {hand.gesture} {hand.gesture_score:.2f}"
        if hand.raw_gesture != hand.gesture:
            label += f" (raw {hand.raw_gesture})"
        x, y = pts[0]
        scale = text_scale(img)
        _text(img, label, (int(x) - round(80 * scale), int(y) + round(48 * scale)), color, scale)
    if obs.pose is not None:
        pts = _pixels(obs.pose, width, height)
        for a, b in POSE_ARMS:
            if obs.pose[a, 3] > 0.5 and obs.pose[b, 3] > 0.5:
                cv2.line(img, tuple(pts[a]), tuple(pts[b]), GREEN, 2, cv2.LINE_AA)


def draw_menu(img: np.ndarray, buttons: Sequence[MenuButton], commands: Commands) -> None:
    height, width = img.shape[:2]
    mode = commands.mode
    for i, button in enumerate(buttons):
        p0 = (int(button.x0 * width), int(button.y0 * height))
        p1 = (int(button.x1 * width), int(button.y1 * height))
        selected = bool(button.subsystem and mode.selected & button.subsystem)
        cv2.rectangle(img, p0, p1, GREEN if selected else GREY, -1 if selected else 2)
        if i == mode.hover_button and mode.dwell_progress > 0:
            bar = int(p0[0] + (p1[0] - p0[0]) * min(1.0, mode.dwell_progress))
            cv2.rectangle(img, (p0[0], p1[1] - 6), (bar, p1[1]), (0, 255, 255), -1)
        _text(img, button.label, (p0[0] + 4, (p0[1] + p1[1]) // 2 + 5), scale=text_scale(img))


def command_lines(commands: Commands) -> list[str]:
    lines = []
    if commands.base is not None:
        b = commands.base
        lines.append(f"base v={b.v:+.2f} m/s w={b.omega:+.2f} rad/s{'' if b.valid else ' (n/a)'}")
    if commands.arm is not None:
        a = commands.arm
        if not a.valid:  # "no information": the robot holds where it is
            lines.append("arm: no target (the robot holds)")
        elif a.mode == ArmMode.CARTESIAN:
            x, y, z = a.ee_position
            lines.append(f"arm ee=({x:+.3f}, {y:+.3f}, {z:+.3f}) m")
        else:
            joints = [f"{q:+.2f}" for i, q in enumerate(a.joint_positions) if a.joint_mask >> i & 1]
            lines.append(f"arm q=[{' '.join(joints)}] rad" if joints else "arm: no joint commanded")
    if commands.gripper is not None:
        g = commands.gripper
        state = f"{g.action.name.lower()} {g.opening:.2f}" if g.valid else "(none yet)"
        lines.append(f"gripper {state}")
    if commands.hand is not None:
        h = commands.hand
        names = HAND_CHANNELS if h.n_channels > 1 else ("synergy",)
        shown = zip(names, h.positions[: h.n_channels], strict=False)
        values = " ".join(f"{n[:3]}={v:.2f}" for n, v in shown)
        lines.append(f"hand {values}")
    if commands.estop is not None:
        lines.append(f"ESTOP {'engaged' if commands.estop.engaged else 'reset'}")
    return lines


@dataclass(frozen=True, slots=True)
class Panel:
    """Lines of text on a translucent box. ``anchor``: "bottom-left" or "top-left" (status,
    commands) or "right" (stacked on the right edge below the menu row, for robot-state
    panels)."""

    lines: tuple[tuple[str, tuple[int, int, int]], ...]
    anchor: str = "bottom-left"
    width: float = 0.72  # fraction of the image width


def status_panel(commands: Commands, status: Any, view: str = "") -> Panel:
    camera = "camera ok" if status.camera_ok else "CAMERA FAULT"
    header = WHITE if status.camera_ok else RED
    title = f"{status.profile_name}  mode={commands.mode.mode.name}  {status.state.name}"
    lines = [
        (f"{title}  {view}" if view else title, header),
        (
            f"fps {status.fps:.1f}  latency {status.latency_ms:.0f} ms  "
            f"track {status.track_ms:.0f} ms  {camera}",
            header,
        ),
    ]
    keyed = getattr(status, "keyed", False)
    if getattr(status, "robot", None) is None:  # no robot link: the link text here
        key = "" if keyed else "  NO KEY: not authenticated"
        robot = getattr(status, "link_text", "unknown")
        lines.append((f"robot: {robot}{key}", WHITE if keyed else RED))
    elif not keyed:
        lines.append(("NO KEY: commands not authenticated", RED))
    lines += [(line, (200, 255, 200)) for line in command_lines(commands)]
    return Panel(tuple(lines))


HOLD_TEXT = {  # the policy's hold_reason, short enough for the panel
    "the robot does not follow this daemon": "robot not following",
    "waiting for the robot's state": "no robot state yet",
    "the robot's state does not fit this profile": "state not of this robot",
}


def robot_lines(view: Any, hold_reason: str = "") -> list[tuple[str, tuple[int, int, int]]]:
    """What the robot says, for the operator (daemon/robotlink.LinkView): who has control,
    watchdog, e-stop, refusals, task success; a silent robot; why the targets hold."""
    state = view.state
    if state is None:
        lines = [("ROBOT: none heard yet (holds only)", RED)]
    elif view.silent_s is not None:
        lines = [(f"ROBOT SILENT for {view.silent_s:.1f} s (holds only)", RED)]
    else:
        lease = view.lease
        control = {
            "this daemon": ("robot: you have control", GREEN),
            "another operator": ("ANOTHER OPERATOR has control", RED),
            "free": ("robot: lease free (taking it)", YELLOW),
        }.get(lease, (f"robot: {view.text}", WHITE))
        lines = [control]
        if state.awaiting_zero and lease in ("this daemon", "free"):
            lines.append(("robot awaits a zero: re-engage", YELLOW))
    if state is not None:
        # two facts a line (the panel stays small beside the operator's hands), coloured
        # by the worse of them
        tripped = state.watchdog.name == "TRIPPED"
        watchdog = "TRIPPED" if tripped else state.watchdog.name.replace("_", " ").lower()
        estop = "E-STOP ENGAGED" if state.estop_engaged else "e-stop off"
        fault = tripped or state.estop_engaged
        lines.append((f"watchdog {watchdog}  {estop}", RED if fault else WHITE))
        rejected = view.rejected
        task = "task: DONE" if state.task_success else "task: not yet"
        if rejected:
            detail = " ".join(
                f"{k}={v}" for k, v in sorted(rejected.items(), key=lambda kv: -kv[1])
            )
            lines.append((f"{task}  refused {sum(rejected.values())}: {detail}"[:56], YELLOW))
        else:
            lines.append((f"{task}  refused 0", GREEN if state.task_success else WHITE))
        if any((state.base_x, state.base_y, state.base_yaw, state.base_v)):
            base = f"base x={state.base_x:+.2f} y={state.base_y:+.2f} yaw={state.base_yaw:+.2f}"
            lines.append((base, GREY_TEXT))
        joints = " ".join(f"{q:+.2f}" for q in state.joint_positions[: state.n_joints])
        if joints:
            lines.append((f"joints {joints}"[:52], GREY_TEXT))
    if hold_reason:
        lines.append((f"arm holds: {HOLD_TEXT.get(hold_reason, hold_reason)}"[:52], YELLOW))
    return lines


def robot_panel(status: Any) -> Panel | None:
    """The robot-state panel (right side), or None without a robot link."""
    view = getattr(status, "robot", None)
    if view is None:
        return None
    lines = robot_lines(view, getattr(status, "hold_reason", ""))
    return Panel(tuple(lines), anchor="right", width=0.40)


def text_scale(img: np.ndarray) -> float:
    """Font scale for the image: 0.5 at 640 px wide, larger for larger frames (a 1280 px
    frame shrunk into a GIF stays readable)."""
    return max(0.5, 0.5 * img.shape[1] / 640)


def draw_panel(img: np.ndarray, panel: Panel, top: int | None = None) -> int:
    """Draw ``panel``; returns the y just below it (for stacking)."""
    height, width = img.shape[:2]
    scale = text_scale(img)
    line = round(36 * scale)
    panel_h = line * len(panel.lines) + round(20 * scale)
    pad = round(16 * scale)
    panel_w = int(width * panel.width)
    if panel.anchor == "right":
        # as wide as its longest line (up to the whole image): the right edge clips nothing
        widest = max((cv2.getTextSize(t, FONT, scale, 1)[0][0] for t, _ in panel.lines), default=0)
        panel_w = min(width, max(panel_w, widest + 2 * pad))
        x0, y0 = width - panel_w, int(height * 0.20) if top is None else top
    elif panel.anchor == "top-left":
        x0, y0 = 0, 0
    else:
        x0, y0 = 0, height - panel_h
    overlay = img.copy()
    cv2.rectangle(overlay, (x0, y0), (x0 + panel_w, y0 + panel_h), (0, 0, 0), -1)
    cv2.addWeighted(overlay, 0.45, img, 0.55, 0, dst=img)
    y = y0 + line
    for text, color in panel.lines:
        _text(img, text, (x0 + pad, y), color, scale)
        y += line
    return y0 + panel_h + 4


def draw_overlay(
    image: np.ndarray | None,
    obs: Observation,
    commands: Commands,
    status: Any,
    buttons: Sequence[MenuButton] = (),
    *,
    flip_image: bool = False,
    panels: Sequence[Panel] = (),
) -> np.ndarray:
    """A new annotated BGR image (the input frame is not modified). ``obs`` is in the
    operator's frame; ``flip_image`` mirrors the camera image to match it."""
    if image is None:
        img = blank_canvas(obs.image_size)
    else:
        img = cv2.flip(image, 1) if flip_image else image.copy()
    if buttons:
        draw_menu(img, buttons, commands)
    draw_hands(img, obs)
    status_box = status_panel(commands, status, "mirror view" if flip_image else "")
    # bottom-left under a hover menu (its buttons use the top row and the bottom-right
    # corner); otherwise at the top, clear of hands low in the picture
    anchor = "bottom-left" if buttons else "top-left"
    below_status = draw_panel(img, replace(status_box, anchor=anchor))
    # right-hand panels: below the menu row (the status panel is at the bottom), or below
    # the status panel at the top
    top = None if buttons else below_status
    robot = robot_panel(status)
    for panel in (*([robot] if robot is not None else []), *panels):
        top = draw_panel(img, panel, top) if panel.anchor == "right" else draw_panel(img, panel)
    return img


def draw_guide(img: np.ndarray, guide: dict) -> np.ndarray:
    """Enrolment (`gesture-daemon enrol`): the prompt, a countdown or a progress bar.

    ``guide`` is ``Progress.as_dict``: step, steps, phase, prompt, remaining_s, progress."""
    out = img.copy()
    width = out.shape[1]
    cv2.rectangle(out, (0, 0), (width, 58), (0, 0, 0), -1)
    phase = guide.get("phase", "")
    head = f"step {guide.get('step', 0)}/{guide.get('steps', 0)}: {guide.get('prompt', '')}"
    _text(out, head[:90], (8, 20), WHITE, 0.5)
    if phase == "countdown":
        _text(out, f"get ready... {guide.get('remaining_s', 0):.0f}", (8, 46), YELLOW, 0.7)
    elif phase == "record":
        bar = int((width - 16) * float(guide.get("progress", 0.0)))
        cv2.rectangle(out, (8, 36), (width - 8, 50), GREY, 1)
        cv2.rectangle(out, (8, 36), (8 + bar, 50), GREEN, -1)
        _text(out, f"hold it  ({guide.get('rows', 0)} hands)", (width - 190, 30), GREEN, 0.45)
    elif phase == "done":
        _text(out, "recorded, training...", (8, 46), GREEN, 0.6)
    return out
