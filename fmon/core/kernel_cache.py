"""numba's cache of compiled kernels, kept fresh across the modules of ``fmon.core``.

numba caches a compiled function on disk under a stamp of its own source file, and embeds
the compiled code of every jitted function it calls. A kernel calling into another module
(``control``'s steps call ``guidance``, ``avoidance``, ``failsafe``, ``neighbourhood``) would
load stale machine code after only that other module changed: a new fmon behaving as the
old one, silently. Here a kernel of ``fmon.core`` is stamped with the contents of every
module of ``fmon.core`` instead, so a change to any of them recompiles them all.

``fmon.core`` imports this first (its ``__init__``): the stamp is chosen when a kernel is
decorated. It extends numba's own locators (``numba.core.caching``), same directories; the
core's sources are the one thing it reads (numba's caching reads and writes beside them).
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from numba.core import caching

CORE = Path(__file__).resolve().parent


def _numba(name: str) -> type:
    """A class of ``numba.core.caching`` (private, with a leading underscore, before 0.68)."""
    found = getattr(caching, name, None) or getattr(caching, f"_{name}", None)
    if found is None:
        raise ImportError(f"numba.core.caching has no {name}: a numba fmon does not know")
    return found


@functools.cache
def core_stamp() -> str:
    """A digest of the source of every module of ``fmon.core`` (read once a process)."""
    digest = hashlib.sha256()
    for path in sorted(CORE.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


class _CoreStamped:
    """A numba locator, for the kernels of ``fmon.core`` only, stamped by ``core_stamp``."""

    @classmethod
    def from_function(cls, py_func, py_file):  # numba calls it so
        if Path(py_file).resolve().parent != CORE:
            return None
        return super().from_function(py_func, py_file)

    def get_source_stamp(self) -> str:
        return core_stamp()


class _UserProvided(_CoreStamped, _numba("UserProvidedCacheLocator")):
    """``NUMBA_CACHE_DIR``, when set."""


class _InTree(_CoreStamped, _numba("InTreeCacheLocator")):
    """The package's own ``__pycache__``, when writable."""


class _UserWide(_CoreStamped, _numba("UserWideCacheLocator")):
    """The user's cache directory (a read-only install)."""


def install() -> None:
    """Put the core's locators ahead of numba's own (once)."""
    classes = _numba("CacheImpl")._locator_classes
    if _InTree not in classes:
        classes[:0] = [_UserProvided, _InTree, _UserWide]
