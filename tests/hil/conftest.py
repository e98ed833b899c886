"""Session inputs and the per-test process chain of the HIL suite (see tests/hil/chain.py).

``GESTURE_TELEOP_HIL_MODEL`` (default ``lite``) picks the hand landmarker the daemon runs in
these tests: on a shared 2-core machine the full model takes 150-400 ms a frame under load,
too slow to keep a 250 ms robot watchdog fed, while lite keeps 10+ fps.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.hil import inputs
from tests.hil.chain import HIL_MODEL, Chain
from tests.hil.zenoh_chain import Tls, ZenohChain


@pytest.fixture(scope="session")
def hil_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("hil_inputs")


@pytest.fixture(scope="session")
def models():
    from gesture_teleop.daemon.perception.models import ensure_models

    return ensure_models(variant=HIL_MODEL, allow_fetch=False)


@pytest.fixture(scope="session")
def husky_reel(hil_dir, shared_data) -> tuple[Path, Path]:
    return inputs.build_reel("husky_drive", hil_dir, shared_data)


@pytest.fixture(scope="session")
def stretch_reel(hil_dir, shared_data) -> tuple[Path, Path]:
    return inputs.build_reel("stretch_menu", hil_dir, shared_data)


@pytest.fixture(scope="session")
def finger_video(shared_data) -> Path:
    path = shared_data / inputs.FINGER_VIDEO
    assert path.is_file(), path
    return path


@pytest.fixture(scope="session")
def long_drive_trace(husky_reel, hil_dir) -> Path:
    """The husky reel's left fist: still (onset), moved up 0.15, then held for 20 s."""
    _, truth = husky_reel
    hold = inputs.hold_frame(truth, "left_fist", 2.5)
    frames = [*range(hold), *[hold] * (30 * 20)]
    return inputs.write_trace(truth, frames, hil_dir / "long_drive.jsonl")


@pytest.fixture(scope="session")
def pulsed_drive_trace(husky_reel, hil_dir) -> Path:
    """The husky reel's left fist (onset, moved up, held 3 s), then no hand for 1 s, ten
    times over: an operator who engages again and again (a fresh onset every 4.x s)."""
    _, truth = husky_reel
    hold = inputs.hold_frame(truth, "left_fist", 2.5)
    gone = round(3.9 * 30)
    frames = [*[*range(hold), *[hold] * 90, *[gone] * 30] * 10]
    return inputs.write_trace(truth, frames, hil_dir / "pulsed_drive.jsonl")


@pytest.fixture(scope="session")
def short_drive_trace(husky_reel, hil_dir) -> Path:
    """The husky reel with the forward hold cut to 0.5 s (so the Husky stops well before the
    floor scene's stand): fist drive, no hand, right palm, right fist (gripper closes)."""
    _, truth = husky_reel
    hold = inputs.hold_frame(truth, "left_fist", 2.0)
    gone = round(3.9 * 30)
    frames = [*range(hold + 15), *range(gone, 228)]
    return inputs.write_trace(truth, frames, hil_dir / "short_drive.jsonl")


@pytest.fixture
def chain(netns, tmp_path, request):
    wire = getattr(request, "param", "lcm")
    run = Chain(netns, tmp_path, wire)
    yield run
    run.close()


@pytest.fixture(scope="session")
def regrip_trace(husky_reel, hil_dir) -> Path:
    """The husky reel's left fist (onset, moved up) held 6 s, then no hand for 1 s, then a
    fresh fist held 4 s: an operator who lets go and engages again."""
    _, truth = husky_reel
    hold = inputs.hold_frame(truth, "left_fist", 2.5)
    gone = round(3.9 * 30)
    frames = [*range(hold), *[hold] * 180, *[gone] * 30, *range(hold), *[hold] * 120]
    return inputs.write_trace(truth, frames, hil_dir / "regrip_drive.jsonl")


@pytest.fixture
def zchain(netns, tmp_path, request):
    """The chain over Zenoh (tests/hil/zenoh_chain.py): plain TCP, or mutual TLS with
    ``indirect=["zchain"]`` and the parameter "tls"."""
    tls = None
    if getattr(request, "param", "tcp") == "tls":
        tls = Tls.make(tmp_path / "tls", ("board-01", "robot-r1", "robot-r2"))
    chain = ZenohChain(netns, tmp_path, tls)
    yield chain
    chain.close()
