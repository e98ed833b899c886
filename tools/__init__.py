"""Dev tools: what the tests, demo/ and bench/ use and a board never runs.

- `reels`: scripted test videos composited from real hand photos, with per-frame truth;
- `tracegen`: kinematic landmark traces (Observation streams) without camera or model;
- `fuzz`: bad-input generators and the receive-loop fuzz harness;
- `flood`: a third process that floods a live bus with bad and replayed traffic;
- `roundtrip`: publish/receive/echo/ping every message type over a real transport;
- `bus_recorder`: every message on a bus (and the daemon's preview) as JSON lines.

Installed by the project's dev group (tools/pyproject.toml), never by deploy/install.sh;
no runtime module imports it (tests/support/import_rules.py).
"""
