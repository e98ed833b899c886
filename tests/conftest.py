from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
sys.path.insert(0, str(ROOT))  # so tests can `import tests.support...`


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
