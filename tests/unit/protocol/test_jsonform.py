"""The JSON form (jsonform.py) and its schemas (jsonschema.py) carry every field, nested
counters included."""

from __future__ import annotations

import dataclasses
import json

import pytest
from gesture_teleop.protocol.jsonform import message_from_dict, message_to_dict
from gesture_teleop.protocol.jsonschema import message_schema

from tests.unit.protocol.samples import golden_messages


@pytest.mark.parametrize("name", sorted(golden_messages()))
def test_every_golden_message_survives_its_json_form(name: str) -> None:
    msg = golden_messages()[name]
    form = json.loads(json.dumps(message_to_dict(msg)))
    assert message_from_dict(form) == msg
    schema = message_schema(type(msg))
    assert set(schema["properties"]) == {"type"} | {f.name for f in dataclasses.fields(msg)}


def test_the_heartbeat_schema_describes_the_robot_fields() -> None:
    props = message_schema(type(golden_messages()["heartbeat"]))["properties"]
    assert props["robot_watchdog"]["enum"] == ["OK", "TRIPPED", "NEVER_COMMANDED"]
    assert props["robot_estop"] == {"type": "boolean"} == props["holds_lease"]
    assert props["lease_holder"] == {"type": "integer"}
    assert props["robot_age_s"] == {"type": "number"}
    assert set(props["robot_rejected"]["properties"]) >= {"bad_mac", "not_holder"}
