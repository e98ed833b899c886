from __future__ import annotations

import contextlib
import fcntl
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
sys.path.insert(0, str(ROOT))  # so tests can `import tests.support...`

# `make test` runs in two passes, both on the machine's two cores (pytest-xdist; see the
# Makefile). The first takes the pure CPU unit tests (marker `parallel`): every unit test but
# the files in SERIAL_UNIT, which measure wall time or run threads, processes or sockets in
# real time. The second takes everything else, where every test holds a lock the workers
# share (`_cpu_share`), by kind:
# - light (LIGHT): CPU work on fixed inputs with nothing measured against the clock (real
#   MediaPipe on recorded frames, the classifier, builds and packaging): runs beside anything;
# - real time (the default, so a new test is one): starts real-time processes (the HIL chain,
#   daemons, endpoints) or waits on the clock: one at a time, with a light test beside it at
#   most, which takes one core of the two. `--dist loadgroup` gives all of them, and the
#   exclusive ones, to one worker (group "clock"), in order; the other runs the light ones;
# - exclusive (EXCLUSIVE): measures wall time closely, runs MediaPipe at a camera's rate
#   against a watchdog, or keeps both cores busy: alone, as in a serial run.
# A plain `pytest` runs every test one at a time.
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
LIGHT = (
    "tests/integration/classifier/test_classify_command.py",
    "tests/integration/classifier/test_classify_rows.py",
    "tests/integration/classifier/test_enrol_command.py",
    "tests/integration/classifier/test_shipped_model_accuracy.py",
    "tests/integration/daemon/test_daemon_deploy.py",
    # the usage errors' exit status and line (no process gets as far as running)
    "tests/integration/daemon/test_daemon_errors.py::test_every_bad_flag_or_key_is_one_line",
    "tests/integration/daemon/test_daemon_errors.py::test_a_transport_that_cannot_open_is",
    "tests/integration/daemon/test_daemon_errors.py::test_gesture_sim_flags_are_one_line",
    "tests/integration/operator/",
    "tests/integration/packaging/test_cli.py",
    "tests/integration/packaging/test_dependencies.py",
    "tests/integration/packaging/test_lcm_java.py",
    "tests/integration/packaging/test_progress.py",
    "tests/integration/perception/test_hand_tracking_real.py",
    "tests/integration/perception/test_palm_search_cadence.py",
    "tests/integration/perception/test_parallel_hands.py",
    "tests/integration/perception/test_trace_roundtrip.py",
    "tests/integration/reels/",
)
# node id prefixes; the tests that failed under load in earlier runs are among them
EXCLUSIVE = (
    "tests/hil/test_hil_authority.py::test_a_second_sender_cannot_take_over_a_live_operator",
    "tests/hil/test_hil_camera_reconnect.py",
    "tests/hil/test_hil_failsafe.py::test_a_crash_line_mid_drive_is_skipped",
    "tests/hil/test_hil_faults.py::test_flood_of_bad_frames_changes_nothing",
    "tests/hil/test_hil_husky.py",
    "tests/hil/test_hil_kinova.py",
    "tests/hil/test_hil_stretch.py",
    "tests/integration/daemon/test_daemon_service.py::test_ready_watchdog_status_then_sigterm",
    "tests/integration/daemon/test_daemon_service.py::test_stalled_loop_stops_watchdog_pings",
    "tests/integration/daemon/test_memory_deny_write_execute.py",
    "tests/integration/daemon/test_model_variant_auto_daemon.py",
    "tests/integration/perception/test_model_variant_auto.py",
    "tests/integration/protocol/test_flood.py",
    "tests/unit/daemon/test_daemon_feeds.py",
    "tests/unit/daemon/test_daemon_loop.py",
    "tests/unit/sim/test_sim_safety.py",
)


def pytest_collection_modifyitems(config, items) -> None:
    unit = ROOT / "tests" / "unit"
    for item in items:
        path = Path(str(item.path))
        if path.is_relative_to(unit) and path.relative_to(unit).as_posix() not in SERIAL_UNIT:
            item.add_marker(pytest.mark.parallel)
        elif item.nodeid.startswith(EXCLUSIVE):
            item.add_marker(pytest.mark.exclusive)
            item.add_marker(pytest.mark.xdist_group("clock"))
        elif not item.nodeid.startswith(LIGHT):
            item.add_marker(pytest.mark.realtime)
            item.add_marker(pytest.mark.xdist_group("clock"))


@contextlib.contextmanager
def _cpu_share(item: pytest.Item) -> Iterator[None]:
    """Under pytest-xdist, hold the run's locks around a test by its kind (see above): the
    `cpu` lock shared by light and real-time tests and exclusive for the exclusive ones, and
    the `realtime` lock for the real-time ones. A turnstile gives a waiting exclusive test
    precedence, else the other worker's back-to-back shared holds could starve it. Outside
    xdist, tests run one at a time anyway."""
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    if run is None:
        yield
        return
    exclusive = item.get_closest_marker("exclusive") is not None
    locks = Path(tempfile.gettempdir()) / f"gesture-teleop-pytest-{run}"
    locks.mkdir(exist_ok=True)
    with contextlib.ExitStack() as held:
        turnstile, cpu, realtime = (
            held.enter_context(open(locks / name, "a")) for name in ("turnstile", "cpu", "realtime")
        )
        fcntl.flock(turnstile, fcntl.LOCK_EX)
        fcntl.flock(cpu, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        fcntl.flock(turnstile, fcntl.LOCK_UN)
        if item.get_closest_marker("realtime") is not None:
            fcntl.flock(realtime, fcntl.LOCK_EX)
        yield  # closing the files releases the locks


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    with _cpu_share(item):  # setup (session fixtures included), call and teardown
        yield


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
