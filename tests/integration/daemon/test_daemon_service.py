"""The real `gesture-daemon` process: sd_notify, watchdog, signals, config errors, reload."""

from __future__ import annotations

import itertools
import signal
import statistics
import time
from pathlib import Path

from gesture_teleop.protocol.messages import (
    BaseVelocity,
    DaemonState,
    EStop,
    EStopReason,
    Heartbeat,
    LinkStatus,
    ModeState,
    TeleopMode,
)

from tests.integration.daemon.conftest import stalling_daemon

WATCHDOG_USEC = 400_000  # the daemon must ping every 0.2 s


def test_ready_watchdog_status_then_sigterm_stops_within_1s(start_daemon, husky_trace) -> None:
    daemon = start_daemon(
        "--source", str(husky_trace), "--loop-source", "--profile", "husky_vx300",
        watchdog_usec=WATCHDOG_USEC,
    )  # fmt: skip
    notify = daemon.notify
    ready_at = notify.wait_for("READY=1", timeout=20)
    time.sleep(1.6)
    code, took, err = daemon.stop(signal.SIGTERM)
    assert code == 0, err
    assert took < 1.0, f"SIGTERM took {took:.2f} s"  # includes interpreter teardown
    pings = [t for t in notify.times("WATCHDOG=1") if t >= ready_at]
    assert len(pings) >= 6
    gaps = [b - a for a, b in itertools.pairwise(pings)]
    assert 0.17 <= statistics.median(gaps) <= 0.24, gaps
    assert max(gaps) < 0.4, gaps  # never as late as WATCHDOG_USEC
    status = notify.texts("STATUS=")
    assert any("fps=" in s and "latency=" in s and "mode=" in s for s in status), status
    assert notify.texts("STOPPING=1")
    # On the wire: commands at ~30 Hz, each valid; the last ones are a stop.
    base = daemon.events(BaseVelocity)
    assert base and all(m.valid for _, m in base)
    assert all(m.v == 0.0 and m.omega == 0.0 for _, m in base[-3:])
    window = [t for t, _ in base if ready_at - 1e9 <= t]
    rate = (len(window) - 1) / (window[-1] - window[0])
    assert 22 <= rate <= 36, rate
    beats = daemon.messages(Heartbeat)
    assert beats[-1].state == DaemonState.STOPPING
    assert any(b.state == DaemonState.RUNNING and b.camera_ok and b.fps > 20 for b in beats)


def test_sigint_also_stops_cleanly(start_daemon, husky_trace) -> None:
    daemon = start_daemon("--source", str(husky_trace), "--loop-source")
    daemon.notify.wait_for("READY=1", timeout=20)
    code, took, err = daemon.stop(signal.SIGINT)
    assert code == 0 and took < 1.0, err
    assert daemon.messages(BaseVelocity)[-1].v == 0.0


def test_stalled_loop_stops_watchdog_pings(start_daemon, husky_trace) -> None:
    """The pings come from the main loop: a source that blocks it (1 s after its first
    record) stops them, while the daemon's other threads run on."""
    daemon = start_daemon(
        "--source", str(husky_trace), "--loop-source",
        watchdog_usec=WATCHDOG_USEC, program=stalling_daemon(1.0),
    )  # fmt: skip
    ready_at = daemon.notify.wait_for("READY=1", timeout=20)
    time.sleep(2.5)
    pings = daemon.notify.times("WATCHDOG=1")
    assert any(t >= ready_at for t in pings)  # it did ping while running
    last = max(pings)
    assert time.monotonic() - last > 1.0, "watchdog pings continued while the loop stalled"
    daemon.proc.kill()
    daemon.proc.communicate()


def test_bad_config_exits_2_and_sends_nothing(start_daemon, husky_trace, tmp_path) -> None:
    cases = [
        (["--command-rate", "-1"], {}, "loop.command_rate_hz"),
        ([], {"GESTURE_TELEOP_LOOP_HEARTBEAT_RATE_HZ": "often"}, "loop.heartbeat_rate_hz"),
        (["--gain", "base.v_max=-1"], {}, "base.v_max"),
        (["--source", str(tmp_path / "missing.mp4")], {}, "source.spec"),
        (["--key-file", str(tmp_path / "no.key")], {}, "transport.key_file"),
    ]
    for args, env, key in cases:
        daemon = start_daemon("--source", str(husky_trace), *args, env=env, notify=False)
        _, err = daemon.proc.communicate(timeout=30)
        assert daemon.proc.returncode == 2, (args, err)
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and key in lines[0], (args, err)
        assert not daemon.log_path.exists(), f"{args}: something was sent"


def test_sighup_reloads_or_keeps_the_old_config(start_daemon, husky_trace, tmp_path) -> None:
    config = tmp_path / "daemon.toml"
    config.write_text("[loop]\ncommand_rate_hz = 30\n")
    daemon = start_daemon("--config", str(config), "--source", str(husky_trace), "--loop-source")
    daemon.notify.wait_for("READY=1", timeout=20)
    time.sleep(1.0)
    config.write_text("[loop]\ncommand_rate_hz = 10\n")
    daemon.proc.send_signal(signal.SIGHUP)
    time.sleep(0.3)
    reloaded_at = time.time()
    time.sleep(1.2)
    config.write_text("[loop]\ncommand_rate_hz = 'fast'\n")
    daemon.proc.send_signal(signal.SIGHUP)
    time.sleep(0.5)
    assert daemon.proc.poll() is None, "a bad reload must not stop the daemon"
    code, _, err = daemon.stop()
    assert code == 0
    assert "config reloaded" in err
    assert "keeping the old config" in err and "loop.command_rate_hz" in err
    times = [t for t, _ in daemon.events(BaseVelocity)]
    before = [t for t in times if reloaded_at - 1.0 <= t < reloaded_at - 0.3]
    after = [t for t in times if reloaded_at + 0.1 <= t < reloaded_at + 1.1]
    assert 15 <= len(before) / 0.7 <= 36
    assert 7 <= len(after) <= 13  # 10 Hz, kept after the refused reload


def test_missing_camera_keeps_running_degraded(start_daemon) -> None:
    daemon = start_daemon(
        "--source", "/dev/video97",
        env={"GESTURE_TELEOP_SERVICE_READY_TIMEOUT_S": "1.0"},
    )  # fmt: skip
    daemon.notify.wait_for("READY=1", timeout=20)
    time.sleep(1.0)
    assert daemon.proc.poll() is None
    code, took, err = daemon.stop()
    assert code == 0 and took < 1.0
    assert "cannot open camera" in err
    beats = daemon.messages(Heartbeat)
    running = [b for b in beats if b.state != DaemonState.STOPPING]
    assert running and all(b.state == DaemonState.DEGRADED and not b.camera_ok for b in running)
    assert any(b.errors > 0 for b in running)
    base = daemon.events(BaseVelocity)
    assert all(m.v == 0.0 and m.omega == 0.0 and m.valid for _, m in base)
    span = base[-1][0] - base[0][0]
    assert len(base) / span > 25  # stop goes out at the command rate without a camera
    assert any("camera=FAULT" in s for s in daemon.notify.texts("STATUS="))


def test_finite_trace_ends_with_stop_and_exit_0(start_daemon, husky_trace: Path) -> None:
    """No robot on this bus (an LCM log file): nobody publishes a nonce, so the rising
    fist must not turn into motion. The daemon sends holds only, says so in its heartbeat,
    STATUS= and log, and warns that it has no key."""
    daemon = start_daemon("--source", str(husky_trace), "--as-fast-as-possible")
    _, err = daemon.proc.communicate(timeout=30)
    assert daemon.proc.returncode == 0, err
    base = daemon.messages(BaseVelocity)
    assert len(base) == 90 + 3  # one per frame, then the stop repeats
    assert all(b.valid and b.v == 0.0 and b.omega == 0.0 for b in base)  # holds only
    assert base[-1].v == 0.0 and base[-1].valid
    beats = daemon.messages(Heartbeat)
    assert beats and all(b.link == LinkStatus.NO_ROBOT and not b.keyed for b in beats)
    status = daemon.notify.texts("STATUS=")
    assert any("robot=no robot heard (holds only)" in s and "NO KEY" in s for s in status)
    assert "no robot heard (no nonce): sending holds only" in err
    assert "NO KEY: commands are not authenticated" in err


def test_sigusr1_latches_estop_until_sigusr2(start_daemon, husky_trace) -> None:
    daemon = start_daemon("--source", str(husky_trace), "--loop-source")
    daemon.notify.wait_for("READY=1", timeout=20)
    daemon.proc.send_signal(signal.SIGUSR1)
    time.sleep(0.6)
    daemon.proc.send_signal(signal.SIGUSR2)
    time.sleep(0.4)
    code, _, err = daemon.stop()
    assert code == 0, err
    stops = daemon.messages(EStop)
    assert stops[0].engaged and stops[0].reason == EStopReason.SIGNAL
    # repeated with every command set while engaged (0.6 s at 30 Hz), not sent once
    engaged = [s for s in stops if s.engaged]
    assert len(engaged) >= 10 and all(s.reason == EStopReason.SIGNAL for s in engaged)
    assert any(not s.engaged for s in stops)
    assert not stops[-1].engaged  # nothing engaged after the reset
    modes = [m.mode for m in daemon.messages(ModeState)]
    assert TeleopMode.ESTOP in modes
    assert "e-stop engaged by signal" in err and "e-stop reset by signal" in err
