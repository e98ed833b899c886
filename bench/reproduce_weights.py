"""Retrain both shipped gesture models with the documented commands and compare bytes.

    nice -n 10 .venv/bin/python bench/reproduce_weights.py [--data ../shared/data]

Runs, into a temporary folder,

    gesture-daemon train --shared-data DATA --model ensemble --out .../gesture_ensemble.npz
    gesture-daemon train --shared-data DATA --model seed000 --out .../gesture_mlp.npz

and checks that each file is byte-identical to the one in daemon/perception/ (the same
inputs and options give the same weights; the photos' landmarks come from the committed
training/data/photo_landmarks.npz, so MediaPipe is not run). Exit status 1 if not.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = {"ensemble": "gesture_ensemble.npz", "seed000": "gesture_mlp.npz"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    parser.add_argument("--model", choices=sorted(SHIPPED), action="append")
    args = parser.parse_args(argv)
    same = True
    with tempfile.TemporaryDirectory() as tmp:
        for model in args.model or list(SHIPPED):
            out = Path(tmp) / SHIPPED[model]
            cli = [sys.executable, "-m", "gesture_teleop.daemon.cli", "train", "--no-progress"]
            cmd = [*cli, "--shared-data", str(args.data), "--model", model, "--out", str(out)]
            begin = time.monotonic()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            took = time.monotonic() - begin
            shipped = ROOT / "daemon" / "perception" / SHIPPED[model]
            equal = out.read_bytes() == shipped.read_bytes()
            same &= equal
            print(f"{model}: {took:.0f} s, {'identical to' if equal else 'DIFFERS from'} {shipped}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
