"""The one registry style (common/registry.py) and the four tables built on it: transports,
the endpoint's robots and scenes, and the daemon's profiles."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from gesture_teleop.common.registry import Registry, UnknownName
from gesture_teleop.daemon.policy import load_profile_config
from gesture_teleop.daemon.policy.profiles import PROFILES
from gesture_teleop.protocol.transports import TRANSPORTS, Transport, open_transport
from gesture_teleop.sim_endpoint.robots import ROBOTS, robot_config
from gesture_teleop.sim_endpoint.scenes import SCENES, Scene, make_scene

TABLES = {"transport": TRANSPORTS, "robot": ROBOTS, "scene": SCENES, "profile": PROFILES}


@pytest.mark.parametrize("kind", TABLES)
def test_an_unknown_name_is_one_line_naming_it_and_every_known_one(kind: str) -> None:
    table = TABLES[kind]
    with pytest.raises(UnknownName) as caught:
        table.load("no_such_thing")
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(f"unknown {kind} 'no_such_thing'; known: ")
    assert message.endswith(", ".join(sorted(table)))
    assert isinstance(caught.value, ValueError)  # what the callers caught before


def test_every_registered_name_loads_a_class_of_its_kind() -> None:
    for name in TRANSPORTS:
        assert issubclass(TRANSPORTS.load(name), Transport)
    for name in SCENES:
        assert issubclass(SCENES.load(name), Scene)
    for name in ROBOTS:
        assert callable(ROBOTS.load(name)().build)
    for name in PROFILES:
        assert callable(PROFILES.load(name)().build)
    assert TRANSPORTS.load("lcm") is TRANSPORTS.load("lcm")  # imported once


def test_the_users_of_the_tables_report_unknown_names_the_same_way() -> None:
    with pytest.raises(UnknownName, match="unknown transport 'x'; known: can, inproc"):
        open_transport("x")
    with pytest.raises(UnknownName, match="unknown robot 'x'; known: husky_vx300"):
        robot_config("x")
    with pytest.raises(UnknownName, match="unknown scene 'x'; known: cubes, floor"):
        make_scene("x")
    assert type(load_profile_config("stretch")) is PROFILES.load("stretch")


def test_a_backend_is_imported_only_when_it_is_loaded() -> None:
    code = (
        "import sys\n"
        "from gesture_teleop.protocol.transports import TRANSPORTS\n"
        "from gesture_teleop.sim_endpoint.scenes import SCENES\n"
        "assert sorted(TRANSPORTS) and 'cubes' in SCENES\n"
        "lazy = ['gesture_teleop.protocol.transports.zenoh_transport',\n"
        "        'gesture_teleop.protocol.transports.can_transport',\n"
        "        'gesture_teleop.sim_endpoint.scenes.cubes', 'zenoh', 'can']\n"
        "print(' '.join(m for m in lazy if m in sys.modules) or 'none')\n"
        "TRANSPORTS.load('can')\n"
        "print('can' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    ).stdout.split()
    assert out == ["none", "True"]


def test_an_entry_must_be_module_colon_class_and_a_class_of_the_base() -> None:
    with pytest.raises(ValueError, match=re.escape("'json.dumps' is not 'module:Class'")):
        Registry("codec", {"json": "json.dumps"})
    table: Registry[Transport] = Registry(
        "transport", {"decoder": "json:JSONDecoder", "dumps": "json:dumps"}, base=Transport
    )
    with pytest.raises(TypeError, match="'decoder': json:JSONDecoder is not a Transport"):
        table.load("decoder")
    with pytest.raises(TypeError, match="'dumps': json:dumps is not a Transport"):
        table.load("dumps")
    assert dict(table) == {"decoder": "json:JSONDecoder", "dumps": "json:dumps"}
