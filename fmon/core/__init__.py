"""The pure floor of fmon: everything more than one body (the offline engine, the agent,
the emulator, the ground base) needs, with no I/O, no wall clock and no global state.

``fmon.core`` imports nothing of fmon outside ``fmon.core`` (docs/architecture.md).
"""
