"""What deploy/install.sh puts on a board, and how long it takes: staged installs
(`--root`, started from an unrelated folder, uv's cache warm after the first) for each
variant, printing wall time, the number of distributions and the size of site-packages;
then the wheel-only resolution of the daemon's own set per platform and Python.

    .venv/bin/python bench/install.py [--variants default,no-systemd,with-sim] [--no-resolve]

Needs uv, the cached models (`gesture-daemon models fetch`) and, for the resolution, the
package index. Noisy on a shared machine: quote the load (printed) and re-run quietly.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
VARIANTS = {"default": [], "no-systemd": ["--no-systemd-python"], "with-sim": ["--with-sim"]}
TARGETS = [(py, arch) for py in ("3.11", "3.12") for arch in ("x86_64", "aarch64")]


def site_packages_mb(venv: Path) -> float:
    (site,) = venv.glob("lib/python3*/site-packages")
    total = sum(p.stat().st_size for p in site.rglob("*") if p.is_file() and not p.is_symlink())
    return total / 1e6


def distributions(python: Path) -> list[str]:
    code = (
        "import importlib.metadata as m, json;"
        "print(json.dumps([d.metadata['Name'] for d in m.distributions()]))"
    )
    out = subprocess.check_output([python, "-c", code], text=True, cwd="/")  # not the checkout
    return sorted(json.loads(out))


def staged_install(wheel: Path, flags: list[str], models: Path) -> dict:
    with tempfile.TemporaryDirectory(prefix="gt-install-") as tmp:
        root, cwd = Path(tmp, "root"), Path(tmp, "cwd")
        cwd.mkdir()
        argv = [str(REPO / "deploy/install.sh"), "--root", str(root), "--prefix", "/opt/gt",
                "--wheel", str(wheel), "--models-from", str(models), *flags]  # fmt: skip
        start = time.perf_counter()
        result = subprocess.run(argv, capture_output=True, text=True, cwd=cwd,
                                env={**os.environ, "PYTHON": sys.executable})  # fmt: skip
        took = time.perf_counter() - start
        if result.returncode != 0:
            raise SystemExit(result.stdout[-2000:] + result.stderr[-2000:])
        venv = root / "opt/gt/venv"
        names = distributions(venv / "bin/python")
        return {"seconds": round(took, 1), "distributions": len(names),
                "site_packages_mb": round(site_packages_mb(venv)), "names": names}  # fmt: skip


def resolve(py: str, arch: str) -> dict:
    argv = ["uv", "pip", "compile", "-q", "pyproject.toml", "--only-binary", ":all:",
            "--python-platform", f"{arch}-manylinux_2_28", "--python-version", py,
            "--no-header", "--no-annotate"]  # fmt: skip
    start = time.perf_counter()
    result = subprocess.run(argv, capture_output=True, text=True, cwd=REPO)
    pins = [x for x in result.stdout.splitlines() if x.strip() and not x.startswith("#")]
    error = result.stderr.strip().splitlines()[-1:] if result.returncode else []
    return {"python": py, "arch": arch, "ok": result.returncode == 0, "packages": len(pins),
            "seconds": round(time.perf_counter() - start, 1), "error": error}  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--no-resolve", action="store_true")
    args = parser.parse_args()
    from gesture_teleop.daemon.perception.models import cached_models_ok, default_models_dir

    if shutil.which("uv") is None or not cached_models_ok():
        raise SystemExit("needs uv and the cached models (gesture-daemon models fetch)")
    load = Path("/proc/loadavg").read_text().split()[:3]
    print(f"load {load}, {os.cpu_count()} cpus")
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(["uv", "build", "-q", "--wheel", "-o", tmp, str(REPO)], check=True)
        wheel = next(Path(tmp).glob("*.whl"))
        for name in args.variants.split(","):
            row = staged_install(wheel, VARIANTS[name], default_models_dir())
            print(json.dumps({"variant": name, **{k: v for k, v in row.items() if k != "names"}}))
    if not args.no_resolve:
        for py, arch in TARGETS:
            print(json.dumps(resolve(py, arch)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
