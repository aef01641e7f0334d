"""Fires at the edge and in the corner of the operation area: how long UAVs fly outside it,
with the VAs kept inside (``[formation] keep_inside``, the default) and without.

exp2_1's team and fire, the ignition moved to ``edge`` (east edge, 400 m in) or ``corner``
(north-east corner, 500 m in each way); seeds ``--seeds``. Prints per case the seconds any
UAV was outside the area, over true fire, any VA in the true augmentation map, and the final
VA coverage; the last line is one JSON object.

    python benchmarks/edge_fire.py [--seeds 0-2] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

import msgspec

from fmon import mission
from fmon.sim.engine import Engine

PLACES = {"edge": (4600.0, 2500.0), "corner": (4500.0, 4500.0)}


def one(case: tuple[str, bool, int]) -> dict[str, object]:
    place, inside, seed = case
    m = mission.load("exp2_1")
    e, n = PLACES[place]
    m = msgspec.structs.replace(
        m, fire=msgspec.structs.replace(m.fire, ignition_east_m=e, ignition_north_m=n),
        formation=msgspec.structs.replace(m.formation, keep_inside=inside),
    )  # fmt: skip
    r = Engine(m, seed=seed).run()
    s = r.stats
    return {"place": place, "keep_inside": inside, "seed": seed,
            "outside_area_s": s["outside_area_s"], "uav_over_fire_s": s["uav_over_fire_s"],
            "va_in_augmentation_s": s["va_in_augmentation_s"],
            "va_coverage": round(r.final["va_coverage"], 3),
            "collisions": int(r.final["collisions"])}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    lo, _, hi = args.seeds.partition("-")
    seeds = range(int(lo), int(hi or lo) + 1)
    cases = [(p, k, s) for p in PLACES for k in (True, False) for s in seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, cases))
    for r in rows:
        print(f"{r['place']:6} keep_inside {r['keep_inside']!s:5} seed {r['seed']}: outside "
              f"{r['outside_area_s']:5.0f} s, over fire {r['uav_over_fire_s']:4.0f} s, VA in "
              f"aug. {r['va_in_augmentation_s']:4.0f} s, VA coverage {r['va_coverage']:.3f}, "
              f"collisions {r['collisions']}")  # fmt: skip
    print(json.dumps({"runs": rows}))


if __name__ == "__main__":
    main()
