"""Synthetic hands from the kinematic hand model (handmodel.py), labelled by geometry.

``synthesize`` draws an archetype (open, fist, point, thumb, gun and the None-class
shapes), its joint angles and an orientation, and labels the projected hand by the
orientation rules of the class definitions (rules.py, in the image plane, exactly as
every real row is labelled), not by intention.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture
from gesture_teleop.training import handmodel as hm
from gesture_teleop.training.datasets import CLASS_INDEX, LandmarkSet
from gesture_teleop.training.rules import label_by_rules

Rng = np.random.Generator


def _deg(rng: Rng, lo: float, hi: float, n: int | None = None) -> np.ndarray:
    return np.radians(rng.uniform(lo, hi, n))


def _finger(rng: Rng, state: str) -> np.ndarray:
    ranges = {
        "extended": ((-10, 12), (0, 15), (0, 12)),
        "flexed": ((55, 95), (75, 110), (35, 75)),
        "loose": ((35, 70), (60, 100), (20, 60)),  # a fist not squeezed tight
        "half": ((15, 50), (35, 80), (15, 50)),
        "hook": ((0, 25), (70, 105), (40, 75)),
        "curved": ((20, 45), (20, 50), (10, 35)),
        "loop": ((15, 50), (45, 90), (20, 55)),  # the index of OK / pinch, tip on the thumb
    }[state]
    return np.array([_deg(rng, lo, hi) for lo, hi in ranges])


THUMB_STATES = {
    # spread, palmar, mcp flex, ip flex, bend direction (degrees)
    "out": ((35, 75), (5, 35), (0, 20), (0, 25), (30, 50)),
    "up": ((45, 85), (0, 30), (0, 20), (-10, 20), (30, 50)),
    "wrapped": ((5, 25), (35, 60), (30, 60), (10, 45), (10, 40)),
    "tucked": ((0, 25), (20, 55), (10, 55), (10, 45), (10, 45)),
    "across": ((0, 30), (30, 70), (40, 90), (20, 70), (0, 30)),
    "side": ((0, 30), (0, 25), (0, 30), (0, 30), (20, 50)),
    "fist_side": ((0, 20), (10, 40), (30, 60), (20, 50), (20, 50)),
    "touch": ((15, 35), (35, 60), (10, 35), (10, 35), (40, 70)),
}


def _pose(rng: Rng, fingers: tuple[str, str, str, str], thumb: str) -> hm.HandPose:
    thumb = str(rng.choice(thumb.split("|")))
    t = [_deg(rng, lo, hi) for lo, hi in THUMB_STATES[thumb]]
    spread = fingers == ("extended",) * 4
    abduction = _deg(rng, -3, 12 if spread else 4, 4) * np.array([1, 0.3, -1, -1.5])
    return hm.HandPose(
        finger_flex=np.stack([_finger(rng, s) for s in fingers]),
        finger_abduction=abduction,
        thumb_spread=float(t[0]),
        thumb_palmar=float(t[1]),
        thumb_flex=np.array([t[2], t[3]]),
        thumb_bend_dir=float(t[4]),
    )


E, F = "extended", "flexed"
# name -> (finger states, thumb state(s) "a|b", key landmark pair that should point up,
#          cone sd around up (deg), spin range about that axis (deg))
ARCHETYPES: dict[str, tuple[tuple[str, str, str, str], str, tuple[int, int], float, float]] = {
    "open": ((E, E, E, E), "out", (0, 12), 22, 70),
    "fist": ((F, F, F, F), "wrapped|wrapped|fist_side", (0, 9), 90, 150),
    "fist_upright": ((F, F, F, F), "tucked|fist_side", (0, 9), 35, 120),  # thumb alongside
    "fist_loose": (("loose",) * 4, "wrapped|fist_side|tucked", (0, 9), 60, 150),
    # the thumb wrapped over the fingers, its tip solved onto the index's middle phalanx
    # (``touch_index(target=index_middle_phalanx)``), tight and loose
    "fist_over": ((F, F, F, F), "wrapped|across", (0, 9), 60, 150),
    "fist_over_loose": (("loose",) * 4, "wrapped|across", (0, 9), 60, 150),
    "point": ((E, F, F, F), "tucked|side", (5, 8), 20, 80),
    "thumb": ((F, F, F, F), "up", (2, 4), 20, 150),
    "gun": ((E, F, F, F), "up", (2, 4), 20, 150),
    # None-class shapes, mostly upright like the gestures they could be mistaken for
    "four": ((E, E, E, E), "across", (0, 12), 25, 70),
    "call": ((F, F, F, E), "up|out", (2, 4), 30, 150),
    "thumb_down": ((F, F, F, F), "up", (4, 2), 25, 150),  # key reversed: thumb points down
    "rock": ((E, F, F, E), "tucked", (0, 9), 30, 90),
    "victory": ((E, E, F, F), "tucked", (0, 9), 30, 90),
    "three": ((E, E, E, F), "tucked", (0, 9), 30, 90),
    "three_thumb": ((E, E, F, F), "out", (0, 9), 30, 90),
    "o_shape": (("curved",) * 4, "touch", (0, 9), 30, 90),
    "claw": (("half",) * 4, "out", (0, 9), 40, 120),
    "hook": (("hook",) * 4, "tucked", (0, 9), 40, 120),
    "pinch": (("loop", F, F, F), "touch", (0, 9), 40, 120),
    "ok": (("loop", E, E, E), "touch", (0, 9), 30, 90),
    "middle": ((F, E, F, F), "tucked|wrapped", (9, 12), 30, 120),  # the middle finger
    "pinky": ((F, F, F, E), "tucked|wrapped", (0, 9), 30, 120),
}
# How often each archetype is drawn when synthesising the None class.
# Every None shape the same (the hard negatives of issue 13 each have one; real rows of
# most of them come from one person only, so synthesis is what the others learn from).
NONE_MIX = dict.fromkeys(
    ("four", "call", "thumb_down", "rock", "victory", "three", "three_thumb", "o_shape",
     "claw", "hook", "pinch", "ok", "middle", "pinky"),
    1,
)  # fmt: skip


# ``synthesize(thumb_over_fists=True)`` (issue 13, wave 4; off in the shipped recipe):
# the thumb-over-the-fingers fists join the ClosedFist archetypes and the four's thumb
# is also drawn folded against the palm ("tucked"), not only across it.
THUMB_OVER_FISTS = ("fist_over", "fist_over_loose")
THUMB_OVER_THUMBS = {"four": "across|tucked"}

SHAPES = {
    "open": Gesture.OPEN_PALM, "fist": Gesture.CLOSED_FIST, "fist_upright": Gesture.CLOSED_FIST,
    "fist_loose": Gesture.CLOSED_FIST, "fist_over": Gesture.CLOSED_FIST,
    "fist_over_loose": Gesture.CLOSED_FIST, "point": Gesture.POINTING_UP,
    "thumb": Gesture.THUMB_UP, "gun": Gesture.FINGER_GUN,
}  # fmt: skip


def label_pose(archetype: str, image_points: np.ndarray) -> Gesture | None:
    """Class of a posed hand from its landmarks in the image (x right, y down): the
    archetype's shape labelled by the same orientation rules as every real row
    (rules.py, in the image plane); None = ambiguous (between two bounds, or an index
    that does not reach out in the image). Every other archetype is a None shape."""
    shape = SHAPES.get(archetype, Gesture.NONE)
    label = label_by_rules(np.asarray(image_points, float)[None], [CLASS_INDEX[shape]])[0]
    return None if label < 0 else GESTURE_CLASSES[label]


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking direction a to direction b."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    if np.linalg.norm(axis) < 1e-9:
        return np.eye(3) if a @ b > 0 else _axis_rotation(np.array([1.0, 0, 0]), np.pi)
    return _axis_rotation(axis, float(np.arccos(np.clip(a @ b, -1, 1))))


def _orientation(
    rng: Rng, sk_points: np.ndarray, key: tuple[int, int], cone_sd: float, spin_range: float
) -> np.ndarray:
    """Camera-from-hand rotation: the key direction lands within a cone around image-up
    (``cone_sd`` degrees, any azimuth, so also towards or away from the camera), then the
    hand spins about it, ``spin_range`` degrees either side of "palm to the camera"
    (a quarter of the time the back of the hand faces the camera instead)."""
    d = sk_points[key[1]] - sk_points[key[0]]
    tilt = np.radians(abs(rng.normal(0.0, cone_sd)))
    azimuth = rng.uniform(0, 2 * np.pi)
    target = np.array(
        [np.sin(tilt) * np.cos(azimuth), -np.cos(tilt), np.sin(tilt) * np.sin(azimuth)]
    )
    r = _align(d, target)
    normal = r @ np.array([0.0, 0.0, 1.0])  # palmar direction after alignment
    t = target / np.linalg.norm(target)
    n_perp = normal - (normal @ t) * t
    want = np.array([0.0, 0.0, -1.0]) - t[2] * t  # towards the camera, in the spin plane
    if np.linalg.norm(n_perp) < 1e-6 or np.linalg.norm(want) < 1e-6:
        spin0 = 0.0
    else:
        spin0 = np.arctan2(np.cross(n_perp, want) @ t, n_perp @ want)
    spin = spin0 + np.radians(rng.uniform(-spin_range, spin_range))
    if rng.random() < 0.25:
        spin += np.pi
    return _axis_rotation(t, float(spin)) @ r


def index_tip(points: np.ndarray) -> np.ndarray:
    return points[8]


def index_middle_phalanx(points: np.ndarray) -> np.ndarray:
    """Midway between the index PIP and DIP: where the thumb lies in a fist with the
    thumb wrapped over the fingers."""
    return (points[6] + points[7]) / 2


# Shapes whose thumb tip rests on the index (O, OK, pinch on its tip; the thumb-over
# fist on its middle phalanx): the thumb's angles are solved for the contact
# (``touch_index``), as a real hand closes the ring or the fist.
CONTACT = {"o_shape": index_tip, "pinch": index_tip, "ok": index_tip,
           "fist_over": index_middle_phalanx, "fist_over_loose": index_middle_phalanx}  # fmt: skip
_THUMB_LIMITS = np.radians([[-10, 90], [-10, 80], [-20, 90], [-20, 90], [-20, 40]])


def _thumb_params(pose: hm.HandPose) -> np.ndarray:
    return np.array([pose.thumb_spread, pose.thumb_palmar, *pose.thumb_flex, pose.thumb_cmc_flex])


def _with_thumb(pose: hm.HandPose, q: np.ndarray) -> hm.HandPose:
    return hm.HandPose(
        pose.finger_flex, pose.finger_abduction, float(q[0]), float(q[1]),
        np.array(q[2:4]), pose.thumb_bend_dir, float(q[4]),
    )  # fmt: skip


def touch_index(
    pose: hm.HandPose,
    sk: hm.Skeleton,
    tolerance_mm: float = 6.0,
    iterations: int = 25,
    target: Callable[[np.ndarray], np.ndarray] = index_tip,
) -> hm.HandPose | None:
    """The pose with the thumb's angles moved (damped Gauss-Newton, within joint limits)
    until the thumb tip meets ``target`` (of the hand's landmarks; the index tip by
    default); None if it is out of the thumb's reach."""
    q = _thumb_params(pose)
    for _ in range(iterations):
        p = hm.forward_kinematics(_with_thumb(pose, q), sk)
        error = target(p) - p[4]
        if np.linalg.norm(error) < tolerance_mm:
            return _with_thumb(pose, q)
        jac = np.zeros((3, 5))
        for k in range(5):
            dq = q.copy()
            dq[k] += 1e-4
            jac[:, k] = (hm.forward_kinematics(_with_thumb(pose, dq), sk)[4] - p[4]) / 1e-4
        step = np.linalg.solve(jac.T @ jac + 25.0 * np.eye(5), jac.T @ error)
        q = np.clip(q + step, _THUMB_LIMITS[:, 0], _THUMB_LIMITS[:, 1])
    return None


def synthesize_one(rng: Rng, archetype: str, broad: bool = False, thumb_over_fists: bool = False):
    """One posed, projected, noisy hand: (pixel landmarks (21, 3), label or None)."""
    fingers, thumb, key, cone_sd, spin = ARCHETYPES[archetype]
    if thumb_over_fists:
        thumb = THUMB_OVER_THUMBS.get(archetype, thumb)
    sk = hm.Skeleton.sample(rng)
    pose = _pose(rng, fingers, thumb)
    if archetype in CONTACT:
        for _ in range(8):
            touched = touch_index(pose, sk, target=CONTACT[archetype])
            if touched is not None:
                pose = touched
                break
            pose = _pose(rng, fingers, thumb)
    points = hm.forward_kinematics(pose, sk)
    r = _orientation(rng, points, key, 120.0 if broad else cone_sd, 180.0 if broad else spin)
    cam = (points - points[hm.WRIST]) @ r.T
    camera = hm.Camera(640, 480, float(rng.uniform(450, 900)))
    depth = rng.uniform(300, 1000)
    offset = np.array([rng.uniform(-0.25, 0.25) * depth, rng.uniform(-0.2, 0.2) * depth, depth])
    px = camera.project(cam + offset, depth_gain=float(rng.uniform(0.4, 0.9)))
    size = np.linalg.norm(px[:, :2] - px[0, :2], axis=1).max()
    px[:, :2] += rng.normal(0.0, rng.uniform(0.005, 0.025) * size, (21, 2))
    px[:, 2] += rng.normal(0.0, 0.04 * size, 21)
    return px, label_pose(archetype, px)


def synthesize(n_per_class: int, seed: int = 0, thumb_over_fists: bool = False) -> LandmarkSet:
    """Balanced synthetic set: ``n_per_class`` hands for each of the six classes
    (``thumb_over_fists``: see THUMB_OVER_FISTS)."""
    rng = np.random.default_rng(seed)
    want = {g: n_per_class for g in GESTURE_CLASSES}
    got: dict[Gesture, list[np.ndarray]] = {g: [] for g in GESTURE_CLASSES}
    positives = {a: g for a, g in SHAPES.items() if thumb_over_fists or a not in THUMB_OVER_FISTS}
    none_names = list(NONE_MIX)
    none_p = np.array(list(NONE_MIX.values()), float)
    none_p /= none_p.sum()
    names: dict[Gesture, list[str]] = {g: [] for g in GESTURE_CLASSES}
    for _ in range(n_per_class * 60):
        if all(len(got[g]) >= want[g] for g in got):
            break
        if rng.random() < 0.3:  # positive archetypes seen at odd angles -> mostly None
            name, broad = str(rng.choice(list(positives))), True
        elif len(got[Gesture.NONE]) < want[Gesture.NONE] and rng.random() < 0.3:
            name, broad = str(rng.choice(none_names, p=none_p)), False
        else:
            short = [a for a, g in positives.items() if len(got[g]) < want[g]]
            if not short:
                name, broad = str(rng.choice(none_names, p=none_p)), False
            else:
                name, broad = str(rng.choice(short)), False
        px, label = synthesize_one(rng, name, broad, thumb_over_fists)
        if label is not None and len(got[label]) < want[label]:
            got[label].append(px)
            names[label].append(f"synthetic {name}" + (" (any angle)" if broad else ""))
    points, labels, tags = [], [], []
    for g, items in got.items():
        points += items
        labels += [CLASS_INDEX[g]] * len(items)
        tags += names[g]
    n = len(labels)
    return LandmarkSet(
        np.array(points), np.ones(n, bool), np.ones(n, bool), np.array(labels), "synthetic",
        tag=np.array(tags, dtype=object), variant="synthetic", origin="synthetic",
    )  # fmt: skip
