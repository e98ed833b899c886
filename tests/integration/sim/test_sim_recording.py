"""`gesture-sim --record-dataset DIR --task ... --record-mcap FILE` as a separate process,
driven over real LCM by another process that plays the operator (ModeState engagement,
commands): episodes start at engagement and end on the scene's success check or when the
operator lets go; the dataset loads with the LeRobot reader, the MCAP log with `mcap`."""

from __future__ import annotations

import itertools
import json
import subprocess
import time

import pytest

pytestmark = [pytest.mark.netns, pytest.mark.slow]

STOP = {"type": "BaseVelocity"}
ENGAGED = {"type": "ModeState", "profile": "HUSKY_VX300", "mode": "ACTIVE", "subsystems": 13}
IDLE = {"type": "ModeState", "profile": "HUSKY_VX300", "mode": "IDLE"}
TASK = "drive to the block and lift it"


def seg(duration, *messages):
    return {"duration": duration, "messages": list(messages)}


def cartesian(x, y, z):
    return {"type": "ArmTarget", "mode": "CARTESIAN", "ee_position": [x, y, z]}


def test_operator_episodes_over_lcm_become_a_lerobot_dataset_and_an_mcap_log(sim_run, lerobot_env):
    dataset, mcap_path = sim_run.dir / "dataset", sim_run.dir / "session.mcap"
    sim_run.start_sim(
        "husky_vx300",
        *("--record-dataset", str(dataset), "--task", TASK, "--record-mcap", str(mcap_path)),
        # the operator's two scripts are two sender processes: a gap of a few seconds
        *("--episode-end-idle", "6.0"),
    )
    # episode 0: engage, drive 0.82 m, grasp and lift the block: the scene's success check
    drive = {
        "rate_hz": 50,
        "segments": [
            seg(0.5, IDLE, STOP, {"type": "Gripper", "action": "OPEN"}),
            seg(2.05, ENGAGED, {"type": "BaseVelocity", "v": 0.4}),
            seg(0.5, ENGAGED, STOP),
        ],
    }
    states, _ = sim_run.send(drive, name="drive")
    parked = states[-1]["base_x"]
    x = 1.5 - parked
    grasp = {
        "rate_hz": 50,
        "segments": [
            seg(2.0, ENGAGED, STOP, cartesian(x, 0.0, 0.45)),
            seg(1.5, ENGAGED, STOP, cartesian(x, 0.0, 0.335)),
            seg(1.0, ENGAGED, STOP, {"type": "Gripper", "action": "CLOSE"}),
            seg(2.0, ENGAGED, STOP, cartesian(x, 0.0, 0.45)),
            # still engaged after the success: no new episode until the operator lets go
            seg(1.0, ENGAGED, STOP),
            seg(1.0, IDLE, STOP),
        ],
    }
    states, _ = sim_run.send(grasp, name="grasp")
    assert states[-1]["task_success"], states[-1]
    assert sim_run.stop() == 0, sim_run.log()
    log = sim_run.log()
    assert "1 episodes (1 succeeded, 0 discarded)" in log, log

    ds = lerobot_env("local/husky-test", root=dataset, video_backend="pyav")
    assert ds.fps == 30 and ds.num_episodes == 1
    episode = ds.meta.episodes[0]
    assert episode["success"] is True and episode["end_reason"] == "success"
    assert episode["tasks"] == [TASK]
    # frames the worker could not take in time (a loaded machine) are left out and counted:
    # the timestamps show exactly that many gaps (docs/BENCHMARKS.md measures the rate)
    import pyarrow.parquet as pq

    stamps = pq.read_table(dataset / "data/chunk-000/file-000.parquet")["timestamp"].to_pylist()
    gaps = sum(round((b - a) * 30) - 1 for a, b in itertools.pairwise(stamps))
    assert gaps == episode["dropped_frames"] < len(stamps) / 4
    # engaged at ~0.5 s of the drive script, success ~6 s later (the lift)
    assert 4.5 * 30 < ds.num_frames < 12 * 30, ds.num_frames
    first, last = ds[0], ds[len(ds) - 1]
    assert tuple(first["observation.state"].shape) == (11,)
    assert tuple(last["observation.images.scene"].shape) == (3, 120, 160)
    names = ds.meta.features["observation.state"]["names"]
    base_x = names.index("base_x")
    assert float(last["observation.state"][base_x]) == pytest.approx(parked, abs=0.03)
    assert parked > 0.5
    assert float(first["observation.state"][base_x]) < 0.05
    gripper = ds.meta.features["action"]["names"].index("gripper_opening_target")
    assert float(first["action"][gripper]) == 1.0 and float(last["action"][gripper]) == 0.0

    from mcap.reader import make_reader

    with mcap_path.open("rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        counts = summary.statistics.channel_message_counts
        by_topic = {c.topic: counts.get(cid, 0) for cid, c in summary.channels.items()}
        assert schemas["/sim/camera/scene"].name == "foxglove.CompressedImage"
        assert all(s.encoding == "jsonschema" for s in schemas.values())
        for topic in ("/sim/state", "/sim/action", "/sim/camera/scene", "/sim/episode"):
            assert by_topic[topic] > 0, (topic, by_topic)
        assert by_topic["/sim/received/ModeState"] > 100
        assert by_topic["/sim/received/BaseVelocity"] > 100
        events, successes = [], []
        for schema, channel, message in reader.iter_messages(topics=["/sim/episode", "/sim/state"]):
            body = json.loads(message.data)
            if channel.topic == "/sim/episode":
                events.append((body["event"], body["reason"]))
            else:
                assert set(json.loads(schema.data)["properties"]) >= set(body)
                successes.append(body["task_success"])
        assert events == [("start", ""), ("end", "success")]
        assert successes[0] is False and successes[-1] is True


def test_gesture_daemon_replay_sends_a_recorded_episode_over_lcm(sim_run, tmp_path):
    """`gesture-daemon replay` as a separate sender process: a recorded Husky drive (written
    here by an in-process recording) replayed over LCM to a fresh `gesture-sim` drives the
    same distance and ends with the base stopped."""
    import sys

    from gesture_teleop.protocol.recorded import read_episode

    from tests.integration.sim.conftest import LCM_URL, ROOT

    dataset = tmp_path / "drive"
    record_husky_drive(dataset)
    episode = read_episode(dataset, 0)
    names = list(episode.state_names)
    recorded_x = episode.states[-1][names.index("base_x")]
    assert recorded_x > 0.3

    sim_run.start_sim("husky_vx300")
    states_path = tmp_path / "states.jsonl"
    listener = sim_run.netns.popen(
        [sys.executable, "-m", "tests.support.script_sender", "--transport", "lcm",
         "--lcm-url", LCM_URL, "--record-only", str(states_path), "--duration", "30"],
        cwd=ROOT,
    )  # fmt: skip
    proc = sim_run.netns.run(
        [sys.executable, "-m", "gesture_teleop.daemon.cli", "replay", str(dataset),
         "--transport", "lcm", "--lcm-url", LCM_URL],
        cwd=ROOT, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    replay_end = time.time()
    assert proc.returncode == 0, proc.stderr + sim_run.log()
    assert f"{len(episode.actions) + 3} frames" in proc.stdout  # with the stopped lead-in
    from tests.support.script_sender import read_states

    # the robot's states until 1.5 s after the replay ended (the listener writes and
    # flushes whole lines; it was a fixed 12 s recording, ~6 s past the replay's end)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and listener.poll() is None:
        if any(s["recv_wall"] >= replay_end + 1.5 for s in read_states(states_path)[-5:]):
            break
        time.sleep(0.1)
    listener.terminate()
    listener.wait(timeout=30)
    states = read_states(states_path)
    assert states[-1]["recv_wall"] >= replay_end + 1.5, "the robot went silent"
    moved = [s for s in states if s["base_x"] > 0.01]
    assert moved, "the replay did not move the robot\n" + proc.stderr + sim_run.log()
    final = states[-1]
    assert final["base_x"] == pytest.approx(recorded_x, abs=0.05)
    assert abs(final["base_v"]) < 0.02  # the replay ended stopped
    assert sim_run.stop() == 0


def _replay(sim_run, dataset, *extra: str):
    import sys

    from tests.integration.sim.conftest import LCM_URL, ROOT

    return sim_run.netns.run(
        [sys.executable, "-m", "gesture_teleop.daemon.cli", "replay", str(dataset),
         "--transport", "lcm", "--lcm-url", LCM_URL, *extra],
        cwd=ROOT, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip


def _bus(sim_run, seconds: float):
    """A passive recorder of every message on the bus (gesture_teleop.tools.bus_recorder)."""
    import sys

    from tests.integration.sim.conftest import LCM_URL, ROOT

    out = sim_run.dir / "bus.jsonl"
    argv = [sys.executable, "-m", "gesture_teleop.tools.bus_recorder", "--transport", "lcm",
            "--lcm-url", LCM_URL, "--out", str(out), "--duration", str(seconds)]  # fmt: skip
    proc = sim_run.netns.popen(argv, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    assert "listening" in proc.stderr.readline()
    return proc, out


def test_gesture_daemon_replay_without_a_robot_sends_only_a_stop(sim_run, tmp_path):
    """No RobotState heard (no nonce to echo, no lease): nothing of the episode goes out,
    one line says why, exit 1, and the stop and a STOPPING heartbeat were sent."""
    from tests.hil.chain import read_jsonl

    dataset = tmp_path / "drive"
    record_husky_drive(dataset)
    recorder, bus = _bus(sim_run, 60.0)
    proc = _replay(sim_run, dataset, "--wait", "1")
    time.sleep(0.3)
    recorder.terminate()  # it flushes every line, then exits on SIGTERM
    recorder.wait(timeout=30)
    rejects = recorder.stderr.read()
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (
        "gesture-daemon replay: no robot heard within 1 s (nothing sent but a stop)"
    )
    assert "Traceback" not in proc.stderr
    sent = read_jsonl(bus)
    assert {m["type"] for m in sent} == {"BaseVelocity", "Heartbeat"}, rejects + proc.stderr
    assert all(m["v"] == 0.0 and m["omega"] == 0.0 for m in sent if m["type"] == "BaseVelocity")
    assert [m["state"] for m in sent if m["type"] == "Heartbeat"] == ["STOPPING"]


def test_gesture_daemon_replay_does_not_take_another_operators_lease(sim_run, tmp_path):
    """Another session holds the robot (its zeros keep the lease): the replay sends nothing
    but the final stop, exits 1 naming who has control, and the robot never moves."""
    import sys

    from tests.integration.sim.conftest import LCM_URL, ROOT
    from tests.support.script_sender import read_states

    dataset = tmp_path / "drive"
    record_husky_drive(dataset)
    sim_run.start_sim("husky_vx300")
    holder = tmp_path / "holder.json"
    stop = {"type": "BaseVelocity"}
    holder.write_text(json.dumps({"rate_hz": 30, "segments": [
        {"duration": 8.0, "messages": [stop]}]}))  # fmt: skip
    states_path = tmp_path / "holder_states.jsonl"
    other = sim_run.netns.popen(
        [sys.executable, "-m", "tests.support.script_sender", "--transport", "lcm",
         "--lcm-url", LCM_URL, "--wait-state", "20", "--record", str(states_path),
         str(holder)],
        cwd=ROOT,
    )  # fmt: skip
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:  # until the other session holds the lease
        states = read_states(states_path) if states_path.exists() else []
        if states and states[-1]["lease_holder"] != 0:
            break
        time.sleep(0.1)
    else:
        raise AssertionError("the other session never took the lease\n" + sim_run.log())
    proc = _replay(sim_run, dataset, "--wait", "1.5")
    assert other.wait(timeout=30) == 0
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (
        "gesture-daemon replay: the robot's lease was not had within 1.5 s: OTHER_OPERATOR"
    )
    states = read_states(states_path)
    assert max(abs(s["base_x"]) for s in states) < 0.005  # nothing of the episode applied
    assert sim_run.stop() == 0


def record_husky_drive(root):
    """In this process: engage, drive 0.4 m/s for 1.5 s with a turn, let go (0.5 s idle)."""
    from gesture_teleop.protocol.messages import (
        BaseVelocity,
        ModeState,
        ProfileId,
        TeleopMode,
    )
    from gesture_teleop.sim_endpoint.config import EndpointConfig
    from gesture_teleop.sim_endpoint.endpoint import Endpoint
    from gesture_teleop.sim_endpoint.recorder import RecordConfig, Recorder
    from gesture_teleop.sim_endpoint.recorder.episodes import EpisodeRules

    recorder = Recorder(
        RecordConfig(dataset_dir=root, task="drive", episodes=EpisodeRules(idle_end_s=0.5))
    )
    endpoint = Endpoint(EndpointConfig(robot="husky_vx300", realtime=False), recorder=recorder)
    try:
        for k in range(240 * 3):
            t = k / 240
            if k % 8 == 0:
                driving = 0.1 <= t < 1.6
                endpoint.handle(
                    ModeState(
                        profile=ProfileId.HUSKY_VX300,
                        mode=TeleopMode.ACTIVE if driving else TeleopMode.IDLE,
                        subsystems=1 if driving else 0,
                    )
                )
                endpoint.handle(
                    BaseVelocity(v=0.4 if driving else 0.0, omega=0.2 if driving else 0)
                )
            endpoint.tick()
    finally:
        summary = recorder.close()
        endpoint.close()
    assert summary["episodes"] == 1
