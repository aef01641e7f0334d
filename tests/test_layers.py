"""The floors of fmon hold (docs/architecture.md), read from the import graph with ``ast``.

- ``fmon.core`` imports nothing of fmon outside ``fmon.core`` and no I/O library;
- ``fmon.mission`` imports only ``fmon.core``;
- ``agent``, ``simplane`` and ``groundbase`` import ``core``, ``mission`` and ``ports``, never
  each other and never ``sim``;
- no cycle between packages; only the CLI imports the CLI.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

import fmon

ROOT = Path(fmon.__file__).parent
CLI = "cli"
#: the floors each package may import (its own included)
ALLOWED = {
    "core": {"core"},
    "mission": {"core", "mission"},
    "ports": {"core", "mission", "ports"},
    "agent": {"core", "mission", "ports", "agent"},
    "simplane": {"core", "mission", "ports", "simplane"},
    "groundbase": {"core", "mission", "ports", "groundbase"},
    "plots": {"core", "plots"},
    "sim": {"core", "mission", "ports", "agent", "simplane", "groundbase", "plots", "sim"},
    "missions": set(),
    "fmon": set(),
    CLI: {"core", "mission", "ports", "agent", "simplane", "groundbase", "plots", "sim", CLI},
}
#: libraries that do I/O, drive a terminal or draw: never in the pure core
IO_LIBRARIES = {
    "asyncio", "mavsdk", "zenoh", "pymavlink", "typer", "rich", "socket", "matplotlib",
    "subprocess", "threading", "time",
}  # fmt: skip


def modules(root: Path) -> dict[str, Path]:
    """``fmon.x.y`` -> its file, for every module under ``root`` (the ``fmon`` folder)."""
    out = {}
    for path in root.rglob("*.py"):
        parts = path.relative_to(root.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def package_of(module: str) -> str:
    """The floor a module belongs to: ``fmon.core.grid`` -> ``core``, ``fmon.cli_flight`` ->
    ``cli``, ``fmon.mission`` -> ``mission``."""
    parts = module.split(".")
    if len(parts) == 1:
        return "fmon"
    head = parts[1]
    if head.startswith("cli") or head == "__main__":
        return CLI
    return head


def imports_of(module: str, path: Path, known: set[str]) -> tuple[set[str], set[str]]:
    """(fmon modules, top-level outside libraries) that ``module`` imports anywhere in its
    file, function-level imports included."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_package = path.name == "__init__.py"
    own, libraries = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".")[: len(module.split(".")) - node.level + is_package]
                base = ".".join([*anchor, base] if base else anchor)
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            if name == "fmon" or name.startswith("fmon."):
                while name not in known and "." in name:
                    name = name.rsplit(".", 1)[0]
                if name in known:
                    own.add(name)
            elif name:
                libraries.add(name.split(".")[0])
    return own, libraries


def graph(root: Path) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    mods = modules(root)
    known = set(mods)
    edges, libs = {}, {}
    for name, path in mods.items():
        edges[name], libs[name] = imports_of(name, path, known)
    return edges, libs


def broken_rules(root: Path) -> list[str]:
    """Every rule of the module docstring that the tree under ``root`` breaks, one line each."""
    edges, libs = graph(root)
    problems = []
    for mod, deps in sorted(edges.items()):
        floor = package_of(mod)
        allowed = ALLOWED.get(floor)
        if allowed is None:
            problems.append(f"{mod}: package {floor!r} has no place in the floors")
            continue
        for dep in sorted(deps):
            to = package_of(dep)
            if to == "fmon" and dep == "fmon":
                continue  # the package itself (version)
            if to not in allowed:
                problems.append(f"{mod} imports {dep}: {floor} may not import {to}")
        if floor == "core":
            for lib in sorted(libs[mod] & IO_LIBRARIES):
                problems.append(f"{mod} imports {lib}: no I/O in the pure core")
    problems += [f"package cycle: {' -> '.join(c)}" for c in package_cycles(edges)]
    return problems


def package_cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Cycles in the graph of packages (an edge when any module of one imports the other)."""
    pk: dict[str, set[str]] = {}
    for mod, deps in edges.items():
        a = package_of(mod)
        pk.setdefault(a, set()).update(package_of(d) for d in deps if package_of(d) != a)
    cycles, done = [], set()

    def visit(node: str, path: list[str]) -> None:
        if node in path:
            cycles.append([*path[path.index(node) :], node])
            return
        if node in done:
            return
        for nxt in sorted(pk.get(node, ())):
            visit(nxt, [*path, node])
        done.add(node)

    for start in sorted(pk):
        visit(start, [])
    return cycles


def test_the_floors_hold() -> None:
    assert broken_rules(ROOT) == []


def test_the_checker_sees_every_kind_of_broken_rule(tmp_path: Path) -> None:
    """The rules can fail: a small tree breaking each of them is caught, line by line."""
    files = {
        "fmon/__init__.py": "",
        "fmon/core/__init__.py": "",
        "fmon/core/grid.py": "import time\nfrom fmon.agent import runtime\n",
        "fmon/mission.py": "from fmon.ports import mesh\n",
        "fmon/ports/__init__.py": "",
        "fmon/ports/mesh.py": "from fmon.core import grid\n",
        "fmon/agent/__init__.py": "",
        "fmon/agent/runtime.py": "def f():\n    from fmon.simplane.world import World\n",
        "fmon/simplane/__init__.py": "",
        "fmon/simplane/world.py": "from fmon.sim import engine\n",
        "fmon/sim/__init__.py": "",
        "fmon/sim/engine.py": "from ..cli_common import x\nfrom . import other\n",
        "fmon/sim/other.py": "from fmon.simplane import world\n",  # allowed, but a cycle
        "fmon/cli_common.py": "",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    found = broken_rules(tmp_path / "fmon")
    expected = [
        "fmon.agent.runtime imports fmon.simplane.world: agent may not import simplane",
        "fmon.core.grid imports fmon.agent.runtime: core may not import agent",
        "fmon.core.grid imports time: no I/O in the pure core",
        "fmon.mission imports fmon.ports.mesh: mission may not import ports",
        "fmon.sim.engine imports fmon.cli_common: sim may not import cli",
        "fmon.simplane.world imports fmon.sim.engine: simplane may not import sim",
    ]
    for line in expected:
        assert line in found
    cycles = [p for p in found if p.startswith("package cycle:")]
    assert "package cycle: simplane -> sim -> simplane" in cycles
    assert not any(p.startswith("fmon.sim.other") for p in found)  # sim may use simplane


#: what the core's own libraries load by themselves (numba's compiler loads threading and
#: socket, never used to talk to anyone): the core may load these, and nothing more
CORE_LIBRARIES = ("numpy", "cv2", "msgspec", "numba")


def _loaded_io(imports: list[str]) -> list[str]:
    code = (
        "import json, sys\n"
        + "".join(f"import {m}\n" for m in imports)
        + f"print(json.dumps(sorted(m for m in {sorted(IO_LIBRARIES - {'time'})!r} "
        "if m in sys.modules)))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    return json.loads(out.stdout)


def test_importing_the_core_loads_no_io_library_its_libraries_do_not() -> None:
    core = sorted(m for m in modules(ROOT) if package_of(m) == "core")
    assert len(core) > 10
    baseline = set(_loaded_io(list(CORE_LIBRARIES)))
    assert set(_loaded_io(core)) - baseline == set()
    assert "asyncio" not in baseline  # the baseline itself stays free of the event loop


@pytest.mark.parametrize("floor", ["agent", "simplane", "groundbase"])
def test_bodies_reach_the_world_only_through_ports(floor: str) -> None:
    """MAVSDK and Zenoh are imported in one place each: their ports."""
    edges, libs = graph(ROOT)
    for mod in edges:
        if package_of(mod) == floor:
            assert not libs[mod] & {"mavsdk", "zenoh"}, f"{mod} imports {libs[mod]}"
