"""deploy/: the systemd units pass `systemd-analyze verify` and score well in
`systemd-analyze security`; install.sh installs exactly the locked set into a temporary root,
idempotently, and the installed daemon runs; the unit never fetches models."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from gesture_teleop.daemon.perception.models import cached_models_ok, default_models_dir
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from tests.support import import_rules

REPO = Path(__file__).resolve().parents[3]
DEPLOY = REPO / "deploy"
UNITS = ("gesture-daemon.service", "gesture-sim.service")
SYSTEM_UNITS = Path("/usr/lib/systemd/system")
MAX_EXPOSURE = 2.5  # docs/SECURITY.md records the measured score

pytestmark = pytest.mark.skipif(
    shutil.which("systemd-analyze") is None, reason="Debian package systemd is not installed"
)


def add_systemd_tree(root: Path) -> None:
    """verify --root needs the system's own units (targets) and ExecReload's /bin/kill."""
    (root / "usr/lib/systemd").mkdir(parents=True, exist_ok=True)
    shutil.copytree(
        SYSTEM_UNITS, root / "usr/lib/systemd/system", symlinks=True, dirs_exist_ok=True
    )
    (root / "usr/bin").mkdir(parents=True, exist_ok=True)
    shutil.copy2(shutil.which("kill") or "/usr/bin/kill", root / "usr/bin/kill")
    if not (root / "bin").exists():
        (root / "bin").symlink_to("usr/bin")


def verify(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["systemd-analyze", "verify", f"--root={root}", *UNITS], capture_output=True, text=True
    )


def exposure(root: Path, unit: str) -> float:
    out = subprocess.run(
        ["systemd-analyze", "security", "--offline=true", f"--root={root}", unit],
        capture_output=True,
        text=True,
    ).stdout
    match = re.search(rf"Overall exposure level for {re.escape(unit)}: ([\d.]+)", out)
    assert match, out[-2000:]
    return float(match.group(1))


def test_units_verify_and_are_hardened(tmp_path: Path) -> None:
    root = tmp_path / "root"
    add_systemd_tree(root)
    (root / "etc/systemd/system").mkdir(parents=True)
    bindir = root / "opt/gesture-teleop/venv/bin"
    bindir.mkdir(parents=True)
    for unit in UNITS:
        shutil.copy2(DEPLOY / unit, root / "etc/systemd/system" / unit)
    result = verify(root)  # ExecStart binaries missing: verify must complain
    assert result.returncode != 0 and "is not executable" in result.stderr
    for name in ("gesture-daemon", "gesture-sim"):
        shutil.copy2(Path(sys.executable).parent / name, bindir / name)
    result = verify(root)
    assert result.returncode == 0 and result.stderr == "", result.stderr
    text = (DEPLOY / "gesture-daemon.service").read_text()
    for directive in (
        "Type=notify", "WatchdogSec=", "Restart=on-failure", "DynamicUser=yes",
        "SupplementaryGroups=video", "DeviceAllow=char-video4linux rw", "ProtectSystem=strict",
        "NoNewPrivileges=yes", "PrivateTmp=yes", "MemoryDenyWriteExecute=yes",
        "RestrictAddressFamilies=AF_INET AF_INET6 AF_NETLINK AF_CAN AF_UNIX",
    ):  # fmt: skip
        assert directive in text, directive
    for unit in UNITS:  # a bad config exits 2 (docs/SERVICE.md): no restart loop
        lines = (DEPLOY / unit).read_text().splitlines()
        assert "RestartPreventExitStatus=2" in lines, unit
    credential = "LoadCredential=gesture-teleop.key:/etc/gesture-teleop/gesture-teleop.key"
    for unit in UNITS:  # both sides read the command key as a systemd credential
        assert credential in (DEPLOY / unit).read_text(), unit
    score = exposure(root, "gesture-daemon.service")
    assert score <= MAX_EXPOSURE
    recorded = re.search(r"exposure level: \*\*([\d.]+)", (REPO / "docs/SECURITY.md").read_text())
    assert recorded and float(recorded.group(1)) == score, "update docs/SECURITY.md"
    assert exposure(root, "gesture-sim.service") <= MAX_EXPOSURE


def test_install_dry_run_changes_nothing(tmp_path: Path) -> None:
    root = tmp_path / "root"
    out = subprocess.run(
        [DEPLOY / "install.sh", "--dry-run", "--root", str(root), "--prefix", "/opt/gt"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert not root.exists()
    for step in (
        "venv", "models fetch", "daemon.toml", "keygen", "gesture-daemon.service", "enable",
    ):  # fmt: skip
        assert step in out.stdout, step


def locked_names_and_versions(*extras: str) -> dict[str, str]:
    """What uv.lock says this machine gets (no dev group): name -> version."""
    out = subprocess.run(
        ["uv", "export", "--frozen", "--no-dev", "--no-hashes", "--no-emit-project",
         "--no-header", "--no-annotate", *(f"--extra={e}" for e in extras),
         "--project", str(REPO)],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    pins = {}
    for line in out.splitlines():
        if line.strip() and not line.startswith("#"):
            req = Requirement(line)
            if req.marker is None or req.marker.evaluate():
                pins[canonicalize_name(req.name)] = next(iter(req.specifier)).version
    return pins


def installed_names_and_versions(python: Path) -> dict[str, str]:
    code = (
        "import importlib.metadata as m, json;"
        "print(json.dumps({d.metadata['Name']: d.version for d in m.distributions()}))"
    )
    out = subprocess.run([python, "-c", code], capture_output=True, text=True, check=True, cwd="/")
    return {canonicalize_name(k): v for k, v in json.loads(out.stdout).items()}


@pytest.mark.slow
@pytest.mark.skipif(not cached_models_ok(), reason="run `gesture-daemon models fetch` first")
def test_install_into_a_temporary_root_is_idempotent(tmp_path: Path, shared_data: Path) -> None:
    """The real install: a venv with exactly the locked set (uv, from its cache where it can)
    and a wheel of this checkout, the cached models (copied and verified), the lcm-spy jar,
    config, units (prefix substituted) and the enable symlink; then a second run over it.
    Run from an unrelated folder, as `sudo /path/to/install.sh` would be (the old install
    only honoured the lock's overrides when started inside the checkout)."""
    root, prefix = tmp_path / "root", "/opt/gt-test"
    uv = shutil.which("uv")
    if uv is None:
        pytest.skip("uv is not installed")
    subprocess.run([uv, "build", "-q", "--wheel", "-o", tmp_path / "dist", REPO], check=True)
    wheel = next((tmp_path / "dist").glob("gesture_teleop-*.whl"))
    argv = [DEPLOY / "install.sh", "--root", str(root), "--prefix", prefix, "--wheel", str(wheel),
            "--models-from", str(default_models_dir())]  # fmt: skip
    env = {**os.environ, "PYTHON": sys.executable}
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    first = subprocess.run(argv, capture_output=True, text=True, timeout=600, env=env, cwd=cwd)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    dest = root / prefix.lstrip("/")
    daemon, python = dest / "venv/bin/gesture-daemon", dest / "venv/bin/python"
    help_text = subprocess.run([daemon, "--help"], capture_output=True, text=True, timeout=60)
    assert help_text.returncode == 0 and "gesture-daemon" in help_text.stdout
    version = subprocess.run([daemon, "--version"], capture_output=True, text=True, timeout=60)
    assert version.stdout.split()[:2] == ["gesture-daemon", wheel.name.split("-")[1]]

    # exactly the locked set: no GUI OpenCV, no sounddevice, no PyBullet (no --with-sim)
    expected = locked_names_and_versions("systemd") | {"gesture-teleop": version.stdout.split()[1]}
    assert installed_names_and_versions(python) == expected
    for absent in ("opencv-contrib-python", "sounddevice", "pybullet", "msgpack", "pip"):
        assert absent not in expected, absent
    # the installed code keeps the import rules
    packages, _, broken = import_rules.check_installed(str(python))
    assert set(import_rules.RUNTIME) <= set(packages) and broken == [], broken
    assert all(str(folder).startswith(str(dest)) for folder in packages.values())

    # the daemon runs real MediaPipe on a real image, and the service on a folder of them
    models = ["--models-dir", str(dest / "models"), "--no-fetch"]
    image = shared_data / "images/sign_language_digits/digit_5/IMG_1133.JPG"
    classify = subprocess.run([daemon, "classify", "--json", *models, image],
                              capture_output=True, text=True, timeout=120)  # fmt: skip
    assert classify.returncode == 0, classify.stderr[-3000:]
    (hand,) = json.loads(classify.stdout)["hands"]
    assert len(hand["landmarks"]) == 21 and hand["gesture"] == "OpenPalm"
    (tmp_path / "images").mkdir()
    shutil.copyfile(image, tmp_path / "images" / image.name)
    service = subprocess.run(
        [daemon, "--source", tmp_path / "images", "--as-fast-as-possible", "--transport",
         "inproc", *models], capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert service.returncode == 0 and "1 frames" in service.stderr, service.stderr[-3000:]

    # the wire contract and the lcm-spy types are where the docs say
    dbc = subprocess.run([daemon, "protocol", "path", "--dbc"], capture_output=True, text=True)
    assert Path(dbc.stdout.strip()).is_file() and dbc.stdout.startswith(str(dest / "venv/lib"))
    jar = dest / "share/java/gesture-teleop-lcmtypes.jar"
    if shutil.which("javac") and shutil.which("jar"):
        with zipfile.ZipFile(jar) as archive:
            assert "gesture_teleop/protocol/lcmtypes/header_t.class" in archive.namelist()

    assert sorted(p.name for p in (dest / "models").glob("*.task")) == [
        "hand_landmarker_full.task", "hand_landmarker_lite.task", "pose_landmarker_full.task",
    ]  # fmt: skip
    config = root / "etc/gesture-teleop/daemon.toml"
    assert config.read_text() == (DEPLOY / "daemon.toml").read_text()
    key = root / "etc/gesture-teleop/gesture-teleop.key"
    assert key.stat().st_mode & 0o777 == 0o600 and len(key.read_bytes()) == 32
    first_key = key.read_bytes()
    unit = (root / "etc/systemd/system/gesture-daemon.service").read_text()
    assert f"ExecStart={prefix}/venv/bin/gesture-daemon --config" in unit
    assert "/opt/gesture-teleop" not in unit
    wants = root / "etc/systemd/system/multi-user.target.wants/gesture-daemon.service"
    assert wants.is_symlink()

    # a stray package (as an older install left opencv-contrib-python) is removed on upgrade
    subprocess.run([uv, "pip", "install", "-q", "--python", python, "msgpack"], check=True)
    config.write_text(config.read_text().replace('profile = "husky_vx300"', 'profile = "stretch"'))
    second = subprocess.run(argv, capture_output=True, text=True, timeout=600, env=env, cwd=cwd)
    assert second.returncode == 0, second.stderr[-3000:]
    assert "exists: kept" in second.stdout
    assert 'profile = "stretch"' in config.read_text()  # the operator's config survives
    assert installed_names_and_versions(python) == expected
    assert key.read_bytes() == first_key  # ... and so does the key

    add_systemd_tree(root)
    result = verify(root)
    assert result.returncode == 0 and result.stderr == "", result.stderr


def test_the_unit_never_fetches_models(tmp_path: Path, shared_data: Path) -> None:
    """The daemon with the unit's own Environment= lines and an empty model folder: one clear
    error that fetching is off, nothing downloaded (the sandbox would forbid it anyway)."""
    unit = (DEPLOY / "gesture-daemon.service").read_text()
    unit_env = dict(
        line.removeprefix("Environment=").split("=", 1)
        for line in unit.splitlines()
        if line.startswith("Environment=")
    )
    assert unit_env["GESTURE_TELEOP_PERCEPTION_FETCH_MODELS"] == "false"
    assert "fetches them" not in unit  # the old comment promised a fetch
    empty = tmp_path / "models"
    env = {**os.environ, **unit_env, "GESTURE_TELEOP_MODELS_DIR": str(empty),
           "XDG_CACHE_HOME": str(tmp_path / "cache")}  # fmt: skip
    (tmp_path / "empty.toml").write_text("")
    image = shared_data / "images/sign_language_digits/digit_5/IMG_1133.JPG"
    result = subprocess.run(
        [Path(sys.executable).parent / "gesture-daemon", "--config", str(tmp_path / "empty.toml"),
         "--transport", "inproc", "--source", str(image)],
        capture_output=True, text=True, timeout=120, env=env,
    )  # fmt: skip
    assert result.returncode != 0
    assert "fetching is disabled" in result.stderr, result.stderr[-3000:]
    assert not any(empty.glob("*.task")) and not (tmp_path / "cache").exists()


def test_router_unit_verifies_with_and_without_tls_and_is_hardened(tmp_path: Path) -> None:
    root = tmp_path / "root"
    add_systemd_tree(root)
    units = root / "etc/systemd/system"
    units.mkdir(parents=True)
    shutil.copy2(DEPLOY / "gesture-router.service", units / "gesture-router.service")
    bindir = root / "opt/gesture-teleop/venv/bin"
    bindir.mkdir(parents=True)

    def verify_router() -> subprocess.CompletedProcess:
        return subprocess.run(
            ["systemd-analyze", "verify", f"--root={root}", "gesture-router.service"],
            capture_output=True,
            text=True,
        )

    assert "is not executable" in verify_router().stderr  # ExecStart must exist
    shutil.copy2(Path(sys.executable).parent / "gesture-router", bindir / "gesture-router")
    result = verify_router()
    assert result.returncode == 0 and result.stderr == "", result.stderr
    text = (DEPLOY / "gesture-router.service").read_text()
    for directive in (
        "Type=notify", "WatchdogSec=", "Restart=always", "RestartPreventExitStatus=2",
        "DynamicUser=yes", "ProtectSystem=strict", "NoNewPrivileges=yes", "PrivateTmp=yes",
        "MemoryDenyWriteExecute=yes", "CapabilityBoundingSet=\n",
        "SystemCallFilter=@system-service",
    ):  # fmt: skip
        assert directive in text, directive
    assert exposure(root, "gesture-router.service") <= MAX_EXPOSURE
    dropin = units / "gesture-router.service.d"
    dropin.mkdir()
    shutil.copy2(DEPLOY / "tls/gesture-router-tls.conf", dropin / "tls.conf")
    result = verify_router()
    assert result.returncode == 0 and result.stderr == "", result.stderr
    tls = (DEPLOY / "tls/router.json5").read_text()
    assert "/run/credentials/gesture-router.service/router-key.pem" in tls  # LoadCredential's
    assert "enable_mtls: true" in tls and 'protocols: ["tls"]' in tls
