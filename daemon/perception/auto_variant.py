"""``--model-variant auto``: time both hand models on the first frames, keep the one that fits.

:class:`AutoVariantHands` holds a full and a lite hand tracker (the same tracker class
the daemon would build for either). On each of the first ``probe_frames`` image frames it
runs both, full first, and times each ``detect`` (wall time: what the frame budget is
spent in); the loop gets the full model's hands meanwhile, so no frame is lost. Then it
keeps **full** if the median full frame fits the frame budget (1 / camera fps) with
``margin`` to spare, else **lite**, closes the other, logs the choice with the numbers,
and from then on is just the chosen tracker (its tracking state is continuous: it has seen
every frame).

What the probe measures is what is in view during it: with no hand in view both models
run only palm detection, so on a machine that can just afford palm detection with the
full model but not two tracked hands, auto may pick full where lite would keep the rate
with two hands; docs/PERCEPTION.md gives the measured costs.
"""

from __future__ import annotations

import logging
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from gesture_teleop.daemon.perception.types import HandObservation, HandTracker

log = logging.getLogger(__name__)

PROBE_FRAMES = 10
MARGIN = 0.2  # full must leave 20 % of the frame budget for the rest of the frame


def choose_variant(full_ms: float, lite_ms: float, budget_ms: float, margin: float) -> str:
    """``full`` if it fits ``budget_ms`` with ``margin`` to spare (or lite is no faster)."""
    if full_ms <= (1.0 - margin) * budget_ms or full_ms <= lite_ms:
        return "full"
    return "lite"


class AutoVariantHands:
    """A hand tracker that is both variants for the first frames, then the one that fits."""

    def __init__(
        self,
        build: Callable[[str], HandTracker],
        *,
        frame_budget_s: float,
        probe_frames: int = PROBE_FRAMES,
        margin: float = MARGIN,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if not frame_budget_s > 0:
            raise ValueError(f"frame_budget_s must be > 0, got {frame_budget_s}")
        if probe_frames < 1:
            raise ValueError(f"probe_frames must be >= 1, got {probe_frames}")
        if not 0.0 <= margin < 1.0:
            raise ValueError(f"margin must be in [0, 1), got {margin}")
        self.frame_budget_s = frame_budget_s
        self.probe_frames = probe_frames
        self.margin = margin
        self._clock = clock
        self._trackers: dict[str, HandTracker] = {}
        try:
            for variant in ("full", "lite"):
                self._trackers[variant] = build(variant)
        except BaseException:
            self.close()
            raise
        self._times: dict[str, list[float]] = {"full": [], "lite": []}
        self._hands_seen = 0
        self.chosen: str | None = None
        self.choice: dict[str, Any] = {}  # the numbers behind the choice, once made

    @property
    def model_variant(self) -> str:
        """``full`` / ``lite`` once chosen; ``auto`` while probing."""
        return self.chosen or "auto"

    @property
    def tracker(self) -> HandTracker:
        """The tracker in use: the chosen one (the full one while probing)."""
        return self._trackers[self.chosen or "full"]

    def detect(self, image_bgr: np.ndarray, t_ms: int = 0) -> list[HandObservation]:
        if self.chosen is not None:
            return self._trackers[self.chosen].detect(image_bgr, t_ms)
        results = {}
        for variant, tracker in self._trackers.items():
            begin = self._clock()
            results[variant] = tracker.detect(image_bgr, t_ms)
            self._times[variant].append((self._clock() - begin) * 1e3)
        self._hands_seen = max(self._hands_seen, len(results["full"]))
        if len(self._times["full"]) >= self.probe_frames:
            self._choose()
        return results["full"]

    def _choose(self) -> None:
        full_ms = statistics.median(self._times["full"])
        lite_ms = statistics.median(self._times["lite"])
        budget_ms = self.frame_budget_s * 1e3
        chosen = choose_variant(full_ms, lite_ms, budget_ms, self.margin)
        self.choice = {
            "variant": chosen,
            "full_ms": full_ms,
            "lite_ms": lite_ms,
            "budget_ms": budget_ms,
            "margin": self.margin,
            "frames": len(self._times["full"]),
            "hands": self._hands_seen,
        }
        log.info(
            "model variant auto: %s (median frame full %.1f ms, lite %.1f ms on the first %d "
            "frames, up to %d hands in view; budget %.1f ms, full must fit in %.1f ms)",
            chosen,
            full_ms,
            lite_ms,
            len(self._times["full"]),
            self._hands_seen,
            budget_ms,
            (1.0 - self.margin) * budget_ms,
        )
        self.chosen = chosen
        dropped = self._trackers.pop("lite" if chosen == "full" else "full")
        dropped.close()

    def reset(self) -> None:
        for tracker in self._trackers.values():
            tracker.reset()

    def close(self) -> None:
        for tracker in self._trackers.values():
            tracker.close()
        self._trackers = {}

    def __enter__(self) -> AutoVariantHands:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
