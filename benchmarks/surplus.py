"""Teams larger than their fire needs: the surplus in reserve at a stand-off, or all on one
ring (core/standoff.py).

The bundled missions ``--missions`` (default exp2_1 and exp3_1, whose fires hold 8 and 6
VAs at the lattice spacing when they are first known) flown by teams of ``--sizes`` UAVs,
seeds ``--seeds``. Prints per run the final VA and UAV coverage, the final coverage
efficiency, conflicts (all, and after the first five minutes: the arrival), collisions,
seconds over fire, the max age of the fire-edge information and the UAVs in reserve at the
end; the last line is one JSON object.

With ``--without`` each run is flown again with ``[formation] reserve = false``: every VA
on the one ring, as the paper's forces place them.

    python benchmarks/surplus.py [--missions exp2_1 exp3_1] [--sizes 8 12 16 24]
                                 [--seeds 0-2] [--workers 2] [--without]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

import msgspec

from fmon import mission
from fmon.sim.engine import Engine

ARRIVAL_S = 300  #: conflicts after this many seconds count as the formed team's


def one(case: tuple[str, int, int, bool]) -> dict[str, object]:
    name, n, seed, reserve = case
    m = mission.load(name)
    m = msgspec.structs.replace(m, formation=msgspec.structs.replace(m.formation, reserve=reserve))
    e = Engine(m, uavs=n, seed=seed)
    r = e.run()
    f, s = r.final, r.stats
    formed = f["conflicts"] - r.series[ARRIVAL_S]["conflicts"]
    return {"mission": name, "uavs": n, "seed": seed, "reserve": reserve,
            "va_coverage": round(f["va_coverage"], 3),
            "uav_coverage": round(f["uav_coverage"], 3),
            "efficiency": round(f["uav_coverage_efficiency"], 3),
            "conflicts": int(f["conflicts"]), "conflicts_formed": int(formed),
            "collisions": int(f["collisions"]), "uav_over_fire_s": s["uav_over_fire_s"],
            "edge_age_max_s": round(s["edge_age_max_s"]),
            "in_reserve": sum(b.reserve is not None for b in e.brains),
            "wall_s": round(r.wall_seconds, 1)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", nargs="*", default=["exp2_1", "exp3_1"])
    parser.add_argument("--sizes", type=int, nargs="*", default=[8, 12, 16, 24])
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--without", action="store_true", help="also fly each run with every VA on one ring"
    )  # fmt: skip
    args = parser.parse_args()
    lo, _, hi = args.seeds.partition("-")
    ways = (True, False) if args.without else (True,)
    cases = [(name, n, s, w) for name in args.missions for n in args.sizes for w in ways
             for s in range(int(lo), int(hi or lo) + 1)]  # fmt: skip
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, cases))
    for r in rows:
        way = "reserve" if r["reserve"] else "one ring"
        print(f"{r['mission']} {r['uavs']:2d} UAVs {way:8s} seed {r['seed']}: VA "
              f"{r['va_coverage']:.3f}, UAV {r['uav_coverage']:.3f}, efficiency "
              f"{r['efficiency']:.3f}, conflicts {r['conflicts']} ({r['conflicts_formed']} "
              f"after {ARRIVAL_S} s), collisions {r['collisions']}, over fire "
              f"{r['uav_over_fire_s']:.0f} s, edge age max {r['edge_age_max_s']} s, in reserve "
              f"{r['in_reserve']} (wall {r['wall_s']} s)")  # fmt: skip
    print(json.dumps({"runs": rows}))


if __name__ == "__main__":
    main()
