"""The layering and the purity of the cores, read from the source (docs/architecture.md).

Floors, top to bottom; a module imports only its own floor or lower ones, at module level or
inside a function, and names no higher module in a string (`python -m harpia.deploy.router`,
`importlib.import_module("harpia.replay...")`):

    5  harpia (cli/), harpia.bench, harpia.testing     the face: command line, benchmarks, test support
    4  harpia.replay                                    MCAP, the recorder, the replay checker
    3  harpia.deploy                                    launcher, router, configs, the service registry
    2  harpia.services.<name>                           one package per service; none imports another
    1  harpia.services.mesh                             bus, clock, runner, shell
    0  harpia.schemas, harpia.geo, harpia.maps, harpia.pddl

A service's core (`services/<name>/core.py`) and every project module it imports, transitively
(schemas and the mesh's types aside), import no clock, process, socket, thread or Zenoh module
and call neither `open()` nor `print()`: a core is a function of its messages.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# Folder -> package, as pyproject.toml's package-dir maps them.
FOLDERS = {
    "cli": "harpia",
    "bench": "harpia.bench",
    "tests/support": "harpia.testing",
    "replay": "harpia.replay",
    "deploy": "harpia.deploy",
    "services": "harpia.services",
    "schemas": "harpia.schemas",
    "geo": "harpia.geo",
    "maps": "harpia.maps",
    "pddl": "harpia.pddl",
}
FLOORS = [  # most specific prefix first
    ("harpia.bench", 5),
    ("harpia.testing", 5),
    ("harpia.replay", 4),
    ("harpia.deploy", 3),
    ("harpia.services.mesh", 1),
    ("harpia.services", 2),
    ("harpia.schemas", 0),
    ("harpia.geo", 0),
    ("harpia.maps", 0),
    ("harpia.pddl", 0),
    ("harpia", 5),
]
IMPURE = frozenset({"time", "subprocess", "socket", "threading", "asyncio", "zenoh", "multiprocessing"})
IMPURE_CALLS = frozenset({"open", "print"})
# A module name in a string: harpia.<one of the packages>[.more]
MODULE_IN_STRING = re.compile(r"\bharpia\.(?:bench|testing|replay|deploy|services|schemas|geo|maps|pddl)(?:\.\w+)*")


@dataclass(frozen=True)
class Use:
    target: str
    line: int
    how: str  # "import" or "string"


def modules() -> Iterator[tuple[str, Path]]:
    for folder, pkg in FOLDERS.items():
        base = ROOT / folder
        if not base.is_dir():
            continue
        for p in sorted(base.rglob("*.py")):
            rel = p.relative_to(base).with_suffix("")
            parts = [x for x in rel.parts if x != "__init__"]
            yield ".".join([pkg, *parts]), p


MODULES = dict(modules())


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def floor(mod: str) -> int:
    for prefix, f in FLOORS:
        if mod == prefix or mod.startswith(prefix + "."):
            return f
    return 5


def service_of(mod: str) -> str | None:
    parts = mod.split(".")
    if len(parts) > 2 and parts[:2] == ["harpia", "services"] and parts[2] != "mesh":
        return parts[2]
    return None


def _docstrings(tree: ast.Module) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


@cache
def parsed(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), str(path))


def _absolute(mod: str, path: Path, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    pkg = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    base = pkg[: len(pkg) - node.level + 1]
    return ".".join([*base, node.module] if node.module else base)


def uses(mod: str, path: Path) -> list[Use]:
    tree = parsed(path)
    docs = _docstrings(tree)
    out: list[Use] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [Use(a.name, node.lineno, "import") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(mod, path, node)
            out.append(Use(base, node.lineno, "import"))
            # `from harpia.services import paths` imports the package harpia.services.paths
            out += [Use(f"{base}.{a.name}", node.lineno, "import") for a in node.names if f"{base}.{a.name}" in MODULES]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            out += [Use(m, node.lineno, "string") for m in MODULE_IN_STRING.findall(node.value)]
    return out


def layering_violations() -> list[str]:
    bad = []
    for mod, path in MODULES.items():
        f, own = floor(mod), service_of(mod)
        for u in uses(mod, path):
            if not (u.target == "harpia" or u.target.startswith("harpia.")):
                continue
            where = f"{_rel(path)}:{u.line}"
            if floor(u.target) > f:
                bad.append(f"{where}: {mod} (floor {f}) {u.how}s {u.target} (floor {floor(u.target)})")
            other = service_of(u.target)
            if own and other and other != own:
                bad.append(f"{where}: service {own} {u.how}s service {other} ({u.target})")
    return sorted(set(bad))


def test_imports_only_go_down() -> None:
    assert layering_violations() == []


def _project_imports(mod: str) -> set[str]:
    out = set()
    for u in uses(mod, MODULES[mod]):
        if u.how != "import":
            continue
        # the longest known module the import names (a `from M import name` names M)
        name = u.target
        while name and name not in MODULES:
            name = name.rpartition(".")[0]
        if name and name != mod:
            out.add(name)
    return out


def _exempt(mod: str) -> bool:
    """Schemas (contracts) and the mesh's types are what a core speaks, not what it does."""
    return floor(mod) <= 1


def core_closure(core: str) -> set[str]:
    seen, todo = {core}, [core]
    while todo:
        for dep in _project_imports(todo.pop()):
            if dep not in seen and not _exempt(dep):
                seen.add(dep)
                todo.append(dep)
    return seen


def impurities(mod: str) -> list[str]:
    path = MODULES[mod]
    bad = []
    for node in ast.walk(parsed(path)):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level:
            names = [node.module or ""]
        for n in names:
            if n.split(".")[0] in IMPURE:
                bad.append(f"{_rel(path)}:{node.lineno}: imports {n}")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in IMPURE_CALLS:
            bad.append(f"{_rel(path)}:{node.lineno}: calls {node.func.id}()")
    return bad


CORES = sorted(m for m in MODULES if re.fullmatch(r"harpia\.services\.\w+\.core", m) and service_of(m))


def test_every_service_has_a_core() -> None:
    assert {service_of(c) for c in CORES} >= {"goals", "planning", "paths", "fault", "mission", "vehicle"}


@pytest.mark.parametrize("core", CORES)
def test_cores_are_pure(core: str) -> None:
    bad = [line for mod in sorted(core_closure(core)) for line in impurities(mod)]
    assert bad == [], f"{core} reaches I/O:\n" + "\n".join(bad)


def test_services_hold_only_services() -> None:
    """services/<name>/ holds the core, the modules it is split into and the shell: no
    benchmark, experiment, command line or test support."""
    stray = [
        str(p.relative_to(ROOT))
        for p in (ROOT / "services").rglob("*.py")
        if re.search(r"(bench|cli|testing|echo|train|table3|fleet|synthetic|selector_effect)\w*\.py$", p.name)
    ]
    assert stray == []


# --- the checker can fail ------------------------------------------------------------------------


def test_the_checker_sees_an_upward_import_in_a_function(tmp_path: Path) -> None:
    src = tmp_path / "m.py"
    src.write_text('def f():\n    from harpia.replay import reader\n    return "python -m harpia.deploy.router"\n')
    got = {(u.target, u.how) for u in uses("harpia.services.paths.m", src)}
    assert ("harpia.replay", "import") in got and ("harpia.deploy.router", "string") in got
    assert floor("harpia.replay") > floor("harpia.services.paths.m")


def test_the_checker_sees_an_impure_core(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    src = tmp_path / "core.py"
    src.write_text("import time\n\ndef step(s):\n    print(s)\n    return open('x')\n")
    monkeypatch.setitem(MODULES, "harpia.services.fake.core", src)
    assert [b.split(": ", 1)[1] for b in impurities("harpia.services.fake.core")] == [
        "imports time",
        "calls print()",
        "calls open()",
    ]
