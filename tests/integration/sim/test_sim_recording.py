"""`gesture-sim --record-dataset DIR --task ... --record-mcap FILE` as a separate process,
driven over real LCM by another process that plays the operator (ModeState engagement,
commands): episodes start at engagement and end on the scene's success check or when the
operator lets go; the dataset loads with the LeRobot reader, the MCAP log with `mcap`."""

from __future__ import annotations

import itertools
import json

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
