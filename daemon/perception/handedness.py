"""Operator handedness: MediaPipe's label -> the operator's hand, kept stable over time.

What MediaPipe's label means, measured (tests/unit/perception/test_handedness_real.py):
with mediapipe 1.2.3 Tasks and the 0.10.21 hand models, the label is the chirality of the
hand *as it appears in the image*, read as an ordinary photo: in an un-mirrored frame of
an operator facing the camera, their right hand (thumb towards the image centre when the
palm faces the camera) is "Right". The old Solutions documentation says the opposite
("assumes the input image is mirrored"); the geometry of the landmarks (palm normal vs.
finger curl) settles it for the Tasks API, and MediaPipe's own expected test outputs agree.

``mirror`` states which kind of image the tracker gets:

- ``mirror=False`` (default): the image is as a camera facing the operator sees it (no
  flip). MediaPipe's label is the operator's hand as it is.
- ``mirror=True``: the image is mirrored (a selfie preview, or a camera/driver set to
  flip horizontally). A mirror turns a right hand into a left one, so the label is swapped.

Single-frame labels flicker when a hand is edge-on or the classifier is unsure (in the
Android sample video a palm-up hand reads "Left" for 8 frames in a row, at scores 0.56 to
0.94, in the middle of 200 "Right" frames). A hand that stays tracked cannot change sides,
so :class:`HandednessTracker` matches each detection to the hands of the previous frames
by position and keeps, per tracked hand, an evidence sum for its label: every frame adds
the classifier's score when it agrees and subtracts it when it disagrees, capped at
``max_evidence``. The label changes only when the evidence drops below zero: a new hand
whose first label was a weak guess is corrected at once, a hand tracked confidently for a
while needs about ``max_evidence`` confident contrary frames. Two hands in one frame never
share a label.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from gesture_teleop.daemon.perception.types import Handedness

_OTHER: dict[Handedness, Handedness] = {"Left": "Right", "Right": "Left"}


def other_hand(side: Handedness) -> Handedness:
    return _OTHER[side]


def operator_label(mediapipe_label: str, *, mirror: bool) -> Handedness:
    """Map MediaPipe's category name to the operator's hand (see module docstring)."""
    if mediapipe_label not in _OTHER:
        raise ValueError(f"unknown handedness label {mediapipe_label!r}")
    label: Handedness = mediapipe_label
    return _OTHER[label] if mirror else label


def geometric_side(landmarks: np.ndarray, *, palm_faces_camera: bool = False) -> Handedness:
    """The chirality of a hand from its shape, reading the image as an ordinary photo
    (x right, y down, z away from the camera). The normal n = (index MCP - wrist) x
    (pinky MCP - wrist) points out of the palm of a right hand and out of the back of a
    left one. The palm side is where the fingers curl (fingertips relative to their
    knuckles), or -z for an open palm shown to the camera (``palm_faces_camera``). Used to
    check what MediaPipe's labels mean; unreliable for a flat hand seen edge-on."""
    lm = np.asarray(landmarks, dtype=np.float64)
    normal = np.cross(lm[5] - lm[0], lm[17] - lm[0])
    if palm_faces_camera:
        palm_side = np.array([0.0, 0.0, -1.0])
    else:
        palm_side = lm[[8, 12, 16, 20]].mean(axis=0) - lm[[5, 9, 13, 17]].mean(axis=0)
    return "Right" if float(normal @ palm_side) > 0 else "Left"


@dataclass(frozen=True, slots=True)
class HandednessConfig:
    """Continuity parameters.

    max_jump: largest move of the hand centre between consecutive observations, in
        normalized image units (fraction of width/height), still counted as the same hand.
    max_evidence: cap of a tracked hand's label evidence (sum of agreeing classifier
        scores); as many confident contrary frames are needed to relabel it.
    track_timeout_ms: a hand unseen for longer is forgotten; its next detection starts
        fresh with the classifier's label.
    """

    max_jump: float = 0.25
    max_evidence: float = 10.0
    track_timeout_ms: float = 500.0

    def __post_init__(self) -> None:
        if not 0.0 < self.max_jump <= 2.0:
            raise ValueError(f"max_jump must be in (0, 2], got {self.max_jump}")
        if not self.max_evidence > 0:
            raise ValueError(f"max_evidence must be > 0, got {self.max_evidence}")
        if self.track_timeout_ms <= 0:
            raise ValueError(f"track_timeout_ms must be > 0, got {self.track_timeout_ms}")


@dataclass(slots=True)
class _Track:
    label: Handedness
    centre: np.ndarray
    last_ms: float
    evidence: float = 0.0


@dataclass(slots=True)
class HandednessTracker:
    """Assigns stable operator labels to the hands of successive frames."""

    config: HandednessConfig = field(default_factory=HandednessConfig)
    _tracks: list[_Track] = field(default_factory=list)

    def reset(self) -> None:
        self._tracks.clear()

    def assign(
        self, labels: list[Handedness], scores: list[float], centres: list[np.ndarray], t_ms: float
    ) -> list[Handedness]:
        """Return one operator label per detection (same order). ``labels`` are the
        classifier's operator labels (already mirror-mapped), ``centres`` the hand centres
        in normalized image coordinates."""
        cfg = self.config
        self._tracks = [t for t in self._tracks if t_ms - t.last_ms <= cfg.track_timeout_ms]
        n = len(labels)
        matches = self._match(centres)
        out: list[Handedness | None] = [None] * n
        for det, track in matches.items():
            if labels[det] == track.label:
                track.evidence = min(cfg.max_evidence, track.evidence + scores[det])
            else:
                track.evidence -= scores[det]
                if track.evidence < 0:
                    track.label = labels[det]
                    track.evidence = -track.evidence
            out[det] = track.label
        # Unmatched detections: the classifier's label, most confident first.
        for det in sorted((i for i in range(n) if out[i] is None), key=lambda i: -scores[i]):
            out[det] = labels[det]
        # Never two hands with one label: the less trusted one takes the other label.
        if n >= 2 and out[0] == out[1]:
            matched = set(matches)
            trust = [(i in matched, scores[i]) for i in range(2)]
            loser = 0 if trust[0] < trust[1] else 1
            out[loser] = other_hand(out[loser])  # type: ignore[arg-type]
        result: list[Handedness] = [label for label in out if label is not None]
        self._update(result, scores, centres, t_ms, matches)
        return result

    def _match(self, centres: list[np.ndarray]) -> dict[int, _Track]:
        """Detection index -> track, minimising total distance, gated by max_jump."""
        best: dict[int, _Track] = {}
        best_cost = float("inf")
        tracks = self._tracks
        if not tracks or not centres:
            return best
        k = min(len(tracks), len(centres))
        # every distance once (math.dist on 2-vectors: a few µs per frame instead of the
        # ~50 µs of np.linalg.norm calls in the loops below)
        dist = [[math.dist(c, t.centre) for t in tracks] for c in centres]
        gate = self.config.max_jump
        for dets in itertools.permutations(range(len(centres)), k):
            for trks in itertools.permutations(range(len(tracks)), k):
                close = [(d, t) for d, t in zip(dets, trks) if dist[d][t] <= gate]  # noqa: B905
                if len(close) < len(best):
                    continue
                cost = sum(dist[d][t] for d, t in close)
                # Prefer more matches, then lower cost (the first of equals).
                if len(close) > len(best) or cost < best_cost:
                    best, best_cost = {d: tracks[t] for d, t in close}, cost
        return best

    def _update(
        self,
        labels: list[Handedness],
        scores: list[float],
        centres: list[np.ndarray],
        t_ms: float,
        matches: dict[int, _Track],
    ) -> None:
        seen: list[_Track] = []
        for det, label in enumerate(labels):
            track = matches.get(det)
            if track is None:
                track = _Track(label=label, centre=centres[det], last_ms=t_ms)
                track.evidence = min(self.config.max_evidence, scores[det])
            elif track.label != label:  # forced to the other side by the one-label rule
                track.evidence = 0.0
            track.label, track.centre, track.last_ms = label, centres[det], t_ms
            seen.append(track)
        taken = {t.label for t in seen}
        kept = [t for t in self._tracks if all(t is not s for s in seen) and t.label not in taken]
        self._tracks = seen + kept
