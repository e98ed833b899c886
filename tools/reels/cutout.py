"""Cut one hand out of a real photo with a soft mask.

The region is the convex hull of MediaPipe's 21 landmarks plus a forearm stub that runs
from the wrist away from the middle-finger knuckle, grown by a margin. Inside it GrabCut
separates the hand from the photo's background, seeded with the landmark skeleton as sure
foreground; the mask is then feathered, so the pasted hand has no hard edge. Colours are
stored premultiplied by the mask, ready for alpha compositing after a warp.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

WRIST, INDEX_MCP, MIDDLE_MCP, PINKY_MCP = 0, 5, 9, 17


@dataclass(frozen=True, slots=True)
class CutoutStyle:
    margin: float = 0.3  # grow the hull by this fraction of the palm length
    feather: float = 0.04  # Gaussian sigma, as a fraction of the palm length
    segment: bool = True  # GrabCut the skin out of the grown hull (else keep the whole hull)
    forearm_length: float = 0.9  # forearm stub length, in palm lengths
    forearm_width: float = 1.1  # forearm stub width at the wrist, in palm widths
    forearm_spread: float = 0.8  # the stub widens by this much per unit length, each side


@dataclass(frozen=True, slots=True)
class HandCutout:
    premultiplied: np.ndarray  # (h, w, 3) float32, BGR * alpha
    alpha: np.ndarray  # (h, w) float32 in [0, 1]
    landmarks_px: np.ndarray  # (21, 3): x, y in patch pixels, z in pixels (z * photo width)

    @property
    def size(self) -> tuple[int, int]:
        return self.alpha.shape[1], self.alpha.shape[0]

    def landmark_box_height(self) -> float:
        ys = self.landmarks_px[:, 1]
        return float(ys.max() - ys.min())


def cut_out_hand(
    image_bgr: np.ndarray, landmarks: np.ndarray, style: CutoutStyle = CutoutStyle()
) -> HandCutout:
    """Cut the hand whose normalized ``landmarks`` (21, 3) lie in ``image_bgr``."""
    height, width = image_bgr.shape[:2]
    points = landmarks[:, :2] * (width, height)
    palm_length = float(np.linalg.norm(points[MIDDLE_MCP] - points[WRIST]))
    palm_width = float(np.linalg.norm(points[INDEX_MCP] - points[PINKY_MCP]))
    if palm_length < 4.0:
        raise ValueError("hand too small to cut out (palm shorter than 4 px)")
    palm_width = max(palm_width, 0.5 * palm_length)

    along = (points[WRIST] - points[MIDDLE_MCP]) / palm_length  # towards the elbow
    across = np.array([-along[1], along[0]])
    half = 0.5 * style.forearm_width * palm_width
    far = points[WRIST] + along * style.forearm_length * palm_length
    spread = style.forearm_spread * style.forearm_length * palm_length  # arms bend sideways
    forearm = np.array(
        [
            points[WRIST] + across * half,
            points[WRIST] - across * half,
            far - across * (half + spread),
            far + across * (half + spread),
        ]
    )
    margin = style.margin * palm_length
    sigma = style.feather * palm_length
    pad = margin + 3.0 * sigma
    outline = np.vstack([points, forearm])
    x0 = int(max(np.floor(outline[:, 0].min() - pad), 0))
    y0 = int(max(np.floor(outline[:, 1].min() - pad), 0))
    x1 = int(min(np.ceil(outline[:, 0].max() + pad), width))
    y1 = int(min(np.ceil(outline[:, 1].max() + pad), height))

    offset = np.array([x0, y0])
    region = np.zeros((y1 - y0, x1 - x0), np.uint8)
    hull = cv2.convexHull(np.round(points - offset).astype(np.int32))
    cv2.fillConvexPoly(region, hull, 255)
    cv2.fillConvexPoly(region, np.round(forearm - offset).astype(np.int32), 255)
    grow = max(round(margin), 1)
    region = cv2.dilate(region, _disk(grow))
    patch_u8 = np.ascontiguousarray(image_bgr[y0:y1, x0:x1])
    if style.segment:
        mask = _segment(patch_u8, region, points - offset, forearm - offset, palm_length)
    else:
        mask = region
    alpha = cv2.GaussianBlur(mask.astype(np.float32) / 255.0, (0, 0), sigmaX=max(sigma, 0.5))
    # The forearm fades out towards its far end instead of ending in a straight cut.
    ys, xs = np.mgrid[y0:y1, x0:x1].astype(np.float32)
    distance = (xs - points[WRIST, 0]) * along[0] + (ys - points[WRIST, 1]) * along[1]
    fade_length = style.forearm_length * palm_length
    alpha *= np.clip(1.0 - (distance - 0.3 * fade_length) / (0.7 * fade_length), 0.0, 1.0)

    patch = patch_u8.astype(np.float32)
    landmarks_px = np.column_stack([points - offset, landmarks[:, 2] * width]).astype(np.float64)
    return HandCutout(
        premultiplied=patch * alpha[:, :, None],
        alpha=alpha,
        landmarks_px=landmarks_px,
    )


BONES = (
    (0, 1), (1, 2), (2, 3), (3, 4), (0, 5), (5, 6), (6, 7), (7, 8), (5, 9), (9, 10),
    (10, 11), (11, 12), (9, 13), (13, 14), (14, 15), (15, 16), (13, 17), (0, 17), (17, 18),
    (18, 19), (19, 20),
)  # fmt: skip
PALM = (0, 1, 5, 9, 13, 17)
SEGMENT_SIZE = 200  # pixels


def _segment(
    patch: np.ndarray,
    region: np.ndarray,
    points: np.ndarray,
    forearm: np.ndarray,
    palm_length: float,
) -> np.ndarray:
    """GrabCut inside ``region``, at most SEGMENT_SIZE pixels across (GrabCut is slow),
    then scaled back up."""
    full_size = (patch.shape[1], patch.shape[0])
    factor = min(1.0, SEGMENT_SIZE / max(full_size))
    if factor < 1.0:
        small = (
            max(round(full_size[0] * factor), 1),
            max(round(full_size[1] * factor), 1),
        )
        patch = cv2.resize(patch, small, interpolation=cv2.INTER_AREA)
        region_small = cv2.resize(region, small, interpolation=cv2.INTER_NEAREST)
        hand = _grabcut(
            patch, region_small, points * factor, forearm * factor, palm_length * factor
        )
        hand = cv2.resize(hand, full_size, interpolation=cv2.INTER_LINEAR)
        hand = np.where(hand >= 128, 255, 0).astype(np.uint8)
    else:
        hand = _grabcut(patch, region, points, forearm, palm_length)
    return np.minimum(hand, region)


def _grabcut(
    patch: np.ndarray,
    region: np.ndarray,
    points: np.ndarray,
    forearm: np.ndarray,
    palm_length: float,
) -> np.ndarray:
    """The palm, the finger bones and the forearm's axis are sure foreground; the hull and
    the forearm stub probable foreground; the rest of the grown region probable background."""
    labels = np.where(region > 0, cv2.GC_PR_BGD, cv2.GC_BGD).astype(np.uint8)
    probable = np.zeros_like(region)
    cv2.fillConvexPoly(probable, cv2.convexHull(np.round(points).astype(np.int32)), 255)
    cv2.fillConvexPoly(probable, np.round(forearm).astype(np.int32), 255)
    labels[probable > 0] = cv2.GC_PR_FGD
    sure = np.zeros_like(region)
    cv2.fillConvexPoly(sure, np.round(points[list(PALM)]).astype(np.int32), 255)
    thickness = max(round(0.12 * palm_length), 2)
    for a, b in BONES:
        pa, pb = np.round(points[[a, b]]).astype(int)
        cv2.line(sure, tuple(int(v) for v in pa), tuple(int(v) for v in pb), 255, thickness)
    wrist = points[WRIST]
    elbow_side = 0.5 * (forearm[2] + forearm[3])
    axis_end = wrist + 0.25 * (elbow_side - wrist)
    axis_width = max(round(0.35 * np.linalg.norm(forearm[0] - forearm[1])), 2)
    cv2.line(sure, _pixel(wrist), _pixel(axis_end), 255, axis_width)
    labels[sure > 0] = cv2.GC_FGD
    background_model = np.zeros((1, 65), np.float64)
    foreground_model = np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)  # GrabCut's k-means starts from OpenCV's RNG: fix it for determinism
    cv2.grabCut(patch, labels, None, background_model, foreground_model, 4, cv2.GC_INIT_WITH_MASK)
    hand = np.isin(labels, (cv2.GC_FGD, cv2.GC_PR_FGD)).astype(np.uint8) * 255
    # Keep the blob connected to the palm, close small holes, and never leave the region.
    count, components = cv2.connectedComponents(hand)
    if count > 2:
        keep = np.unique(components[(sure > 0) & (hand > 0)])
        hand = np.isin(components, keep[keep > 0]).astype(np.uint8) * 255
    closing = max(round(0.06 * palm_length), 1)
    return cv2.morphologyEx(hand, cv2.MORPH_CLOSE, _disk(closing))


def _pixel(point: np.ndarray) -> tuple[int, int]:
    return round(point[0]), round(point[1])


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
