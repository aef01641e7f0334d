"""The pure core imports no I/O library (DESIGN.md: one brain, two bodies)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import fmon

CORE = [
    "fmon.grid",
    "fmon.geo",
    "fmon.agent.fire_map",
    "fmon.simplane.fire_world",
    "fmon.simplane.camera",
    "fmon.simplane.kinematics",
    "fmon.simplane.navigator",
    "fmon.agent.placement",
    "fmon.agent.guidance",
    "fmon.agent.avoidance",
    "fmon.agent.brain",
    "fmon.agent.map_sync",
    "fmon.agent.placement_one",
    "fmon.agent.refinement",
    "fmon.messages",
    "fmon.sim.metrics",
    "fmon.sim.ga",
]
FORBIDDEN = {"asyncio", "mavsdk", "zenoh", "pymavlink", "typer", "rich", "socket", "matplotlib"}
ROOT = Path(fmon.__file__).parent


def _module_path(name: str) -> Path:
    return ROOT.joinpath(*name.split(".")[1:]).with_suffix(".py")


@pytest.mark.parametrize("name", CORE)
def test_core_source_imports_nothing_forbidden(name: str) -> None:
    tree = ast.parse(_module_path(name).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots = {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            roots = {(node.module or "").split(".")[0]}
        else:
            continue
        assert not roots & FORBIDDEN, f"{name} imports {roots & FORBIDDEN}"


def test_importing_the_core_loads_no_io_library() -> None:
    code = (
        "import sys\n"
        + "".join(f"import {m}\n" for m in CORE)
        + f"print(sorted(m for m in {sorted(FORBIDDEN)!r} if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    assert out.stdout.strip() == "[]"
