"""Offline engine speed: simulated seconds per wall second, and how cost grows with N.

1. exp2_1 as the paper runs it (8 UAVs, 500 x 500 cells, 20 minutes). Target >= 300.
2. 16, 32 and 64 UAVs on fires large enough to need them: a disc fire (burned core,
   burning rim) whose surrounding ring is N lattice spacings long, on a grid that holds
   its monitoring area. Target >= 30 at 64 UAVs. These run ``--duration`` simulated
   seconds (default 300) from the start line, so they include the transit.

3. ``--big``: 256 UAVs on a 2000 x 2000 grid (20 km, a disc fire of ~56 km perimeter). Its
   memory is measured first, on teams of 2 and 6 on the same grid (tracemalloc, per UAV),
   and projected to 256; it runs only within ``--budget-gib`` (default 8), else the projection
   is the figure. Target >= 5 within 8 GiB.

One core (the engine is single-threaded). Each run is repeated (``--repeat``, default 3)
and the fastest wall time counts: the runs are deterministic, so they differ only by what
the host took from them (on this VM the same run's wall time moves by +-20% from minute to
minute; all walls are printed). The last line is one JSON object.

    python benchmarks/sim_speed.py [--duration 300] [--sizes 16 32 64] [--repeat 3] [--big]
        [--big-duration 120] [--budget-gib 8]
"""

from __future__ import annotations

import argparse
import copy
import json
import math
from collections.abc import Callable

import msgspec
import numpy as np

from fmon import mission
from fmon.core import fire_spread
from fmon.core.placement import lattice_distance
from fmon.core.run_result import RunResult
from fmon.sim.engine import Engine


def big_fire_mission(n: int, seed: int = 0) -> tuple[mission.Mission, fire_spread.FireWorld]:
    """A mission and a disc fire sized for ``n`` UAVs around it, spreading by ``seed``."""
    base = mission.load("exp2_1")
    d = lattice_distance(base.r_cov_m)
    ring = n * d / (2 * math.pi)  # radius of the VA ring
    fire_r = ring - (base.uav.loiter_radius_m + base.area.cell_m)
    reach = base.monitoring.distance_m + base.r_cov_m + base.uav.loiter_radius_m
    half = fire_r + reach + 1500.0  # room for the start line outside the area of interest
    cells = math.ceil(2 * half / base.area.cell_m)
    m = msgspec.structs.replace(
        base,
        area=msgspec.structs.replace(base.area, rows=cells, cols=cells),
        fire=msgspec.structs.replace(base.fire, initial_cells=int(math.pi * (fire_r / 10) ** 2)),
        team=msgspec.structs.replace(base.team, uavs=n, base_east_m=500.0, base_north_m=500.0),
    )
    return m, disc_world(m, fire_r, seed)


def disc_world(m: mission.Mission, fire_r: float, seed: int) -> fire_spread.FireWorld:
    """A disc fire of radius ``fire_r`` at the grid's centre: burned core, a burning rim
    30 m wide, spreading by ``seed``."""
    grid = m.grid
    state = np.full(grid.shape, fire_spread.CellState.BURNABLE, dtype=np.uint8)
    state[grid.disc(fire_r)] = fire_spread.CellState.BURNING  # the rim, 30 m wide
    state[grid.disc(fire_r - 30.0)] = fire_spread.CellState.BURNED
    return fire_spread.world_of(grid, m.spread_law, np.random.default_rng(seed), state)


def big_area_mission(n: int = 256, cells: int = 2000, fire_r: float = 9000.0, seed: int = 0):
    """``n`` UAVs on a ``cells`` square grid round a disc fire of radius ``fire_r``, the
    start line in a corner (as ``big_fire_mission``, sized by the area, not the team)."""
    base = mission.load("exp2_1")
    m = msgspec.structs.replace(
        base,
        area=msgspec.structs.replace(base.area, rows=cells, cols=cells),
        # the world below is the fire; the file's seed fire only has to pass the mission's
        # rules (a first fire under half the grid: this disc covers more)
        fire=msgspec.structs.replace(base.fire, initial_cells=1000),
        team=msgspec.structs.replace(base.team, uavs=n, base_east_m=800.0, base_north_m=800.0),
    )
    return m, disc_world(m, fire_r, seed)


def bytes_per_uav(m: mission.Mission, world: fire_spread.FireWorld) -> float:
    """What one more UAV costs the engine (tracemalloc), from teams of 2 and 6 on ``m``'s grid."""
    import tracemalloc

    sizes = []
    for n in (2, 6):
        mm = msgspec.structs.replace(m, team=msgspec.structs.replace(m.team, uavs=n))
        tracemalloc.start()
        engine = Engine(mm, seed=0, duration_s=1.0, world=copy.deepcopy(world))
        engine.run()
        sizes.append(tracemalloc.get_traced_memory()[0])
        tracemalloc.stop()
        del engine
    return (sizes[1] - sizes[0]) / 4


def fastest(make: Callable[[], Engine], repeat: int) -> tuple[RunResult, list[float]]:
    """The fastest of ``repeat`` runs of fresh engines, and every run's wall seconds."""
    runs = [make().run() for _ in range(max(1, repeat))]
    return min(runs, key=lambda r: r.wall_seconds), [round(r.wall_seconds, 1) for r in runs]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=300.0)
    parser.add_argument("--sizes", type=int, nargs="*", default=[16, 32, 64])
    parser.add_argument("--repeat", type=int, default=3, help="runs per size; the fastest counts")
    parser.add_argument("--big", action="store_true", help="also 256 UAVs on 2000 x 2000")
    parser.add_argument("--budget-gib", type=float, default=8.0, help="--big: memory budget")
    parser.add_argument("--big-duration", type=float, default=120.0, help="--big: simulated s")
    args = parser.parse_args()

    m = mission.load("exp2_1")
    r, walls = fastest(lambda: Engine(m, seed=0), args.repeat)
    ratio_8 = r.sim_seconds / r.wall_seconds
    per_step = {8: r.wall_seconds / (r.sim_seconds * m.guidance.control_hz) * 1e3}
    print(f"exp2_1, 8 UAVs, 500x500, {r.sim_seconds:.0f} s: wall {r.wall_seconds:.1f} s "
          f"(runs {walls}), ratio {ratio_8:.0f} (target 300), "
          f"{per_step[8]:.2f} ms per control step")  # fmt: skip
    figures: dict[str, float] = {"ratio_exp2_1_8": round(ratio_8, 1)}
    for n in args.sizes:
        mm, world = big_fire_mission(n)
        r, walls = fastest(
            lambda mm=mm, world=world: Engine(
                mm, seed=0, duration_s=args.duration, world=copy.deepcopy(world)
            ),
            args.repeat,
        )
        ratio = r.sim_seconds / r.wall_seconds
        per_step[n] = r.wall_seconds / (r.sim_seconds * mm.guidance.control_hz) * 1e3
        figures[f"ratio_{n}"] = round(ratio, 1)
        print(f"{n:3d} UAVs, {mm.area.rows}x{mm.area.cols}, fire {world.fire_cells} cells "
              f"at the start, {r.sim_seconds:.0f} s: wall {r.wall_seconds:.1f} s (runs {walls}), "
              f"ratio {ratio:.1f}, "
              f"{per_step[n]:.2f} ms per control step ({per_step[n] / n * 1e3:.0f} us per UAV), "
              f"VA coverage {r.final['va_coverage']:.2f}")  # fmt: skip
    if args.big:
        figures.update(big_case(args.big_duration, args.budget_gib))
    sizes = sorted(per_step)
    if len(sizes) > 1:  # cost per step ~ N^exponent (one size alone has no slope)
        slope = np.polyfit(np.log(sizes), np.log([per_step[s] for s in sizes]), 1)[0]
        figures["cost_exponent"] = round(float(slope), 2)
        print(f"cost per control step grows as N^{slope:.2f}")
    figures["ms_per_step"] = {str(k): round(v, 3) for k, v in per_step.items()}
    figures["target_8"] = 300
    figures["target_64"] = 30
    print(json.dumps(figures))


def big_case(duration_s: float, budget_gib: float) -> dict[str, float | None]:
    """The 256-UAV case: projected memory, and the ratio if it fits the budget."""
    import resource

    m, world = big_area_mission()
    per_uav = bytes_per_uav(m, world)
    projected = 256 * per_uav / 2**30
    out: dict[str, float | None] = {
        "big_gib_per_uav": round(per_uav / 2**30, 4), "big_projected_gib": round(projected, 2),
        "ratio_256": None,
    }  # fmt: skip
    print(f"256 UAVs, 2000x2000, fire {world.fire_cells} cells: {per_uav / 2**20:.1f} MiB per "
          f"UAV, {projected:.1f} GiB projected (budget {budget_gib:g})")  # fmt: skip
    if projected > budget_gib:
        print("  not run: over the budget")
        return out
    r = Engine(m, seed=0, duration_s=duration_s, world=world).run()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB -> GiB
    out["ratio_256"] = round(r.sim_seconds / r.wall_seconds, 2)
    out["big_peak_rss_gib"] = round(peak, 2)
    print(f"  {r.sim_seconds:.0f} s: wall {r.wall_seconds:.1f} s, ratio {out['ratio_256']}, "
          f"peak RSS {peak:.1f} GiB")  # fmt: skip
    return out


if __name__ == "__main__":
    main()
