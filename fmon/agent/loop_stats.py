"""How well an agent's control loop keeps time: periods, late wake-ups, work, GC pauses."""

from __future__ import annotations

import contextlib
import gc
import time
from dataclasses import dataclass, field

import numpy as np


@dataclass(slots=True)
class PeriodStats:
    """Wall-clock periods of the control loop, for the report at exit."""

    periods: list[float] = field(default_factory=list)
    late: list[float] = field(default_factory=list)  #: wake-up after the scheduled time
    work: list[float] = field(default_factory=list)  #: time spent in a control step
    ends: list[float] = field(default_factory=list)  #: unix time at the end of each period
    overruns: int = 0
    _started: float | None = None

    def tick(self, now: float, scheduled: float) -> None:
        """A step starts at loop time ``now``, scheduled for ``scheduled``: one more period
        (start to start: the real period) and its late wake-up."""
        if self._started is not None:
            self.periods.append(now - self._started)
            self.late.append(now - scheduled)
            self.ends.append(time.time())
        self._started = now

    def summary(self, nominal_s: float) -> dict[str, float]:
        if not self.periods:
            return {"nominal_ms": nominal_s * 1e3, "steps": 0}
        p = np.array(self.periods) * 1e3
        return {
            "nominal_ms": round(nominal_s * 1e3, 3), "steps": int(p.size),
            "p50_ms": round(float(np.percentile(p, 50)), 3),
            "p99_ms": round(float(np.percentile(p, 99)), 3),
            "max_ms": round(float(p.max()), 3), "overruns": self.overruns,
            "late_p99_ms": round(float(np.percentile(self.late, 99)) * 1e3, 3),
            "work_p99_ms": round(float(np.percentile(self.work or [0.0], 99)) * 1e3, 3),
            "worst": self.worst(),
        }  # fmt: skip

    def worst(self, n: int = 20) -> list[tuple[float, float]]:
        """The ``n`` longest periods as (unix time at their end, ms), to line up in time
        with other processes' (benchmarks/stack_latency.py)."""
        order = np.argsort(self.periods)[::-1][:n]
        return [(round(self.ends[i], 3), round(self.periods[i] * 1e3, 1)) for i in order]


class GcWatch:
    """Times the interpreter's garbage collections (a gen-2 pass stops the control loop)."""

    def __init__(self) -> None:
        self.pauses: list[float] = []
        self._t0 = 0.0
        gc.callbacks.append(self._on_gc)

    def _on_gc(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._t0 = time.perf_counter()
        else:
            self.pauses.append(time.perf_counter() - self._t0)

    def close(self) -> None:
        with contextlib.suppress(ValueError):
            gc.callbacks.remove(self._on_gc)

    def summary(self) -> dict[str, float]:
        p = np.array(self.pauses or [0.0]) * 1e3
        return {"collections": len(self.pauses), "max_ms": round(float(p.max()), 3),
                "over_5ms": int((p > 5.0).sum())}  # fmt: skip


def settle_memory() -> None:
    """Collect once, then move every object alive now (modules, mission, brain maps...) out
    of the collector's reach (``gc.freeze``): later collections only walk what the flight
    allocates. Without it, gen-2 passes over the start-up objects paused agents for 30-100 ms
    in benchmarks/stack_latency.py, the worst of their control-period jitter."""
    gc.collect()
    gc.freeze()
