"""A core kernel's disk cache follows every module of the core: a kernel calling into a
module that changed is compiled again, not loaded as it was (``fmon/core/kernel_cache.py``).

The end-to-end check runs in a copy of the package (its own ``__pycache__``), with two
small probe modules beside the real ones, each run a fresh process."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numba

import fmon
from fmon.core import avoidance, control, kernel_cache, neighbourhood

CALLER = """
import numba
from fmon.core import probe_callee

@numba.njit(cache=True)
def caller():
    return probe_callee.callee()
"""
CALLEE = """
import numba

@numba.njit(cache=True)
def callee():
    return {value}
"""
RUN = "from fmon.core import probe_caller; print(probe_caller.caller())"


def test_a_kernel_calling_another_modules_kernel_sees_its_change(tmp_path: Path) -> None:
    package = tmp_path / "fmon"
    core = package / "core"
    core.mkdir(parents=True)
    shutil.copy(Path(fmon.__file__), package / "__init__.py")
    for name in ("__init__.py", "kernel_cache.py"):
        shutil.copy(Path(kernel_cache.__file__).with_name(name), core / name)
    (core / "probe_caller.py").write_text(CALLER)

    def run(value: int) -> str:
        (core / "probe_callee.py").write_text(CALLEE.format(value=value))
        r = subprocess.run([sys.executable, "-c", RUN], cwd=tmp_path, capture_output=True,
                           text=True, timeout=120)  # fmt: skip
        assert r.returncode == 0, r.stderr[-2000:]
        return r.stdout.strip()

    assert run(1) == "1"
    assert any((core / "__pycache__").glob("probe_caller.caller-*.nbi"))  # cached ...
    assert run(1) == "1"
    assert run(2) == "2"  # ... and not loaded after its callee changed (numba alone: "1")


def test_every_core_kernel_is_stamped_by_the_whole_core() -> None:
    kernels = [
        fn for mod in (avoidance, control, neighbourhood) for fn in vars(mod).values()
        if isinstance(fn, numba.core.registry.CPUDispatcher)
    ]  # fmt: skip
    assert len(kernels) >= 10
    for fn in kernels:
        locator = fn._cache._impl._locator
        assert isinstance(locator, kernel_cache._CoreStamped), fn
        assert locator.get_source_stamp() == kernel_cache.core_stamp()
