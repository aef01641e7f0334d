"""Large teams on fires that need them: coverage, efficiency and safety at 32 and 64 UAVs.

The disc fire of ``sim_speed.py`` (burned core, burning rim) whose surrounding ring is N
lattice spacings long -- 8.7 km square at 32 UAVs, 13 km at 64 -- flown for ``--duration``
simulated seconds (default 1200, as the paper's runs) from a start line 500 m in from the
south-west corner, seeds ``--seeds`` (they drive the fire's spread). Prints per run the
final VA and UAV coverage, the final coverage efficiency, conflicts and collisions, seconds
outside the area and over fire; the last line is one JSON object.

With ``--without`` each run is flown again with ``[formation] arrival_speed_m_s = 0``:
the team arriving as the paper's forces alone place it (core/arrival.py).

    python benchmarks/large_team.py [--sizes 32 64] [--seeds 0-2] [--workers 2] [--without]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

import msgspec
from sim_speed import big_fire_mission

from fmon.sim.engine import Engine


def one(case: tuple[int, int, float, bool]) -> dict[str, object]:
    n, seed, duration, sectors = case
    m, world = big_fire_mission(n, seed)
    if not sectors:
        m = msgspec.structs.replace(
            m, formation=msgspec.structs.replace(m.formation, arrival_speed_m_s=0.0)
        )
    r = Engine(m, seed=seed, duration_s=duration, world=world).run()
    f, s = r.final, r.stats
    return {"uavs": n, "seed": seed, "sectors": sectors,
            "va_coverage": round(f["va_coverage"], 3),
            "uav_coverage": round(f["uav_coverage"], 3),
            "efficiency": round(f["uav_coverage_efficiency"], 3),
            "conflicts": int(f["conflicts"]), "collisions": int(f["collisions"]),
            "outside_area_s": s["outside_area_s"], "uav_over_fire_s": s["uav_over_fire_s"],
            "wall_s": round(r.wall_seconds, 1)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="*", default=[32, 64])
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--duration", type=float, default=1200.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--without", action="store_true",
        help="also fly each run without arrival sectors (the paper's forces on arrival)",
    )  # fmt: skip
    args = parser.parse_args()
    lo, _, hi = args.seeds.partition("-")
    ways = (True, False) if args.without else (True,)
    cases = [(n, s, args.duration, w) for n in args.sizes for w in ways
             for s in range(int(lo), int(hi or lo) + 1)]  # fmt: skip
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, cases))
    for r in rows:
        way = "sectors" if r["sectors"] else "without"
        print(f"{r['uavs']:3d} UAVs {way} seed {r['seed']}: VA {r['va_coverage']:.3f}, UAV "
              f"{r['uav_coverage']:.3f}, efficiency {r['efficiency']:.3f}, conflicts "
              f"{r['conflicts']}, collisions {r['collisions']}, outside "
              f"{r['outside_area_s']:.0f} s, over fire {r['uav_over_fire_s']:.0f} s "
              f"(wall {r['wall_s']} s)")  # fmt: skip
    print(json.dumps({"runs": rows}))


if __name__ == "__main__":
    main()
