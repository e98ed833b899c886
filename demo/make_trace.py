"""The demo's landmark traces, made by the project's tracegen (a kinematic hand sized from
real MediaPipe hands), in raw camera coordinates of a camera facing the operator (the
daemon's default ``camera.facing = operator``: the operator's right is the image's left).
The daemon runs its classifier, filter, debounce, operator frame and policy on them, with
no camera or model:

* ``husky_drive_trace()``: the `husky_drive` reel's script (docs/REELS.md), the demo's
  input when ../shared/data is absent; committed as demo/husky_drive_trace.jsonl;
* ``softhand_tray_trace()``: kinova_softhand puts the orange in the tray (scene
  `tray_orange`), written by the demo at run time.

    .venv/bin/python demo/make_trace.py        # rewrites demo/husky_drive_trace.jsonl
"""

from __future__ import annotations

import sys
from pathlib import Path

from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.tools.tracegen import HandSpec, Trace, blend

TRACE_PATH = Path(__file__).resolve().parent / "husky_drive_trace.jsonl"
ASPECT = 640 / 480

Point = tuple[float, float]


def camera(point: Point) -> Point:
    """A point in the operator's frame (x to their right) in the camera image facing them."""
    return (1.0 - point[0], point[1])


def husky_drive_trace() -> Trace:
    """Left fist still, up by 0.15 of the height, hold (drive); gone; right palm, then fist."""
    fist, palm = Gesture.CLOSED_FIST, Gesture.OPEN_PALM
    low, high, right = (0.40, 0.65), (0.40, 0.50), (0.62, 0.75)
    trace = Trace(fps=30.0)
    trace.nothing(0.3)
    trace.hold(0.6, left=HandSpec(fist, low, with_world=False))
    trace.move(1.0, left=HandSpec(fist, low, to=high, with_world=False))
    trace.hold(2.0, left=HandSpec(fist, high, with_world=False))
    trace.nothing(0.7)
    trace.hold(1.0, right=HandSpec(palm, right, with_world=False))
    trace.hold(1.5, right=HandSpec(fist, right, with_world=False))
    trace.nothing(0.5)
    return trace


# The SoftHand pick and place (kinova_softhand, natural mapping, gain 1 m per image-height
# unit on every axis; EE home (0.45, 0.0, 0.30) m, arm base frame x forward, y left, z up).
ORANGE = (0.40, -0.22)  # m, scenes/tray.py
TRAY_DROP = (0.40, 0.27)  # m, inside the tray (centre (0.42, 0.33), inner half 0.115)
GRASP_Z, CARRY_Z, DROP_Z = 0.06, 0.25, 0.09
HOME = (0.45, 0.0, 0.30)
GRIP = 0.7  # synergy closure of the grasping hand (a firm grip, not a full fist)


def softhand_tray_trace() -> Trace:
    """The left hand (the second hand: its "up" is the robot's forward x) shows an open palm,
    rests (it engages), lowers 0.05 (x 0.45 -> 0.40 m) and leaves; the right hand shows an
    open palm, rests (it engages), moves to its right and down (over the orange, y -0.22,
    z 0.06), closes to a grip, lifts, carries to its left (over the tray, y +0.27), lowers,
    opens, rises and leaves. The wrist (landmark 0) follows the path, so closing the hand
    does not move it."""
    open_hand, grip = blend(0.0), blend(GRIP)
    trace = Trace(fps=30.0)

    def right(shape, at: Point, to: Point | None = None) -> HandSpec:
        return HandSpec(Gesture.OPEN_PALM, camera(at), None if to is None else camera(to),
                        shape=shape, anchor=0, with_world=False)  # fmt: skip

    def left(at: Point, to: Point | None = None) -> HandSpec:
        return HandSpec(Gesture.OPEN_PALM, camera(at), None if to is None else camera(to),
                        anchor=0, with_world=False)  # fmt: skip

    second, lowered = (0.30, 0.55), (0.30, 0.55 + (HOME[0] - ORANGE[0]))
    trace.nothing(0.3)
    trace.hold(0.5, left=left(second))
    trace.move(0.4, left=left(second, lowered))
    trace.hold(0.3, left=left(lowered))
    start = (0.62, 0.45)
    above = (start[0] + (HOME[1] - ORANGE[1]) / ASPECT, start[1] + (HOME[2] - GRASP_Z))
    lifted = (above[0], above[1] - (CARRY_Z - GRASP_Z))
    over_tray = (lifted[0] - (TRAY_DROP[1] - ORANGE[1]) / ASPECT, lifted[1])
    lowered_tray = (over_tray[0], over_tray[1] + (CARRY_Z - DROP_Z))
    away = (lowered_tray[0], lowered_tray[1] - 0.12)
    trace.hold(0.6, right=right(open_hand, start))
    trace.move(1.6, right=right(open_hand, start, above))
    trace.hold(0.6, right=right(open_hand, above))
    trace.hold(1.0, right=right(grip, above))
    trace.move(0.8, right=right(grip, above, lifted))
    trace.hold(0.3, right=right(grip, lifted))
    trace.move(2.0, right=right(grip, lifted, over_tray))
    trace.hold(0.5, right=right(grip, over_tray))
    trace.move(0.7, right=right(grip, over_tray, lowered_tray))
    trace.hold(0.3, right=right(grip, lowered_tray))
    trace.hold(1.0, right=right(open_hand, lowered_tray))
    trace.move(0.5, right=right(open_hand, lowered_tray, away))
    trace.hold(0.3, right=right(open_hand, away))
    trace.nothing(0.5)
    return trace


def main() -> int:
    path = husky_drive_trace().write_jsonl(TRACE_PATH)
    print(f"{path} ({path.stat().st_size // 1024} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
