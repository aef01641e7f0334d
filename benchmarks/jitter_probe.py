"""What this machine does to any process's timing, measured with nothing of fmon running.

Two probes, each a bare process (no MAVSDK, no Zenoh, no brain):

- ``sleep``: an asyncio loop that only sleeps to a 10 Hz schedule, timed exactly as the
  agent's control loop is timed (``fmon.agent.loop_stats.PeriodStats``: start-to-start
  periods and late wake-ups). Its period p99 is the floor under any agent's.
- ``spin``: a loop that reads the clock as fast as it can for the duration; every gap
  between two reads of more than 5 ms is time the process did not run although it never
  slept (a virtual machine's vCPU held off by its host, or the guest scheduler). Takes a
  whole core: run it only on an otherwise idle machine.

Prints one JSON object (also written to ``--out``):

    python benchmarks/jitter_probe.py sleep --duration 30
    python benchmarks/jitter_probe.py spin --duration 20
"""

from __future__ import annotations

import argparse
import asyncio
import json
import time
from pathlib import Path

import numpy as np

from fmon.agent.loop_stats import PeriodStats

PERIOD_S = 0.1


async def sleeper(duration_s: float) -> dict[str, float]:
    loop = asyncio.get_running_loop()
    stats = PeriodStats()
    wake = loop.time()
    end = wake + duration_s
    while (now := loop.time()) < end:
        stats.tick(now, wake)
        wake += PERIOD_S
        await asyncio.sleep(max(0.0, wake - loop.time()))
    return stats.summary(PERIOD_S)


def spinner(duration_s: float, gap_s: float = 0.005) -> dict[str, float]:
    gaps = []
    start = last = time.monotonic()
    while last - start < duration_s:
        now = time.monotonic()
        if now - last > gap_s:
            gaps.append(now - last)
        last = now
    g = np.array(gaps or [0.0]) * 1e3
    return {
        "seconds": duration_s, "stalls_over_5ms": len(gaps),
        "stalls_over_20ms_per_s": round(float((g > 20).sum()) / duration_s, 3),
        "stall_max_ms": round(float(g.max()), 1),
        "stalled_fraction": round(float(g.sum()) / 1e3 / duration_s, 4),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("probe", choices=("sleep", "spin"))
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    if args.probe == "sleep":
        result = asyncio.run(sleeper(args.duration))
    else:
        result = spinner(args.duration)
    text = json.dumps(result)
    if args.out:
        args.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
