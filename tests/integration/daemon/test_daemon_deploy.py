"""deploy/: the systemd units pass `systemd-analyze verify` and score well in
`systemd-analyze security`; install.sh installs into a temporary root, idempotently."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from gesture_teleop.daemon.perception.models import cached_models_ok, default_models_dir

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


@pytest.mark.slow
@pytest.mark.skipif(not cached_models_ok(), reason="run `gesture-daemon models fetch` first")
def test_install_into_a_temporary_root_is_idempotent(tmp_path: Path) -> None:
    """The real install: a venv with the locked dependencies (uv, from its cache where it can)
    and a wheel of this checkout, the cached models (copied and verified), config, units
    (prefix substituted) and the enable symlink; then a second run over it."""
    root, prefix = tmp_path / "root", "/opt/gt-test"
    uv = shutil.which("uv")
    if uv is None:
        pytest.skip("uv is not installed")
    subprocess.run([uv, "build", "-q", "--wheel", "-o", tmp_path / "dist", REPO], check=True)
    wheel = next((tmp_path / "dist").glob("gesture_teleop-*.whl"))
    argv = [DEPLOY / "install.sh", "--root", str(root), "--prefix", prefix, "--wheel", str(wheel),
            "--models-from", str(default_models_dir())]  # fmt: skip
    env = {**os.environ, "PYTHON": sys.executable}
    first = subprocess.run(argv, capture_output=True, text=True, timeout=300, env=env)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    dest = root / prefix.lstrip("/")
    daemon = dest / "venv/bin/gesture-daemon"
    help_text = subprocess.run([daemon, "--help"], capture_output=True, text=True, timeout=60)
    assert help_text.returncode == 0 and "gesture-daemon" in help_text.stdout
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

    config.write_text(config.read_text().replace('profile = "husky_vx300"', 'profile = "stretch"'))
    second = subprocess.run(argv, capture_output=True, text=True, timeout=300, env=env)
    assert second.returncode == 0, second.stderr[-3000:]
    assert "exists: kept" in second.stdout
    assert 'profile = "stretch"' in config.read_text()  # the operator's config survives
    assert key.read_bytes() == first_key  # ... and so does the key

    add_systemd_tree(root)
    result = verify(root)
    assert result.returncode == 0 and result.stderr == "", result.stderr
