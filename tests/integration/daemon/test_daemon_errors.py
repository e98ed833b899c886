"""Real `gesture-daemon` and `gesture-sim` processes on bad input (issue 12 §5): every
configuration, transport, model and preview error is one line naming the key or flag and
exit status 2, with nothing sent; a reload the daemon cannot read keeps the old config;
a fatal signal still gets the stop out; `record` on a full disk keeps only whole lines."""

from __future__ import annotations

import itertools
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
from gesture_teleop.protocol.messages import BaseVelocity, DaemonState, Heartbeat

from tests.integration.daemon.conftest import DAEMON, REPO, stalling_daemon

SIM = [sys.executable, "-m", "gesture_teleop.sim_endpoint.cli"]
VIDEO = "videos/dex_retargeting/human_hand_video.mp4"


def clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("GESTURE_TELEOP_", "NOTIFY"))}
    return {**env, "PYTHONUNBUFFERED": "1", **extra}


def run(argv: list[str], cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(
        argv, cwd=cwd, env=clean_env(), capture_output=True, text=True, timeout=timeout
    )


def one_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    return lines[0]


def corrupt_task(path: Path) -> Path:
    """A .task zip with the right member names and garbage inside (a damaged download)."""
    with zipfile.ZipFile(path, "w") as bundle:
        bundle.writestr("hand_detector.tflite", b"\x00" * 64)
        bundle.writestr("hand_landmarks_detector.tflite", b"not a model")
    return path


@pytest.fixture
def busy_port():
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        yield sock.getsockname()[1]


def test_every_bad_flag_or_key_is_one_line_exit_2_and_nothing_sent(
    tmp_path: Path, husky_trace: Path, busy_port: int, shared_data: Path
) -> None:
    bad_url = tmp_path / "bad_url.toml"
    bad_url.write_text('[transport]\nlcm_url = "bogus://nothing"\n')
    not_utf8 = tmp_path / "latin1.toml"
    not_utf8.write_bytes(b"[loop]\ncommand_rate_hz = 30 # caf\xe9\n")
    frozen = tmp_path / "frozen.toml"
    frozen.write_text("[loop]\nframe_timeout_s = 100000\n")
    model = corrupt_task(tmp_path / "hand.task")
    not_zip = tmp_path / "hand.bin"
    not_zip.write_bytes(b"\x89PNG not a zip")
    video = str(shared_data / VIDEO)
    cases = [  # (args, what the line must name)
        (["--gain", "base.v_max"], "--gain base.v_max"),
        (["--gain", "base.v_max=1e6"], "base.v_max"),
        (["--config", str(bad_url)], "transport.lcm_url"),
        (["--config", str(not_utf8)], "not UTF-8"),
        (["--config", str(frozen)], "loop.frame_timeout_s"),
        (["--transport", "can", "--can-interface", "nope"], "transport.can_interface"),
        (["--preview-port", "8099", "--preview-bind", "nonsense.invalid"], "preview.bind"),
        (["--preview-port", str(busy_port)], "preview.port"),
        (["--source", video, "--hand-model", str(model), "--no-fetch"], "perception.hand_model"),
        (["--source", video, "--hand-model", str(not_zip), "--no-fetch"], "perception.hand_model"),
        (["--fps", "abc"], "--fps"),
        (["--profile", "husky_vx300", "--preview-port", "-4"], "preview.port"),
    ]
    for n, (args, what) in enumerate(cases):
        log = tmp_path / f"sent{n}.lcmlog"
        lcm = [] if "--config" in args else ["--lcm-url", f"file://{log}?mode=w"]
        transport = [] if "--transport" in args else ["--transport", "lcm"]
        argv = [*DAEMON, *transport, *lcm, "--source", str(husky_trace), *args]
        done = run(argv, tmp_path)
        assert done.returncode == 2, (args, done.stderr)
        line = one_line(done.stderr)
        assert line.startswith("gesture-daemon") and what in line, (args, line)
        assert not log.exists(), f"{args}: something was sent"
        if args[0] in ("--gain", "--config", "--transport"):
            check = run([*DAEMON, *transport, *lcm, *args, "--check-config"], tmp_path)
            assert check.returncode == 2 and what in one_line(check.stderr), (args, check)


def test_a_transport_that_cannot_open_is_one_line_exit_1(tmp_path: Path, husky_trace: Path) -> None:
    """Not a config error: a CAN link that is not up yet may be there on systemd's next try
    (the units restart status 1, not 2)."""
    for name in ("gesture-daemon", "gesture-sim"):
        can = ["--transport", "can", "--can-interface", "socketcan", "--can-channel", "nope0"]
        if name == "gesture-daemon":
            argv = [*DAEMON, *can, "--source", str(husky_trace)]
        else:
            argv = [*SIM, *can, "--robot", "husky_vx300"]
        done = run(argv, tmp_path)
        assert done.returncode == 1, done.stderr
        line = one_line(done.stderr)
        assert line.startswith(f"{name}:") and "nope0" in line, line
        assert "transport" in line, line


def test_gesture_sim_flags_are_one_line_exit_2(tmp_path: Path) -> None:
    cases = [
        (["--watchdog-ms", "1e9"], "--watchdog-ms"),  # turned the watchdog off
        (["--watchdog-ms", "0"], "--watchdog-ms"),
        (["--state-rate", "0"], "--state-rate"),
        (["--transport", "can", "--can-interface", "nope"], "--can-interface"),
        (["--lcm-url", "bogus://x"], "--lcm-url"),
        (["--lcm-url", "udpm://10.1.2.3:7667"], "--lcm-url"),
        (["--duration", "-1"], "--duration"),
        (["--robot", "r2d2"], "--robot"),
    ]
    for args, flag in cases:
        robot = [] if "--robot" in args else ["--robot", "husky_vx300"]
        done = run([*SIM, *robot, *args], tmp_path)
        assert done.returncode == 2, (args, done.stderr)
        line = one_line(done.stderr)
        assert line.startswith("gesture-sim:") and flag in line, (args, line)


def test_sighup_with_a_config_it_cannot_read_keeps_the_old_one(
    start_daemon, husky_trace: Path, tmp_path: Path
) -> None:
    config = tmp_path / "daemon.toml"
    config.write_text("[loop]\ncommand_rate_hz = 20\n")
    daemon = start_daemon("--config", str(config), "--source", str(husky_trace), "--loop-source")
    daemon.notify.wait_for("READY=1", timeout=20)
    bad = [
        b"\xff\xfe[\x00l\x00o\x00o\x00p\x00]\x00",  # UTF-16: killed the daemon before
        b"[loop]\ncommand_rate_hz = 30 # caf\xe9\n",  # Latin-1
        b"[loop\ncommand_rate_hz = 30\n",  # not TOML
        b"a = " + b"[" * 3000 + b"]" * 3000 + b"\n",  # nested too deeply
        b"[loop]\ncommand_rate_hz = -5\n",  # a bad value
        b"[loop]\nframe_timeout_s = 100000\n",  # out of bounds
        b"[policy.overrides.base]\nv_max = 1e6\n",  # beyond the robot
    ]
    for content in bad:
        config.write_bytes(content)
        daemon.proc.send_signal(signal.SIGHUP)
        time.sleep(0.4)
        assert daemon.proc.poll() is None, f"{content[:30]!r} stopped the daemon"
    reloaded_at = time.time()
    time.sleep(1.2)
    code, _, err = daemon.stop()
    assert code == 0, err
    assert "Traceback" not in err
    kept = [line for line in err.splitlines() if "SIGHUP: keeping the old config" in line]
    assert len(kept) == len(bad), err
    times = [t for t, _ in daemon.events(BaseVelocity) if reloaded_at <= t <= reloaded_at + 1.0]
    assert 15 <= len(times) <= 25  # still the old 20 Hz


@pytest.mark.parametrize("signum", [signal.SIGABRT, signal.SIGQUIT], ids=["SIGABRT", "SIGQUIT"])
def test_a_fatal_signal_on_a_hung_loop_still_sends_the_stop(
    start_daemon, husky_trace: Path, signum: int
) -> None:
    """systemd's WatchdogSignal (SIGABRT) is what a hung loop gets; before, the daemon died
    of it with the last command still standing on the wire."""
    daemon = start_daemon(
        "--source", str(husky_trace), "--loop-source", program=stalling_daemon(1.5)
    )  # the trace blocks the main loop 1.5 s after its first record
    daemon.notify.wait_for("READY=1", timeout=20)
    time.sleep(2.0)  # stalled now
    code, took, err = daemon.stop(signum)
    assert code == -signum, err  # it still dies of the signal (systemd sees what happened)
    assert took < 2.0
    assert "Traceback" not in err
    assert any("STOPPING=1" in t for t in daemon.notify.texts("STOPPING=1"))
    events = daemon.events(BaseVelocity)
    base = [b for _, b in events]
    assert all(b.valid and b.v == 0.0 and b.omega == 0.0 for b in base[-3:]), base[-3:]
    assert daemon.messages(Heartbeat)[-1].state == DaemonState.STOPPING
    times = [t for t, _ in events]
    assert max(b - a for a, b in itertools.pairwise(times)) > 0.3, "the loop never hung"


@pytest.mark.skipif(shutil.which("unshare") is None, reason="util-linux unshare is missing")
def test_record_on_a_full_disk_is_one_line_and_leaves_only_whole_lines(
    tmp_path: Path, husky_trace: Path
) -> None:
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    disk = tmp_path / "disk"
    disk.mkdir()
    kept = tmp_path / "kept.jsonl"
    record = " ".join([*DAEMON, "record", "--source", str(husky_trace), "--quiet"])
    script = (
        f"mount -t tmpfs -o size=48k tmpfs {disk} && "
        f"{record} --out {disk}/trace.jsonl; rc=$?; cp {disk}/trace.jsonl {kept}; exit $rc"
    )
    done = subprocess.run(
        ["unshare", "-m", "sh", "-c", script],
        cwd=REPO, env=clean_env(), capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 1, done.stderr
    line = one_line(done.stderr)
    assert line.startswith("gesture-daemon record: --out") and "No space left" in line, line
    text = kept.read_text()
    assert text.endswith("\n") and 0 < len(text) <= 48 * 1024
    lines = text.splitlines()
    records = [json.loads(line) for line in lines]  # every line parses
    assert len(records) > 5 and f"after {len(records)} frames" in line
