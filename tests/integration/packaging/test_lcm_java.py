"""`gesture-daemon protocol java-jar`: the Java LCM types, generated from the installed .lcm
files, compile into a jar that lcm-spy's type lookup finds by fingerprint; each Java class
decodes the bytes the Python bindings encode and encodes them back identically.

The check runs lcm-spy's own code: `lcm.spy.LCMTypeDatabase` (which scans `$CLASSPATH`
like lcm-spy) and the decode call of `lcm.spy.Spy` (`getConstructor(DataInput.class)`)."""

from __future__ import annotations

import importlib
import os
import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from gesture_teleop.protocol import lcmtypes
from gesture_teleop.protocol.lcmjava import lcm_jar

DAEMON = [sys.executable, "-m", "gesture_teleop.daemon.cli"]
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        shutil.which("javac") is None or shutil.which("java") is None, reason="no JDK"
    ),
]

SPY_CHECK = r"""
import java.io.*;
import lcm.lcm.LCMEncodable;
import lcm.spy.LCMTypeDatabase;

public class SpyCheck {
    public static void main(String[] args) throws Exception {
        LCMTypeDatabase db = new LCMTypeDatabase();  // what lcm-spy builds at start
        BufferedReader in = new BufferedReader(new InputStreamReader(System.in));
        for (String line; (line = in.readLine()) != null; ) {
            byte[] data = new byte[line.length() / 2];
            for (int i = 0; i < data.length; i++)
                data[i] = (byte) Integer.parseInt(line.substring(2 * i, 2 * i + 2), 16);
            long fingerprint = new DataInputStream(new ByteArrayInputStream(data)).readLong();
            Class<?> cls = db.getClassByFingerprint(fingerprint);
            if (cls == null) { System.out.println("MISSING " + line.substring(0, 16)); continue; }
            Object o = cls.getConstructor(DataInput.class)
                .newInstance(new DataInputStream(new ByteArrayInputStream(data)));
            ByteArrayOutputStream out = new ByteArrayOutputStream();
            ((LCMEncodable) o).encode(new DataOutputStream(out));
            StringBuilder hex = new StringBuilder();
            for (byte b : out.toByteArray()) hex.append(String.format("%02x", b));
            System.out.println(cls.getName() + " " + hex);
        }
    }
}
"""

PRIMITIVES = {
    **{"int8_t": 7, "int16_t": -300, "int32_t": 70000, "int64_t": -(2**40) - 3},
    **{"float": 1.5, "double": -2.25, "boolean": True, "byte": 0xA5, "string": "gt"},
}


def filled(cls: type):
    """An instance with every field set to a non-default value (nested types too)."""
    msg = cls()
    for name, typename, dims in zip(
        cls.__slots__, cls.__typenames__, cls.__dimensions__, strict=True
    ):
        if typename in PRIMITIVES:
            value = PRIMITIVES[typename]
        else:
            module, _, type_name = typename.rpartition(".")
            value = filled(getattr(importlib.import_module(f"{module}.{type_name}"), type_name))
        if dims:  # fixed sizes, or the name of the length field set above
            size = 1
            for d in dims:
                size *= d if isinstance(d, int) else getattr(msg, d)
            assert len(dims) == 1, f"{cls.__name__}.{name}: multi-dimensional arrays"
            value = [value] * size
        setattr(msg, name, value)
    return msg


def python_types() -> dict[str, type]:
    out = {}
    for info in pkgutil.iter_modules(lcmtypes.__path__):
        module = importlib.import_module(f"{lcmtypes.__name__}.{info.name}")
        out[f"{lcmtypes.__name__}.{info.name}"] = getattr(module, info.name)
    return out


@pytest.fixture(scope="module")
def types_jar(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("jar") / "gesture-teleop-lcmtypes.jar"
    result = subprocess.run(
        [*DAEMON, "protocol", "java-jar", str(out)], capture_output=True, text=True, timeout=180
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == str(out) and out.is_file()
    return out


def test_lcm_spy_finds_and_decodes_every_type(types_jar: Path, tmp_path: Path) -> None:
    types = python_types()
    assert len(types) >= 10
    (tmp_path / "SpyCheck.java").write_text(SPY_CHECK)
    lcm = str(lcm_jar())
    subprocess.run(["javac", "-cp", lcm, "-d", str(tmp_path), str(tmp_path / "SpyCheck.java")],
                   check=True, timeout=120)  # fmt: skip
    encoded = {name: filled(cls).encode() for name, cls in types.items()}
    # as the lcm-spy script runs it: lcm.jar and its chart jars, then the user's $CLASSPATH
    spy_jars = [lcm, *(str(p) for p in sorted(Path(lcm).parent.glob("*.jar"))
                       if p.name not in ("lcm.jar", "lcm-sources.jar"))]  # fmt: skip
    env = {**os.environ, "CLASSPATH": str(types_jar)}
    classpath = ":".join([*spy_jars, str(tmp_path), str(types_jar)])
    result = subprocess.run(
        ["java", "-Djava.awt.headless=true", "-cp", classpath, "SpyCheck"],
        input="".join(data.hex() + "\n" for data in encoded.values()),
        capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    lines = [x for x in result.stdout.splitlines() if x.startswith(("gesture_teleop.", "MISSING"))]
    assert f"Found {len(types)} LCM types" in result.stdout, result.stdout
    decoded = dict(line.split(" ", 1) for line in lines)
    assert decoded == {name: data.hex() for name, data in encoded.items()}


def test_without_a_jdk_the_command_says_so(tmp_path: Path) -> None:
    env = {**os.environ, "PATH": str(Path(sys.executable).parent)}
    env.pop("JAVA_HOME", None)
    result = subprocess.run(
        [*DAEMON, "protocol", "java-jar", str(tmp_path / "x.jar")],
        capture_output=True, text=True, env=env, timeout=60,
    )  # fmt: skip
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [
        "gesture-daemon protocol java-jar: javac not found: a JDK is needed "
        "(Debian: apt-get install default-jdk-headless)"
    ]
    assert not (tmp_path / "x.jar").exists()
