"""Incremental fire-map update vs the paper's full recompute, on the 500 x 500 grid.

Measures, in one run, the p50/p99 wall time of ``FireMaps.apply`` for deltas of 1, 10 and
100 cells (cells around the fire front, as a camera sees them) and of a full recompute done
the paper's way: every kernel convolved over the whole map (sec. 5.1). Target: a 10-cell
delta at least 20x faster than the full recompute. The last line is one JSON object.

    python benchmarks/fire_map_update.py [--mission exp2] [--repeats 200]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from fmon import mission
from fmon.core import fire_spread
from fmon.core.fire_map import FireMaps
from fmon.core.kernels import recompute


def _percentiles(samples: list[float]) -> tuple[float, float]:
    a = np.asarray(samples) * 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", default="exp2")
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()

    m = mission.load(args.mission)
    world = fire_spread.initial_fire(m.grid, m.fire_start, np.random.default_rng(0))
    maps = FireMaps(m.grid, m.map_radii, world.on_fire)
    rng = np.random.default_rng(1)

    full = []
    for _ in range(max(10, args.repeats // 10)):
        t0 = time.perf_counter()
        recompute(maps.fire, maps.kernels)
        full.append(time.perf_counter() - t0)
    full_p50, full_p99 = _percentiles(full)
    print(f"full recompute (paper's convolution): p50 {full_p50:.3f} ms  p99 {full_p99:.3f} ms")

    # Deltas near the fire front: cells of the 1.0-priority ring, set on then cleared again
    # so the map stays the same size over the run.
    ring = np.flatnonzero(maps.priority.reshape(-1) == 1.0)
    figures: dict[str, float] = {"full_ms": full_p50, "full_p99_ms": full_p99}
    for k in (1, 10, 100):
        times = []
        for _ in range(args.repeats):
            centre = ring[rng.integers(ring.size)]
            r, c = m.grid.rowcol(centre)
            rows = np.clip(r + rng.integers(-6, 7, k), 0, m.grid.rows - 1)
            cols = np.clip(c + rng.integers(-6, 7, k), 0, m.grid.cols - 1)
            ids = m.grid.ids(rows, cols)
            fresh = ids[~maps.fire.reshape(-1)[ids]]
            t0 = time.perf_counter()
            maps.apply(fresh)
            times.append(time.perf_counter() - t0)
            maps.apply((), fresh)
        p50, p99 = _percentiles(times)
        figures[f"delta{k}_p50_ms"] = p50
        figures[f"delta{k}_p99_ms"] = p99
        figures[f"speedup_{k}"] = full_p50 / p50
        print(f"delta of {k:3d} cells: p50 {p50:.3f} ms  p99 {p99:.3f} ms  "
              f"speedup {full_p50 / p50:.1f}x")  # fmt: skip
    check = recompute(maps.fire, maps.kernels)
    assert np.array_equal(check.va_area, maps.va_area), "incremental maps drifted"
    figures["target_speedup_10"] = 20.0
    figures["meets_target"] = figures["speedup_10"] >= 20.0
    print(json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in figures.items()}))


if __name__ == "__main__":
    main()
