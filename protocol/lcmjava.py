"""Java LCM types for lcm-spy: `lcm-gen --java` from the installed .lcm files, compiled
against the lcm wheel's lcm.jar (javac) and packed into one jar (jar).

lcm-spy finds message types by fingerprint on its classpath (`$CLASSPATH`), so with
``CLASSPATH=gesture-teleop-lcmtypes.jar lcm-spy`` it decodes every channel. The jar is built
from the .lcm sources of the installed package (never committed), by deploy/install.sh when a
JDK is present or by `gesture-daemon protocol java-jar OUT`.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from gesture_teleop.protocol.lcmgen import LCM_DIR, lcm_gen_executable

JAR_NAME = "gesture-teleop-lcmtypes.jar"


class JavaBuildError(RuntimeError):
    """The jar cannot be built here; the message names what is missing."""


def lcm_jar() -> Path:
    """lcm.jar (the Java LCM library and lcm-spy) as the lcm wheel installs it:
    ``<site-packages>/share/java/lcm.jar``; ``$LCM_JAR`` overrides."""
    if os.environ.get("LCM_JAR"):
        candidates = [Path(os.environ["LCM_JAR"])]
    else:
        import lcm

        site = Path(lcm.__file__).resolve().parent.parent
        candidates = [site / "share/java/lcm.jar", Path("/usr/share/java/lcm.jar")]
    for path in candidates:
        if path.is_file():
            return path
    raise JavaBuildError(f"lcm.jar not found (looked at {', '.join(map(str, candidates))})")


def java_tool(name: str) -> str:
    """javac / jar / java from $JAVA_HOME/bin, else PATH."""
    home = os.environ.get("JAVA_HOME")
    if home and (Path(home) / "bin" / name).is_file():
        return str(Path(home) / "bin" / name)
    found = shutil.which(name)
    if found is None:
        raise JavaBuildError(
            f"{name} not found: a JDK is needed (Debian: apt-get install default-jdk-headless)"
        )
    return found


def _run(argv: list[str]) -> None:
    result = subprocess.run(argv, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        tail = (result.stderr or result.stdout).strip().splitlines()[-5:]
        raise JavaBuildError(f"{Path(argv[0]).name} failed: " + " | ".join(tail))


def build_jar(out: Path, lcm_dir: Path = LCM_DIR) -> Path:
    """Generate, compile and pack the Java types of every .lcm file in ``lcm_dir`` into
    ``out`` (replaced atomically). Raises JavaBuildError naming what is missing."""
    sources = sorted(lcm_dir.glob("*.lcm"))
    if not sources:
        raise JavaBuildError(f"no .lcm files in {lcm_dir}")
    classpath = lcm_jar()
    javac, jar = java_tool("javac"), java_tool("jar")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="lcm-java-") as tmp:
        src, classes = Path(tmp, "src"), Path(tmp, "classes")
        _run([lcm_gen_executable(), "--java", "--jpath", str(src), *map(str, sources)])
        java_files = sorted(str(p) for p in src.rglob("*.java"))
        _run([javac, "-nowarn", "-encoding", "UTF-8", "-cp", str(classpath),
              "-d", str(classes), *java_files])  # fmt: skip
        staged = out.with_name(f".{out.name}.tmp")
        try:
            _run([jar, "cf", str(staged), "-C", str(classes), "."])
            os.replace(staged, out)
        finally:
            staged.unlink(missing_ok=True)
    return out
