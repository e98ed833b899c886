"""`gesture-router`: the Zenoh router for remote teleoperation (see docs/ZENOH.md)."""
