from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
sys.path.insert(0, str(ROOT))  # so tests can `import tests.support...`

# Unit test files that measure wall time, or run threads, processes or sockets in real
# time (the load-flaky ones among them). Every other unit test is pure CPU on its own data
# and gets the marker `parallel`: `make test` runs those on both cores (pytest-xdist), then
# everything else, these included, one test at a time as before (see the Makefile). A plain
# `pytest` runs all of them serially.
SERIAL_UNIT = {
    "daemon/test_daemon_failsafe.py",
    "daemon/test_daemon_feeds.py",
    "daemon/test_daemon_loop.py",
    "daemon/test_daemon_systemd.py",
    "daemon/test_robotlink.py",
    "perception/test_frame_sources.py",
    "protocol/test_transports.py",
    "protocol/test_zenoh_transport.py",
    "sim/test_script_sender.py",
    "sim/test_sim_authority.py",
    "sim/test_sim_safety.py",
}


def pytest_collection_modifyitems(config, items) -> None:
    unit = ROOT / "tests" / "unit"
    for item in items:
        path = Path(str(item.path))
        if path.is_relative_to(unit) and path.relative_to(unit).as_posix() not in SERIAL_UNIT:
            item.add_marker(pytest.mark.parallel)


@pytest.fixture
def netns():
    """A fresh private network namespace with multicast on lo (see tests/support/netns.py)."""
    from tests.support.netns import NetNamespace

    with NetNamespace() as ns:
        yield ns


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.fail(f"real data folder missing: {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def lerobot_env(tmp_path_factory):
    """The LeRobot dataset reader (lerobot-dataset), offline, caches in a temp dir."""
    cache = tmp_path_factory.mktemp("hf")
    os.environ["HF_HUB_OFFLINE"] = "1"
    os.environ["HF_HOME"] = str(cache)
    os.environ["HF_DATASETS_CACHE"] = str(cache / "datasets")
    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset
