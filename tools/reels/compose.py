"""Place hand cut-outs on a background: the paste transform and the compositing.

One 2x3 affine matrix per hand and frame maps cut-out pixels to frame pixels; the very
same matrix maps the cut-out's landmarks, which is where the ground truth comes from.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
from gesture_teleop.tools.reels.cutout import HandCutout
from gesture_teleop.tools.reels.script import Background, Pose
from gesture_teleop.tools.reels.sources import ReelDataError


def render_background(background: Background, size: tuple[int, int], data_dir: Path) -> np.ndarray:
    """The static background (BGR uint8) of a reel."""
    width, height = size
    if background.kind == "color":
        return np.full((height, width, 3), background.color, np.uint8)
    if background.kind == "image":
        file = data_dir / str(background.image)
        image = cv2.imread(str(file), cv2.IMREAD_COLOR)
        if image is None:
            raise ReelDataError(f"background image missing or unreadable: {file}")
        image = _cover(image, size)
        if background.blur > 0:
            image = cv2.GaussianBlur(image, (0, 0), sigmaX=background.blur)
        return image
    # "noise": a seeded, smooth, mostly grey wall-like texture around the base colour.
    rng = np.random.default_rng(background.seed)
    coarse = rng.normal(0.0, 16.0, size=(6, 8, 1)) + rng.normal(0.0, 4.0, size=(6, 8, 3))
    fine = rng.normal(0.0, 4.0, size=(60, 80, 1))
    texture = cv2.resize(coarse.astype(np.float32), size, interpolation=cv2.INTER_CUBIC)
    texture += cv2.resize(fine.astype(np.float32), size, interpolation=cv2.INTER_CUBIC)[:, :, None]
    shade = np.linspace(12.0, -12.0, height, dtype=np.float32)[:, None, None]
    image = np.asarray(background.color, np.float32) + texture + shade
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def placement(cutout: HandCutout, anchor: int, pose: Pose, flip: bool, size: tuple[int, int]):
    """The affine matrix (2x3) taking cut-out pixels to frame pixels, and its scale.

    The cut-out is mirrored first if ``flip``, then scaled so its landmark box is
    ``pose.height`` of the frame height, rotated by ``pose.rotate`` degrees counter-clockwise
    about the anchor landmark, and moved so the anchor lands on (pose.x, pose.y)."""
    width, height = size
    patch_width = cutout.size[0]
    mirror = np.array([[-1.0, 0.0, patch_width - 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    pre = mirror if flip else np.eye(3)
    anchor_px = pre[:2, :2] @ cutout.landmarks_px[anchor, :2] + pre[:2, 2]
    scale = pose.height * height / cutout.landmark_box_height()
    angle = math.radians(pose.rotate)
    # y points down, so a counter-clockwise turn on screen is a negative maths angle.
    cos, sin = math.cos(angle) * scale, math.sin(angle) * scale
    linear = np.array([[cos, sin], [-sin, cos]])
    target = np.array([pose.x * width, pose.y * height])
    matrix = np.eye(3)
    matrix[:2, :2] = linear
    matrix[:2, 2] = target - linear @ anchor_px
    return (matrix @ pre)[:2], scale


def transform_landmarks(
    cutout: HandCutout, matrix: np.ndarray, scale: float, size: tuple[int, int]
) -> np.ndarray:
    """The cut-out's landmarks in normalized frame coordinates (z scaled like x)."""
    width, height = size
    xy = cutout.landmarks_px[:, :2] @ matrix[:, :2].T + matrix[:, 2]
    z = cutout.landmarks_px[:, 2] * scale / width
    return np.column_stack([xy[:, 0] / width, xy[:, 1] / height, z])


def paste(frame: np.ndarray, cutout: HandCutout, matrix: np.ndarray) -> None:
    """Alpha-composite the warped cut-out into ``frame`` (BGR uint8, in place)."""
    height, width = frame.shape[:2]
    patch_w, patch_h = cutout.size
    corners = np.array([[0, 0], [patch_w, 0], [0, patch_h], [patch_w, patch_h]], np.float64)
    mapped = corners @ matrix[:, :2].T + matrix[:, 2]
    x0 = max(math.floor(mapped[:, 0].min()) - 1, 0)
    y0 = max(math.floor(mapped[:, 1].min()) - 1, 0)
    x1 = min(math.ceil(mapped[:, 0].max()) + 1, width)
    y1 = min(math.ceil(mapped[:, 1].max()) + 1, height)
    if x1 <= x0 or y1 <= y0:
        return  # entirely off screen
    local = matrix.copy()
    local[:, 2] -= (x0, y0)
    roi_size = (x1 - x0, y1 - y0)
    colour = cv2.warpAffine(cutout.premultiplied, local, roi_size, flags=cv2.INTER_LINEAR)
    alpha = cv2.warpAffine(cutout.alpha, local, roi_size, flags=cv2.INTER_LINEAR)
    roi = frame[y0:y1, x0:x1].astype(np.float32)
    blended = roi * (1.0 - alpha[:, :, None]) + colour
    frame[y0:y1, x0:x1] = np.clip(np.round(blended), 0, 255).astype(np.uint8)


def _cover(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Scale and centre-crop ``image`` to fill ``size`` exactly."""
    width, height = size
    scale = max(width / image.shape[1], height / image.shape[0])
    resized = cv2.resize(
        image,
        (max(width, round(image.shape[1] * scale)), max(height, round(image.shape[0] * scale))),
        interpolation=cv2.INTER_AREA,
    )
    top = (resized.shape[0] - height) // 2
    left = (resized.shape[1] - width) // 2
    return resized[top : top + height, left : left + width].copy()
