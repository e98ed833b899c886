"""`perception.operator`: an enrolled operator's name, checked when the config is built."""

from __future__ import annotations

import pytest
from gesture_teleop.daemon.config import ConfigError, build_config, env_layer


def test_operator_key_from_file_env_and_flag() -> None:
    assert build_config().perception.operator == ""
    layer = env_layer({"GESTURE_TELEOP_PERCEPTION_OPERATOR": "alice"})
    assert build_config(layer).perception.operator == "alice"
    flags = {"perception": {"operator": ("bob.2", "flag --operator")}}
    assert build_config(layer, flags).perception.operator == "bob.2"


@pytest.mark.parametrize("name", ["../etc/passwd", "a/b", ".hidden", "x" * 65, "white space"])
def test_bad_operator_names_are_config_errors(name: str) -> None:
    with pytest.raises(ConfigError) as err:
        build_config({"perception": {"operator": (name, "flag --operator")}})
    assert err.value.key == "perception.operator" and "flag --operator" in str(err.value)
