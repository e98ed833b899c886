"""The running service never imports the training code (gesture_teleop.training)."""

from __future__ import annotations

import subprocess
import sys

RUNTIME = [
    "gesture_teleop.daemon.service",
    "gesture_teleop.daemon.pipeline",
    "gesture_teleop.daemon.perception.classifier",
    "gesture_teleop.daemon.perception.keypoint_rows",
    "gesture_teleop.daemon.commands.run",
    "gesture_teleop.daemon.commands.classify",
    "gesture_teleop.daemon.commands.enrol",
    "gesture_teleop.daemon.commands.train",
    "gesture_teleop.daemon.cli",
]


def test_runtime_modules_do_not_import_training() -> None:
    code = (
        "import sys, importlib\n"
        f"for name in {RUNTIME!r}: importlib.import_module(name)\n"
        "from gesture_teleop.daemon.cli import build_parser; build_parser()\n"
        "from gesture_teleop.daemon.perception.classifier import GestureClassifier\n"
        "GestureClassifier.load()\n"
        "print(sorted(m for m in sys.modules if m.startswith('gesture_teleop.training')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout
