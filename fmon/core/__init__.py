"""The pure floor of fmon: everything more than one body (the offline engine, the agent,
the emulator, the ground base) needs, with no I/O, no wall clock and no global state.

``fmon.core`` imports nothing of fmon outside ``fmon.core`` (docs/architecture.md). The one
global it sets is numba's: how its compiled kernels are cached (``kernel_cache``).
"""

from fmon.core import kernel_cache

kernel_cache.install()  # before any kernel of the core is decorated: their cache's stamp
