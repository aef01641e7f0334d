"""The mission clock of a flight: ``(unix time - start) * time_scale`` from the ground base's
announcement, the same on every process (one machine, or GPS-disciplined clocks)."""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class WallClock:
    """The ``Clock`` port on the wall clock."""

    start_unix_s: float
    time_scale: float = 1.0

    def now(self) -> float:
        return (time.time() - self.start_unix_s) * self.time_scale

    async def sleep(self, mission_s: float) -> None:
        await asyncio.sleep(max(0.0, mission_s) / self.time_scale)
