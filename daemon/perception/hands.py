"""Hand tracking: MediaPipe Tasks HandLandmarker -> operator-labelled HandObservations.

``HandTracker(model_path, mirror=...)`` wraps the landmarker (VIDEO mode by default, two
hands, explicit thresholds). ``detect(image_bgr, t_ms)`` returns one
:class:`~gesture_teleop.daemon.perception.types.HandObservation` per hand with

- ``handedness`` for the **operator** (see :mod:`.handedness` for what ``mirror`` means:
  ``mirror=False`` = the image is as a camera facing the operator sees it, MediaPipe's
  label is used as it is; ``mirror=True`` = the image is mirrored (selfie view), the label
  is swapped),
  kept stable between frames by position continuity (VIDEO mode only);
- ``landmarks`` (21, 3) float32, normalized image coordinates;
- ``world_landmarks`` (21, 3) float32, metres, hand-centred;
- ``score``: MediaPipe's handedness confidence.

Hands come out sorted Left first, then Right.
"""

from __future__ import annotations

import contextlib
import ctypes
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from gesture_teleop.daemon.native_log import quiet_native
from gesture_teleop.daemon.perception import mediapipe_import
from gesture_teleop.daemon.perception.handedness import (
    HandednessConfig,
    HandednessTracker,
    operator_label,
)
from gesture_teleop.daemon.perception.types import HandObservation

RunningMode = Literal["video", "image"]

mediapipe_import.install()  # before mediapipe is first imported: skip its drawing/audio parts


def to_rgb(image_bgr: np.ndarray) -> np.ndarray:
    """BGR uint8 HxWx3 (OpenCV order) -> RGB, or ValueError for anything else."""
    if image_bgr.ndim != 3 or image_bgr.shape[2] != 3 or image_bgr.dtype != np.uint8:
        raise ValueError(
            f"expected an HxWx3 uint8 BGR image, got {image_bgr.shape} {image_bgr.dtype}"
        )
    return cv2.cvtColor(image_bgr, cv2.COLOR_BGR2RGB)


def to_mp_image(image_bgr: np.ndarray):
    """BGR uint8 HxWx3 (OpenCV order) -> mediapipe.Image (SRGB)."""
    return mp_image(to_rgb(image_bgr))


class _ImageMaker:
    """``mediapipe.Image(SRGB, rgb)`` without re-registering the C library's ~20
    function signatures on every image, which its constructor does (half of its Python
    time, ~0.05 ms a frame here): the same C call, ``MpImageCreateFromUint8Data`` (a copy
    of the pixels into MediaPipe's own image), into an Image made without its
    constructor. Uses mediapipe's private members (1.2.3, pinned): :func:`mp_image`
    falls back to the constructor where they are missing."""

    def __init__(self) -> None:
        from mediapipe.tasks.python.core import mediapipe_c_bindings, mediapipe_c_utils
        from mediapipe.tasks.python.vision.core import image as image_module

        self._image_type = image_module.Image
        self._lib = mediapipe_c_bindings.load_raw_library(image_module._CTYPES_SIGNATURES)
        self._create = self._lib.MpImageCreateFromUint8Data
        self._free_error = self._lib.MpErrorFree
        self._handle_status = mediapipe_c_utils.handle_status
        self._srgb = int(image_module.ImageFormat.SRGB)

    def __call__(self, rgb: np.ndarray):
        image = self._image_type.__new__(self._image_type)
        image._lib = self._lib
        image._image_ptr = ctypes.c_void_p()  # (freed by Image.__del__)
        error = ctypes.c_char_p()
        height, width = rgb.shape[:2]
        status = self._create(self._srgb, width, height,
                              rgb.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)), rgb.size,
                              ctypes.byref(image._image_ptr), ctypes.byref(error))  # fmt: skip
        try:
            self._handle_status(status, error)
        finally:
            if error.value is not None:
                self._free_error(error)
        return image


_image_maker: _ImageMaker | None = None
_image_maker_failed = False


def mp_image(rgb: np.ndarray):
    """RGB uint8 HxWx3 -> mediapipe.Image (SRGB), a copy of the pixels."""
    global _image_maker, _image_maker_failed
    if _image_maker is None and not _image_maker_failed:
        try:
            _image_maker = _ImageMaker()
        except (ImportError, AttributeError):
            _image_maker_failed = True
    if _image_maker is None or not rgb.flags.c_contiguous or rgb.dtype != np.uint8:
        import mediapipe as mp

        return mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb)
    return _image_maker(rgb)


def mp_running_mode(running_mode: RunningMode):
    from mediapipe.tasks.python import vision

    modes = {"video": vision.RunningMode.VIDEO, "image": vision.RunningMode.IMAGE}
    if running_mode not in modes:
        raise ValueError(f"running_mode must be 'video' or 'image', got {running_mode!r}")
    return modes[running_mode]


def landmark_array(points) -> np.ndarray:
    """MediaPipe's list of landmarks -> (21, 3) float32."""
    return np.array([(p.x, p.y, p.z) for p in points], dtype=np.float32)


@dataclass(slots=True)
class LandmarkerHands:
    """A landmarker's result as arrays: per hand (21, 3) float32 landmarks and world
    landmarks, MediaPipe's label and its score (the fields of HandLandmarkerResult that
    the trackers use, with the same values)."""

    landmarks: list[np.ndarray]
    world: list[np.ndarray]
    labels: list[str]
    scores: list[float]

    @classmethod
    def of(cls, result) -> LandmarkerHands:
        """From MediaPipe's HandLandmarkerResult."""
        return cls(
            [landmark_array(hand) for hand in result.hand_landmarks],
            [landmark_array(hand) for hand in result.hand_world_landmarks],
            [h[0].category_name for h in result.handedness],
            [float(h[0].score) for h in result.handedness],
        )


def _xyz(landmarks_c) -> np.ndarray:
    """A C array of MpLandmarkC / MpNormalizedLandmarkC -> (n, 3) float32 (a copy)."""
    n = landmarks_c.landmarks_count
    pointer = landmarks_c.landmarks
    item = ctypes.sizeof(pointer._type_)
    address = ctypes.cast(pointer, ctypes.c_void_p).value
    buffer = (ctypes.c_char * (n * item)).from_address(address)
    # x, y, z are the struct's first three floats
    return np.ndarray((n, 3), np.float32, buffer, strides=(item, 4)).copy()


class _ArrayCall:
    """``detect_for_video`` that reads MediaPipe's C result straight into arrays.

    MediaPipe's own method turns the C result into ~90 Python objects a frame
    (``HandLandmarkerResult.from_ctypes``: one per landmark) that the trackers turn into
    arrays again, and frees the result with a second hop to its dispatcher thread. This
    calls the same C function the same way (through the landmarker's dispatcher, the
    same status checks) and copies the floats out with numpy; the free needs no thread.
    It uses the landmarker's private members (mediapipe 1.2.3, pinned in uv.lock):
    :func:`array_call` returns None where they are not there, and the trackers then use
    the public method. tests/integration/perception/test_parallel_hands.py checks both
    give the same values."""

    def __init__(self, impl, result_type, close) -> None:
        self._impl = impl
        self._result_type = result_type
        self._detect = impl._lib.MpHandLandmarkerDetectForVideo
        self._close = close

    def __call__(self, image, timestamp_ms: int) -> LandmarkerHands:
        result = self._result_type()
        self._detect(self._impl._handle, image._image_ptr, None, timestamp_ms,
                     ctypes.byref(result))  # fmt: skip
        try:
            labels, scores = [], []
            for i in range(result.handedness_count):
                category = result.handedness[i].categories[0]
                labels.append(category.category_name.decode("utf-8"))
                scores.append(category.score)
            return LandmarkerHands(
                [_xyz(result.hand_landmarks[i]) for i in range(result.hand_landmarks_count)],
                [
                    _xyz(result.hand_world_landmarks[i])
                    for i in range(result.hand_world_landmarks_count)
                ],
                labels,
                scores,
            )
        finally:
            self._close(ctypes.byref(result))


def array_call(impl) -> _ArrayCall | None:
    """An :class:`_ArrayCall` for MediaPipe HandLandmarker ``impl``, if this mediapipe
    has the members it needs."""
    try:
        from mediapipe.tasks.python.vision import hand_landmarker

        close = impl._lib._lib.MpHandLandmarkerCloseResult
        return _ArrayCall(impl, hand_landmarker.MpHandLandmarkerResultC, close)
    except AttributeError:
        return None


def hand_centre(landmarks: np.ndarray) -> np.ndarray:
    """The mean of the landmarks' (x, y): ``landmarks[:, :2].mean(axis=0)``, the same
    value without the wrapper of ``.mean()`` (every hand of every frame)."""
    return np.add.reduce(landmarks[:, :2], axis=0) / len(landmarks)


def label_hands(
    landmarks: list[np.ndarray],
    world: list[np.ndarray],
    mediapipe_labels: list[str],
    scores: list[float],
    mirror: bool,
    continuity: HandednessTracker,
    t_ms: float,
) -> list[HandObservation]:
    """Per-hand arrays + MediaPipe's labels -> operator-labelled observations kept stable
    by ``continuity``, sorted Left first."""
    labels = [operator_label(name, mirror=mirror) for name in mediapipe_labels]
    centres = [hand_centre(lm) for lm in landmarks]
    labels = continuity.assign(labels, scores, centres, float(t_ms))
    hands = [
        HandObservation(
            handedness=label,
            landmarks=lm,
            world_landmarks=world[i] if i < len(world) else None,
            score=scores[i],
        )
        for i, (label, lm) in enumerate(zip(labels, landmarks, strict=True))
    ]
    hands.sort(key=lambda h: h.handedness)
    return hands


class MonotonicTimestamps:
    """VIDEO mode needs strictly increasing timestamps; equal or backward ones (a source
    that repeats a clock value) are nudged forward by 1 ms."""

    def __init__(self) -> None:
        self.last_ms: int | None = None

    def __call__(self, t_ms: int) -> int:
        t_ms = int(t_ms)
        if self.last_ms is not None and t_ms <= self.last_ms:
            t_ms = self.last_ms + 1
        self.last_ms = t_ms
        return t_ms


class QuietLandmarker:
    """A MediaPipe landmarker whose construction, first frames and close (all that
    MediaPipe, LiteRT and TFLite print to stderr) go through daemon/native_log.py."""

    NOISY_FRAMES = 2  # the absl warnings come on the first frame

    def __init__(self, create) -> None:
        with quiet_native():
            self._impl = create()
        self._noisy = self.NOISY_FRAMES
        self._arrays = array_call(self._impl)

    def _call(self, method, *args):
        if self._noisy <= 0:
            return method(*args)
        self._noisy -= 1
        with quiet_native():
            return method(*args)

    def detect_for_video(self, image, timestamp_ms: int):
        return self._call(self._impl.detect_for_video, image, timestamp_ms)

    def hands_for_video(self, image, timestamp_ms: int) -> LandmarkerHands:
        """``detect_for_video`` as :class:`LandmarkerHands` (read from the C result
        directly where this mediapipe allows it, see :class:`_ArrayCall`)."""
        if self._noisy > 0 or self._arrays is None:
            return LandmarkerHands.of(self.detect_for_video(image, timestamp_ms))
        return self._arrays(image, timestamp_ms)

    def detect(self, image):
        return self._call(self._impl.detect, image)

    def close(self) -> None:
        self._arrays = None
        with quiet_native():
            self._impl.close()


class LandmarkerOwner:
    """Closes the MediaPipe landmarker in ``self._landmarker`` exactly once."""

    _landmarker = None

    def close(self) -> None:
        if self._landmarker is not None:
            self._landmarker.close()
            self._landmarker = None

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()


@dataclass(frozen=True, slots=True)
class LandmarkerSettings:
    """A validated hand model + MediaPipe thresholds; ``.create()`` builds landmarkers."""

    model_path: Path
    min_hand_detection_confidence: float = 0.5
    min_hand_presence_confidence: float = 0.5
    min_tracking_confidence: float = 0.5

    def __post_init__(self) -> None:
        for name in (
            "min_hand_detection_confidence",
            "min_hand_presence_confidence",
            "min_tracking_confidence",
        ):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        if not Path(self.model_path).is_file():
            raise FileNotFoundError(f"hand model not found: {self.model_path}")

    def create(self, running_mode: RunningMode, num_hands: int):
        """A mediapipe HandLandmarker for ``num_hands`` hands."""
        from mediapipe.tasks.python import BaseOptions, vision

        if num_hands < 1:
            raise ValueError(f"num_hands must be >= 1, got {num_hands}")
        options = vision.HandLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(self.model_path)),
            running_mode=mp_running_mode(running_mode),
            num_hands=num_hands,
            min_hand_detection_confidence=self.min_hand_detection_confidence,
            min_hand_presence_confidence=self.min_hand_presence_confidence,
            min_tracking_confidence=self.min_tracking_confidence,
        )
        return QuietLandmarker(lambda: vision.HandLandmarker.create_from_options(options))


class HandTracker(LandmarkerOwner):
    model_variant = "custom"  # which cached model (full | lite), set by whoever built it

    def __init__(
        self,
        model_path: str | Path,
        *,
        running_mode: RunningMode = "video",
        num_hands: int = 2,
        min_hand_detection_confidence: float = 0.5,
        min_hand_presence_confidence: float = 0.5,
        min_tracking_confidence: float = 0.5,
        mirror: bool = False,
        handedness: HandednessConfig | None = None,
    ) -> None:
        settings = LandmarkerSettings(
            Path(model_path),
            min_hand_detection_confidence,
            min_hand_presence_confidence,
            min_tracking_confidence,
        )
        self.model_path = settings.model_path
        self.running_mode = running_mode
        self.mirror = mirror
        self._landmarker = settings.create(running_mode, num_hands)
        self._timestamps = MonotonicTimestamps()
        self._continuity = HandednessTracker(handedness or HandednessConfig())

    def detect(self, image_bgr: np.ndarray, t_ms: int = 0) -> list[HandObservation]:
        """Hands in one frame. ``t_ms`` is the capture time (VIDEO mode; ignored in IMAGE
        mode). Raises RuntimeError if the tracker was closed."""
        if self._landmarker is None:
            raise RuntimeError("HandTracker is closed")
        image = to_mp_image(image_bgr)
        if self.running_mode == "video":
            t_ms = self._timestamps(t_ms)
            result = self._landmarker.detect_for_video(image, t_ms)
        else:
            result = self._landmarker.detect(image)
        return self.observations(result, t_ms)

    @property
    def landmarker(self):
        """The underlying landmarker (for benchmarks timing MediaPipe alone): it has
        ``detect_for_video`` and ``detect``."""
        return self._landmarker

    def observations(self, result, t_ms: int) -> list[HandObservation]:
        """A HandLandmarkerResult -> operator-labelled, continuity-checked observations
        (the post-processing step of :meth:`detect`)."""
        video = self.running_mode == "video"
        continuity = self._continuity if video else HandednessTracker(self._continuity.config)
        return label_hands(
            [landmark_array(hand) for hand in result.hand_landmarks],
            [landmark_array(hand) for hand in result.hand_world_landmarks],
            [h[0].category_name for h in result.handedness],
            [float(h[0].score) for h in result.handedness],
            self.mirror,
            continuity,
            t_ms,
        )

    def reset(self) -> None:
        """Forget handedness continuity (e.g. after a source restart)."""
        self._continuity.reset()
