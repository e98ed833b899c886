"""The endpoint's watchdog is bounded (issue 12 §5): `--watchdog-ms 1e9` turned it off."""

from __future__ import annotations

import pytest
from gesture_teleop.sim_endpoint.config import MAX_WATCHDOG_MS, EndpointConfig


def test_the_watchdog_is_at_most_1s() -> None:
    assert MAX_WATCHDOG_MS == 1000.0
    assert EndpointConfig(robot="husky_vx300", watchdog_ms=1000.0).watchdog_ms == 1000.0
    for value in (1000.5, 1e9, float("inf"), float("nan"), 0.0, -5.0):
        with pytest.raises(ValueError, match="watchdog_ms"):
            EndpointConfig(robot="husky_vx300", watchdog_ms=value)
