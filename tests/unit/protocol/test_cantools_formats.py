"""protocol/can_codec.py packs frames with the bitstruct format that cantools'
`cantools.database.utils.create_encode_decode_formats` compiles (what `Message.encode` runs
inside: one call per frame instead of cantools' generic encode path). This pins that
function on the installed cantools, so an upgrade that moves or changes it fails here with
one clear message, and checks the installed version is inside the range pyproject.toml
declares as tested."""

from __future__ import annotations

import tomllib
from importlib.metadata import version
from pathlib import Path

import cantools
import pytest
from gesture_teleop.protocol.can_codec import DBC_PATH
from packaging.requirements import Requirement

REPO = Path(__file__).resolve().parents[3]
DB = cantools.database.load_file(str(DBC_PATH))
CHANGED = (
    f"cantools {version('cantools')} changed database.utils.create_encode_decode_formats, "
    "which protocol/can_codec.py packs with: adapt the codec, or keep cantools below this "
    "version in pyproject.toml"
)


def test_installed_cantools_is_in_the_tested_range() -> None:
    deps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    (spec,) = [Requirement(d).specifier for d in deps if Requirement(d).name == "cantools"]
    assert any(s.operator == "<" for s in spec), "cantools needs an upper bound"
    assert spec.contains(version("cantools")), (version("cantools"), str(spec))


@pytest.mark.parametrize("message", DB.messages, ids=lambda m: m.name)
def test_compiled_formats_pack_like_the_public_encoder(message) -> None:
    try:
        from cantools.database.utils import create_encode_decode_formats

        little = create_encode_decode_formats(message.signals, message.length).little_endian
        pack, unpack = little.pack, little.unpack
    except (ImportError, AttributeError, KeyError, TypeError) as exc:
        pytest.fail(f"{CHANGED} ({type(exc).__name__}: {exc})")
    # raw values that fill each signal differently (and stay within its bits)
    raw = {s.name: (0x5A5A5A5A5A5A5A5A >> (i % 7)) & ((1 << s.length) - 1) for i, s in
           enumerate(message.signals)}  # fmt: skip
    for s in message.signals:
        if s.is_signed and raw[s.name] >= 1 << (s.length - 1):
            raw[s.name] -= 1 << s.length
    ours = bytes(bytearray(pack(raw)[::-1]))  # what can_codec.py does
    public = message.encode(raw, scaling=False, strict=False)
    assert ours == public, CHANGED
    assert unpack(public[::-1]) == raw, CHANGED
