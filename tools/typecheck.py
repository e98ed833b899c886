"""The type checker of `make lint`: mypy on every package, as its installed import name.

    python -m gesture_teleop.tools.typecheck [mypy options]

The repository keeps its packages at the top (protocol/, daemon/, ...) and installs them as
``gesture_teleop.<name>`` through setuptools' ``package-dir`` (editable: an import hook,
which mypy cannot follow). So this builds a tree of folder links, ``.mypy_cache/tree/
gesture_teleop/<name> -> <repo>/<folder>``, from the ``package-dir`` tables of both
pyproject files (a new package needs no change here), and runs mypy on it with the
settings of ``[tool.mypy]`` in pyproject.toml (strict on protocol/ and common/, a baseline
on the rest). Messages name the repository's files.

The baseline: errors outside protocol/ and common/ that were there when the checker came in
are listed in tools/typecheck_baseline.txt (path, code and message; no line numbers, so
edits elsewhere in a file do not churn it). Any error not in it fails, and so does a listed
one that is gone (the list only shrinks: `--update-baseline` rewrites it, and refuses to
add an error of protocol/ or common/, which are strict and clean). Exit status: 0 clean,
1 errors, 2 usage.
"""

from __future__ import annotations

import os
import re
import sys
import tomllib
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROJECTS = (ROOT, ROOT / "tools")
NAMESPACE = "gesture_teleop"
BASELINE = ROOT / "tools" / "typecheck_baseline.txt"
STRICT = ("protocol/", "common/")  # never in the baseline
_ERROR = re.compile(r"^(?P<path>[^:\s]+\.py):\d+: error: (?P<message>.*?)\s+\[(?P<code>[\w-]+)\]$")


def package_folders() -> dict[str, Path]:
    """Installed top package name -> its source folder, from both pyproject files."""
    folders: dict[str, Path] = {}
    for project in PROJECTS:
        config = tomllib.loads((project / "pyproject.toml").read_text())
        for name, folder in config["tool"]["setuptools"]["package-dir"].items():
            folders[name] = (project / folder).resolve()
    return folders


def link_tree(tree: Path, folders: dict[str, Path]) -> Path:
    """``tree/gesture_teleop/<name>`` links to each package's folder (made or refreshed)."""
    base = tree / NAMESPACE
    base.mkdir(parents=True, exist_ok=True)
    wanted = {name.removeprefix(NAMESPACE + "."): folder for name, folder in folders.items()}
    for entry in base.iterdir():
        if entry.name not in wanted:
            entry.unlink()
    for name, folder in wanted.items():
        link = base / name
        if link.is_symlink() and Path(os.readlink(link)) == folder:
            continue
        if link.is_symlink():
            link.unlink()
        link.symlink_to(folder, target_is_directory=True)
    return tree


def baseline_key(line: str) -> str | None:
    """``path: [code] message`` of one mypy error line (None for notes and summaries)."""
    match = _ERROR.match(line)
    if match is None:
        return None
    return f"{match['path']}: [{match['code']}] {match['message']}"


def read_baseline(path: Path = BASELINE) -> Counter[str]:
    if not path.exists():
        return Counter()
    lines = [x for x in path.read_text().splitlines() if x.strip() and not x.startswith("#")]
    return Counter(lines)


def write_baseline(errors: Counter[str], path: Path = BASELINE) -> None:
    head = (
        "# mypy errors outside protocol/ and common/ from before the type checker came in "
        "(tools/typecheck.py).\n# Fix them and delete their lines; never add one "
        "(`python -m gesture_teleop.tools.typecheck --update-baseline`).\n"
    )
    path.write_text(head + "".join(f"{key}\n" for key in sorted(errors.elements())))


def run_mypy(
    extra: list[str], folders: dict[str, Path] | None = None, tree: Path | None = None
) -> tuple[str, str, int]:
    """mypy on ``folders`` (default: every package) as ``gesture_teleop.*``, linked in
    ``tree`` (default: .mypy_cache/tree); its output."""
    from mypy import api

    folders = package_folders() if folders is None else folders
    tree = link_tree(tree or ROOT / ".mypy_cache" / "tree", folders)
    previous = os.environ.get("MYPYPATH")
    os.environ["MYPYPATH"] = str(tree)
    args = ["--config-file", str(ROOT / "pyproject.toml")]
    args += [arg for name in sorted(folders) for arg in ("-p", name)]
    try:
        stdout, stderr, status = api.run([*args, *extra])
    finally:
        if previous is None:
            os.environ.pop("MYPYPATH", None)
        else:
            os.environ["MYPYPATH"] = previous
    # the links are an artefact of how mypy finds modules: name the real files
    for name, folder in folders.items():
        linked = tree / NAMESPACE / name.removeprefix(NAMESPACE + ".")
        real = os.path.relpath(folder, ROOT)
        for form in (str(linked), os.path.relpath(linked, Path.cwd())):
            stdout = stdout.replace(form + os.sep, real + os.sep)
    return stdout, stderr, status


def main(
    argv: list[str] | None = None,
    folders: dict[str, Path] | None = None,
    baseline_file: Path = BASELINE,
    tree: Path | None = None,
) -> int:
    """Check ``folders`` (default: every package) against ``baseline_file``."""
    args = sys.argv[1:] if argv is None else argv
    update = "--update-baseline" in args
    mypy_args = [a for a in args if a != "--update-baseline"]
    stdout, stderr, status = run_mypy(mypy_args, folders, tree)
    shown = os.path.relpath(baseline_file, ROOT)
    sys.stderr.write(stderr)
    if status not in (0, 1):  # a usage or internal error: no error list to compare
        sys.stdout.write(stdout)
        return status
    found: Counter[str] = Counter()
    for line in stdout.splitlines():
        key = baseline_key(line)
        if key is not None:
            found[key] += 1
    baseline = read_baseline(baseline_file)
    new, gone = found - baseline, baseline - found
    strict = [key for key in found if key.startswith(STRICT)]
    if update:
        if strict:
            print("\n".join(["strict modules are never baselined; fix:", *sorted(strict)]))
            return 1
        if new and baseline_file.exists():
            print("\n".join(["the baseline only shrinks; fix these instead:", *sorted(new)]))
            return 1
        write_baseline(found, baseline_file)
        print(f"{shown}: {sum(found.values())} known errors")
        return 0
    for line in stdout.splitlines():  # the new errors, with their line numbers and notes
        key = baseline_key(line)
        if key is not None and new[key] > 0:
            print(line)
    if gone:
        print(
            "\n".join(
                [f"fixed, delete from {shown} (--update-baseline):"]
                + [f"  {key}" for key in sorted(gone.elements())]
            )
        )
    n_new = sum(new.values())
    print(
        f"typecheck: {n_new} new error(s), {sum((found & baseline).values())} known "
        f"(baseline), {sum(gone.values())} fixed"
    )
    return 1 if n_new or gone else 0


if __name__ == "__main__":
    sys.exit(main())
