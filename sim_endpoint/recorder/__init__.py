"""Recording on the robot side: a LeRobot v3 dataset and an MCAP session log.

`gesture-sim --record-dataset DIR --task TEXT` and/or `--record-mcap FILE` build a
`Recorder` (sampler.py) that the endpoint calls from its tick (a narrow hook); the work
(rendering, video encoding, parquet and MCAP writing) runs in a worker process
(worker.py). Modules: config (settings), layout (state/action/cameras per robot),
episodes (start/end rules), mirror (the worker's copy of the world, for pictures),
lerobot + video + stats (the dataset), mcap_sink (the session log), replay (open loop).
See docs/RECORDING.md.
"""

from gesture_teleop.sim_endpoint.recorder.config import RecordConfig
from gesture_teleop.sim_endpoint.recorder.sampler import Recorder

__all__ = ["RecordConfig", "Recorder"]
