"""The daemon's own dependency set (no extras): wheels only on the boards' platforms, as small
as mediapipe allows, and what it leaves out is really not needed.

- the locked set (what deploy/install.sh installs) has a wheel for every package on
  linux x86_64 and aarch64 (glibc 2.28), CPython 3.11 and 3.12: checked offline in uv.lock;
- `uv pip compile --only-binary :all:` resolves pyproject.toml on those four targets to
  exactly that locked set (needs the package index; skipped only if it cannot be reached);
- mediapipe's `sounddevice` is overridden out because the Tasks API runs without it, while
  `matplotlib` stays because `import mediapipe` imports `matplotlib.pyplot` (both checked, so
  a mediapipe release that changes either makes this fail);
- the daemon runs real MediaPipe on a real image with PyBullet, sounddevice, the endpoint and
  training unimportable.
"""

from __future__ import annotations

import concurrent.futures
import json
import os
import shutil
import subprocess
import sys
import tomllib
import urllib.request
from pathlib import Path

import pytest
from gesture_teleop.daemon.perception.models import cached_models_ok
from packaging.requirements import Requirement
from packaging.tags import Tag, compatible_tags, cpython_tags
from packaging.utils import canonicalize_name, parse_wheel_filename

from tests.support import import_rules

REPO = Path(__file__).resolve().parents[3]
PYTHONS = ((3, 11), (3, 12))
ARCHES = ("x86_64", "aarch64")
GLIBC_MINOR = 28  # manylinux_2_28: Debian 11+, Ubuntu 20.04+, Raspberry Pi OS bookworm
LEFT_OUT = {  # never in the daemon's set: name -> why
    "opencv-contrib-python": "a GUI OpenCV (libGL) beside the headless one (override)",
    "sounddevice": "only mediapipe's audio tasks import it, guarded (override)",
    "cffi": "sounddevice's dependency",
    "pycparser": "sounddevice's dependency",
    "msgpack": "only python-can's udp_multicast bus needs it: the `can-multicast` extra",
    "pybullet": "the `sim` extra (gesture-sim only; no aarch64 or cp312 wheel)",
    "systemd-python": "the `systemd` extra (sdist only; the daemon has a fallback)",
}
EXPECTED = {"mediapipe", "opencv-python-headless", "lcm", "python-can", "cantools", "numpy",
            "tqdm", "matplotlib"}  # fmt: skip
IMAGE = "images/sign_language_digits/digit_5/IMG_1133.JPG"  # one open palm


def uv() -> str:
    found = shutil.which("uv")
    if found is None:
        pytest.skip("uv is not installed (make venv installs it)")
    return found


def target_env(python: tuple[int, int], arch: str) -> dict[str, str]:
    version = "{}.{}".format(*python)
    return {
        "python_version": version, "python_full_version": version + ".0",
        "implementation_name": "cpython", "platform_python_implementation": "CPython",
        "sys_platform": "linux", "platform_system": "Linux", "os_name": "posix",
        "platform_machine": arch, "platform_release": "", "platform_version": "",
        "implementation_version": version + ".0", "extra": "",
    }  # fmt: skip


def target_tags(python: tuple[int, int], arch: str) -> set[Tag]:
    platforms = [f"manylinux_2_{m}_{arch}" for m in range(GLIBC_MINOR, 4, -1)]
    platforms += [f"manylinux2014_{arch}"]
    if arch == "x86_64":
        platforms += ["manylinux2010_x86_64", "manylinux1_x86_64"]
    return set(cpython_tags(python, platforms=platforms)) | set(
        compatible_tags(python, "cp{}{}".format(*python), platforms)
    )


def locked_set(python: tuple[int, int], arch: str) -> dict[str, str]:
    """The locked daemon set (no extras, no dev) for one target: name -> version."""
    out = subprocess.run(
        [uv(), "export", "--frozen", "--no-dev", "--no-hashes", "--no-emit-project",
         "--no-header", "--no-annotate", "--project", str(REPO)],
        capture_output=True, text=True, check=True, cwd=REPO,
    ).stdout  # fmt: skip
    pins: dict[str, str] = {}
    for line in out.splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        req = Requirement(line)
        if req.marker is None or req.marker.evaluate(target_env(python, arch)):
            (version,) = [s.version for s in req.specifier]
            pins[canonicalize_name(req.name)] = version
    return pins


@pytest.mark.parametrize("arch", ARCHES)
@pytest.mark.parametrize("python", PYTHONS, ids=lambda v: "cp{}{}".format(*v))
def test_locked_daemon_set_has_a_wheel_for_every_package(
    python: tuple[int, int], arch: str
) -> None:
    pins = locked_set(python, arch)
    assert set(pins) >= EXPECTED, sorted(pins)
    assert not set(LEFT_OUT) & set(pins), {n: LEFT_OUT[n] for n in set(LEFT_OUT) & set(pins)}
    lock = tomllib.loads((REPO / "uv.lock").read_text())
    wheels = {
        (canonicalize_name(p["name"]), p["version"]): [w["url"].rsplit("/", 1)[1] for w in
                                                        p.get("wheels", [])]
        for p in lock["package"]
    }  # fmt: skip
    tags = target_tags(python, arch)
    missing = [
        f"{name}=={version}"
        for name, version in sorted(pins.items())
        if not any(set(parse_wheel_filename(w)[3]) & tags for w in wheels[(name, version)])
    ]
    assert missing == [], f"no wheel for cp{python[0]}{python[1]} linux {arch}: {missing}"


def index_reachable(url: str = "https://pypi.org/simple/tqdm/") -> str | None:
    """None if the package index answers, else why not."""
    url = os.environ.get("UV_DEFAULT_INDEX") or os.environ.get("UV_INDEX_URL") or url
    try:
        with urllib.request.urlopen(url, timeout=10) as response:
            response.read(1)
    except OSError as exc:
        return f"{url}: {exc}"
    return None


@pytest.mark.slow
def test_pyproject_resolves_wheels_only_to_the_locked_set(tmp_path: Path) -> None:
    why = index_reachable()
    if why:
        pytest.skip(f"package index unreachable ({why})")
    targets = [(p, a) for p in PYTHONS for a in ARCHES]
    constraints = tmp_path / "locked.txt"
    subprocess.run(
        [uv(), "export", "--frozen", "--no-dev", "--no-hashes", "--no-emit-project", "-q",
         "--project", str(REPO), "-o", str(constraints)], check=True, cwd=REPO,
    )  # fmt: skip

    def compile_for(target: tuple[tuple[int, int], str]) -> subprocess.CompletedProcess:
        # the target is --python-platform/--python-version; the interpreter (only used to
        # build sdists, which --only-binary forbids) is ours: else uv looks for a 3.12 and
        # spends ~10 s failing to download one where only the package index is reachable
        python, arch = target
        return subprocess.run(
            [uv(), "pip", "compile", "pyproject.toml", "--only-binary", ":all:",
             "--python-platform", f"{arch}-manylinux_2_{GLIBC_MINOR}",
             "--python-version", "{}.{}".format(*python), "-c", str(constraints),
             "--python", sys.executable, "--no-python-downloads",
             "--no-header", "--no-annotate", "-q"],
            capture_output=True, text=True, cwd=REPO, timeout=240,
        )  # fmt: skip

    with concurrent.futures.ThreadPoolExecutor(len(targets)) as pool:
        results = dict(zip(targets, pool.map(compile_for, targets), strict=True))
    for (python, arch), result in results.items():
        assert result.returncode == 0, f"cp{python} {arch}:\n{result.stderr[-3000:]}"
        resolved = {}
        for line in result.stdout.splitlines():
            if line.strip() and not line.startswith("#"):
                req = Requirement(line)
                resolved[canonicalize_name(req.name)] = next(iter(req.specifier)).version
        assert resolved == locked_set(python, arch), f"cp{python} {arch}"


def _import_with(blocked: tuple[str, ...], code: str) -> subprocess.CompletedProcess:
    block = "".join(f"sys.modules[{name!r}] = None\n" for name in blocked)
    return subprocess.run(
        [sys.executable, "-c", f"import sys\n{block}{code}"], capture_output=True, text=True
    )


def test_mediapipe_needs_matplotlib_but_not_sounddevice() -> None:
    without_sound = _import_with(
        ("sounddevice",), "from mediapipe.tasks.python import vision; print('ok')"
    )
    assert without_sound.returncode == 0 and without_sound.stdout.strip() == "ok"
    without_plots = _import_with(("matplotlib",), "import mediapipe")
    assert without_plots.returncode != 0, (
        "mediapipe imports without matplotlib now: add matplotlib to the overrides in "
        "pyproject.toml ([tool.uv] override-dependencies) and drop it from EXPECTED here"
    )
    assert "matplotlib" in without_plots.stderr


@pytest.mark.skipif(not cached_models_ok(), reason="run `gesture-daemon models fetch` first")
def test_daemon_runs_mediapipe_without_what_it_leaves_out(shared_data: Path) -> None:
    blocked = (
        *("pybullet", "pybullet_data", "sounddevice", "cffi", "msgpack"),
        *("gesture_teleop.sim_endpoint", import_rules.TRAINING, import_rules.TOOLS),
    )
    argv = ["classify", "--json", "--no-fetch", str(shared_data / IMAGE)]
    result, loaded = import_rules.run_blocked(
        sys.executable, blocked, "gesture_teleop.daemon.cli:main", argv
    )
    assert result.returncode == 0, result.stderr[-3000:]
    (hand,) = json.loads(result.stdout.splitlines()[0])["hands"]
    assert len(hand["landmarks"]) == 21 and hand["gesture"] == "OpenPalm"
    # matplotlib stays installed (mediapipe's drawing helpers import it), but the daemon's
    # lazy import of those helpers (perception/mediapipe_import.py) never runs them
    assert "mediapipe" in loaded and "matplotlib.pyplot" not in loaded
