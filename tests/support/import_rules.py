"""The import rules between the installed packages, checked on their source (AST scan).

What runs on a board is `protocol`, `common`, `daemon` and `sim_endpoint` (and `router` on
a site or cloud host); training code
(`gesture_teleop.training`) and dev tools are not. The rules:

1. `protocol` (the wire contract) imports nothing else of this project but `common`.
2. `common` imports nothing else of this project (both programs share it).
3. `sim_endpoint` (the robot's stand-in) never imports `daemon`, and `daemon` never imports
   `sim_endpoint` (so the daemon runs without the `sim` extra, i.e. without PyBullet).
4. No runtime module imports `gesture_teleop.training` or the dev tools,
   `gesture_teleop.tools` (tools/: its own distribution, which a board never installs).
   Training and the tools themselves are not runtime and are not checked.
   The one exception: a module under `gesture_teleop.daemon.commands` may import
   `gesture_teleop.training` *inside a function* (a subcommand such as `train` or `enrol`
   loads it only when it runs); never at module level, so `gesture-daemon run` never loads it.
5. The daemon's preview never imports a profile (`gesture_teleop.daemon.policy.profiles`):
   it draws what the policy it is given says (``TeleopPolicy.menu_buttons``).

Every form counts: `import x`, `from x import y`, relative imports, imports inside functions
or under `if TYPE_CHECKING:`, and a string constant that names a project module (the
registries' "module:Class" and `importlib.import_module(...)` arguments).
"""

from __future__ import annotations

import ast
import json
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

PROJECT = "gesture_teleop"
RUNTIME = (
    "gesture_teleop.protocol",
    "gesture_teleop.common",
    "gesture_teleop.router",
    "gesture_teleop.daemon",
    "gesture_teleop.sim_endpoint",
)
TRAINING = "gesture_teleop.training"
TOOLS = "gesture_teleop.tools"
LAZY_TRAINING_OK = "gesture_teleop.daemon.commands"
PREVIEW, PROFILES = "gesture_teleop.daemon.preview", "gesture_teleop.daemon.policy.profiles"
ALL_PACKAGES = (*RUNTIME, TRAINING, TOOLS)

_MODULE_PATH = re.compile(r"gesture_teleop(?:\.\w+)+")


def within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


@dataclass(frozen=True, slots=True)
class Reference:
    importer: str
    target: str
    line: int
    in_function: bool

    def __str__(self) -> str:
        where = "inside a function" if self.in_function else "at module level"
        return f"{self.importer}:{self.line} imports {self.target} ({where})"


def installed_packages(python: str) -> dict[str, Path]:
    """The source folder of each project package as `python` imports it (an editable or a
    real install), from `importlib.util.find_spec`; missing packages are left out."""
    code = (
        "import importlib.util, json, sys\n"
        "out = {}\n"
        "for name in sys.argv[1:]:\n"
        "    try:\n"
        "        spec = importlib.util.find_spec(name)\n"
        "    except ModuleNotFoundError:\n"
        "        spec = None\n"
        "    if spec and spec.submodule_search_locations:\n"
        "        out[name] = list(spec.submodule_search_locations)[0]\n"
        "print(json.dumps(out))\n"
    )
    result = subprocess.run(
        [python, "-c", code, *ALL_PACKAGES], capture_output=True, text=True, check=True, cwd="/"
    )
    return {name: Path(folder) for name, folder in json.loads(result.stdout).items()}


def module_files(packages: dict[str, Path]) -> dict[str, Path]:
    """Module name -> source file for every .py file of the given packages."""
    files: dict[str, Path] = {}
    for package, folder in packages.items():
        for path in sorted(folder.rglob("*.py")):
            parts = path.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            files[".".join((package, *parts))] = path
    return files


class _Scanner(ast.NodeVisitor):
    def __init__(self, module: str, is_package: bool, known: set[str]) -> None:
        self.module = module
        self.package = module if is_package else module.rpartition(".")[0]
        self.known = known
        self.depth = 0
        self.found: list[Reference] = []

    def _add(self, target: str, node: ast.AST) -> None:
        if within(target, PROJECT):
            self.found.append(Reference(self.module, target, node.lineno, self.depth > 0))

    def _function(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name, node)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:
            base = self.package.split(".")
            base = base[: len(base) - node.level + 1]
            module = ".".join([*base, node.module] if node.module else base)
        else:
            module = node.module or ""
        for alias in node.names:
            sub = f"{module}.{alias.name}"
            self._add(sub if sub in self.known else module, node)

    def visit_Constant(self, node: ast.Constant) -> None:
        if isinstance(node.value, str):
            match = _MODULE_PATH.fullmatch(node.value.partition(":")[0])
            if match and (match.group(0) in self.known or node.value.count(":") == 1):
                self._add(match.group(0), node)

    def visit_JoinedStr(self, node: ast.JoinedStr) -> None:
        # f"gesture_teleop.daemon.commands.{name}": the constant head names the package
        head = node.values[0] if node.values else None
        if isinstance(head, ast.Constant) and isinstance(head.value, str):
            name = head.value.rstrip(".")
            if _MODULE_PATH.fullmatch(name):  # not a bare "gesture_teleop." (a schema name)
                self._add(name, node)
        self.generic_visit(node)


def references(files: dict[str, Path]) -> list[Reference]:
    known = set(files)
    found: list[Reference] = []
    for module, path in files.items():
        scanner = _Scanner(module, path.name == "__init__.py", known)
        scanner.visit(ast.parse(path.read_text(), filename=str(path)))
        found.extend(scanner.found)
    return found


def is_runtime(module: str) -> bool:
    return any(within(module, p) for p in RUNTIME)


def violations(refs: list[Reference]) -> list[str]:
    """Each broken rule, one line per import that breaks it."""
    out: list[str] = []
    for ref in refs:
        src, dst = ref.importer, ref.target
        if not is_runtime(src):
            continue
        if within(dst, TOOLS):
            out.append(f"rule 4, runtime never imports dev tools: {ref}")
        if within(dst, TRAINING) and not (within(src, LAZY_TRAINING_OK) and ref.in_function):
            out.append(f"rule 4, runtime never imports training: {ref}")
        if within(src, PREVIEW) and within(dst, PROFILES):
            out.append(f"rule 5, the preview never imports a profile: {ref}")
        if within(dst, ".".join(src.split(".")[:2])):
            continue  # inside its own top-level package
        if within(src, "gesture_teleop.protocol") and not within(dst, "gesture_teleop.common"):
            out.append(f"rule 1, protocol imports nothing of the project but common: {ref}")
        if within(src, "gesture_teleop.common"):
            out.append(f"rule 2, common imports nothing else of the project: {ref}")
        if within(src, "gesture_teleop.sim_endpoint") and within(dst, "gesture_teleop.daemon"):
            out.append(f"rule 3, the endpoint never imports the daemon: {ref}")
        if within(src, "gesture_teleop.daemon") and within(dst, "gesture_teleop.sim_endpoint"):
            out.append(f"rule 3, the daemon never imports the endpoint: {ref}")
    return sorted(set(out))


def check_installed(python: str) -> tuple[dict[str, Path], list[Reference], list[str]]:
    """Scan the project packages as `python` sees them; return them, every reference
    between project modules and the rules they break."""
    packages = installed_packages(python)
    refs = references(module_files(packages))
    return packages, refs, violations(refs)


LOADED_CODE = """
import importlib, json, pkgutil, sys
roots, skip = json.loads(sys.argv[1]), tuple(json.loads(sys.argv[2]))

def walk(name):  # pkgutil.walk_packages would import the skipped packages to walk them
    module = importlib.import_module(name)
    for info in pkgutil.iter_modules(getattr(module, "__path__", []), name + "."):
        if not info.name.startswith(skip) and not info.name.endswith(".__main__"):
            walk(info.name)

for root in roots:
    walk(root)
print(json.dumps(sorted(sys.modules)))
"""


def loaded_by_importing(python: str, roots: tuple[str, ...], skip: tuple[str, ...]) -> set[str]:
    """Every module in sys.modules after `python` imported every module of `roots` (except
    those under `skip`): the dynamic side of the rules (what really gets loaded)."""
    result = subprocess.run(
        [python, "-c", LOADED_CODE, json.dumps(roots), json.dumps(skip)],
        capture_output=True,
        text=True,
        cwd="/",
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return set(json.loads(result.stdout.strip().splitlines()[-1]))


BLOCKED_RUN_CODE = """
import importlib, json, sys
blocked, entry, argv = json.loads(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3])
for name in blocked:
    sys.modules[name] = None  # `import name` (and of anything below it) raises ImportError
module, _, func = entry.partition(":")
status = getattr(importlib.import_module(module), func)(argv)
loaded = sorted(m for m in sys.modules if sys.modules[m] is not None)
print("LOADED " + json.dumps(loaded))
sys.exit(status)
"""


def run_blocked(
    python: str, blocked: tuple[str, ...], entry: str, argv: list[str], timeout: float = 240
) -> tuple[subprocess.CompletedProcess, set[str]]:
    """Run `entry` ("module:function", called with argv) in a fresh `python` where the
    `blocked` modules cannot be imported; return the process and the modules it loaded."""
    result = subprocess.run(
        [python, "-c", BLOCKED_RUN_CODE, json.dumps(blocked), entry, json.dumps(argv)],
        capture_output=True,
        text=True,
        cwd="/",
        timeout=timeout,
    )
    lines = [x for x in result.stdout.splitlines() if x.startswith("LOADED ")]
    return result, set(json.loads(lines[-1][7:])) if lines else set()
