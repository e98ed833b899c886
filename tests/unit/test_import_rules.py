"""The import rules of tests/support/import_rules.py (read its docstring): checked on the
installed packages' source, on what importing them really loads, and on a fake tree that
breaks each rule once (so the scan is shown to catch every form)."""

from __future__ import annotations

import sys
from pathlib import Path

from tests.support import import_rules as rules


def test_installed_packages_keep_the_import_rules() -> None:
    packages, refs, broken = rules.check_installed(sys.executable)
    assert set(rules.RUNTIME) <= set(packages), packages
    assert broken == [], "\n".join(broken)
    edges = {(r.importer, r.target) for r in refs}
    # the scan sees plain, lazy and registry imports of the real tree
    assert ("gesture_teleop.sim_endpoint.cli", "gesture_teleop.common.notify") in edges
    assert ("gesture_teleop.daemon.service", "gesture_teleop.common.notify") in edges
    assert (
        "gesture_teleop.protocol.transports",
        "gesture_teleop.protocol.transports.lcm_transport",
    ) in edges
    assert ("gesture_teleop.daemon.cli", "gesture_teleop.daemon.commands") in edges


def test_importing_the_endpoint_never_loads_the_daemon() -> None:
    loaded = rules.loaded_by_importing(sys.executable, ("gesture_teleop.sim_endpoint",), ())
    assert "gesture_teleop.sim_endpoint.endpoint" in loaded
    assert not [m for m in loaded if rules.within(m, "gesture_teleop.daemon")]


def test_the_endpoint_runs_with_the_daemon_unimportable() -> None:
    """A real gesture-sim run (PyBullet, inproc transport, sd_notify set-up) in a process
    where `import gesture_teleop.daemon` fails."""
    argv = ["--transport", "inproc", "--robot", "husky_vx300", "--as-fast-as-possible",
            "--duration", "0.5"]  # fmt: skip
    result, loaded = rules.run_blocked(
        sys.executable, ("gesture_teleop.daemon",), "gesture_teleop.sim_endpoint.cli:main", argv
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "stopped after 0.5" in result.stderr
    assert "gesture_teleop.common.notify" in loaded and "pybullet" in loaded


def test_importing_the_runtime_never_loads_training_or_tools() -> None:
    loaded = rules.loaded_by_importing(sys.executable, rules.RUNTIME, ())
    assert "gesture_teleop.daemon.commands.train" in loaded
    forbidden = (rules.TRAINING, rules.TOOLS)
    assert [m for m in loaded if any(rules.within(m, f) for f in forbidden)] == []


FAKE = {
    "protocol/__init__.py": "",
    "protocol/codec.py": "from gesture_teleop.common import notify\nimport gesture_teleop.daemon\n",
    "common/__init__.py": "",
    "common/notify.py": "import os\nfrom gesture_teleop.protocol import codec\n",
    "daemon/__init__.py": "",
    "daemon/service.py": "from ..common import notify\nfrom .loop import x\n",
    "daemon/loop.py": "def f():\n    from gesture_teleop.tools.reels import clips\n",
    "daemon/feeds.py": "from gesture_teleop.training import datasets\n",
    "daemon/robots.py": "ROBOTS = {'x': 'gesture_teleop.sim_endpoint.robots:R'}\n",
    "daemon/commands/__init__.py": "",
    "daemon/commands/train.py": "def run():\n    from gesture_teleop.training import train\n",
    "daemon/commands/enrol.py": "import gesture_teleop.training.enrol\n",
    "daemon/policy/__init__.py": "",
    "daemon/policy/profiles/__init__.py": "",
    "daemon/policy/profiles/stretch.py": "BUTTONS = ()\n",
    "daemon/preview/__init__.py": "",
    "daemon/preview/overlay.py": "def f():\n    from ..policy.profiles.stretch import BUTTONS\n",
    "sim_endpoint/__init__.py": "",
    "sim_endpoint/cli.py": "def main():\n    from ..daemon import systemd\n",
    "sim_endpoint/robots.py": "R = 1\n",
    "training/__init__.py": "import gesture_teleop.daemon\n",
    "tools/__init__.py": "",
    "tools/fuzz.py": "import gesture_teleop.daemon\n",  # a tool: not checked
    "tools/reels/__init__.py": "import gesture_teleop.training\n",  # a tool: not checked
}


def test_the_scan_catches_each_rule(tmp_path: Path) -> None:
    for name, text in FAKE.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    packages = {
        f"gesture_teleop.{p}": tmp_path / p
        for p in ("protocol", "common", "daemon", "sim_endpoint", "training", "tools")
    }
    broken = rules.violations(rules.references(rules.module_files(packages)))
    g = "gesture_teleop"
    expected = [
        ("rule 1, protocol", f"{g}.protocol.codec:2 imports {g}.daemon"),
        ("rule 2, common", f"{g}.common.notify:2 imports {g}.protocol.codec"),
        ("rule 3, the daemon", f"{g}.daemon.robots:1 imports {g}.sim_endpoint.robots"),
        ("rule 3, the endpoint", f"{g}.sim_endpoint.cli:2 imports {g}.daemon"),
        ("rule 4, runtime never imports dev tools", f"{g}.daemon.loop:2 imports {g}.tools.reels"),
        ("rule 4, runtime never imports training", f"{g}.daemon.feeds:1 imports {g}.training"),
        (
            "rule 4, runtime never imports training",
            f"{g}.daemon.commands.enrol:1 imports {g}.training.enrol",
        ),
        (
            "rule 5, the preview never imports a profile",
            f"{g}.daemon.preview.overlay:2 imports {g}.daemon.policy.profiles.stretch",
        ),
    ]
    for rule, ref in expected:
        assert any(line.startswith(rule) and ref in line for line in broken), (rule, ref, broken)
    assert len(broken) == len(expected), "\n".join(broken)  # train.py's lazy import is allowed
