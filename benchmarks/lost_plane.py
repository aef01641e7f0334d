"""What an orphaned plane costs the team: a UAV's agent dies and its autopilot flies on.

Runs the offline engine with UAV ``--uav`` lost at ``--at`` s on each mission and seed, for
each ``--lost-plane`` behaviour side by side: ``hold`` (PX4's Hold where it was, in the
formation's layer, unseen by the team), ``return`` (fmon's failsafe: home, above the
formation, ``fmon/core/failsafe.py``) and ``vanish`` (the plane is gone: the reference).
Collisions are judged in three dimensions. Prints a table of collision onsets per seed and
the final VA coverage; the last line is one JSON object.

    python benchmarks/lost_plane.py [--missions exp2_1,exp3_1] [--seeds 0-5] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

from fmon import mission
from fmon.sim.engine import Engine


def one(case: tuple[str, int, str, int, float]) -> dict[str, object]:
    name, seed, plane, uav, at = case
    m = mission.load(name)
    r = Engine(m, seed=seed, lost={uav: at}, lost_plane=plane).run()
    return {"mission": name, "seed": seed, "plane": plane,
            "collisions": int(r.final["collisions"]),
            "va_coverage": round(r.final["va_coverage"], 4),
            "min_separation_m": round(float(r.stats["min_separation_m"]), 1)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", default="exp2_1,exp3_1")
    parser.add_argument("--seeds", default="0-5")
    parser.add_argument("--uav", type=int, default=3)
    parser.add_argument("--at", type=float, default=600.0)
    parser.add_argument("--planes", default="hold,return,vanish")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    lo, _, hi = args.seeds.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    cases = [(name, s, p, args.uav, args.at) for name in args.missions.split(",")
             for p in args.planes.split(",") for s in seeds]  # fmt: skip
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, cases))
    table: dict[str, dict[str, list]] = {}
    for r in rows:
        table.setdefault(r["mission"], {}).setdefault(r["plane"], []).append(r)
    for name, planes in table.items():
        for plane, rs in planes.items():
            onsets = "/".join(str(r["collisions"]) for r in rs)
            cov = " ".join(f"{r['va_coverage']:.3f}" for r in rs)
            print(f"{name} {plane:7s} collision onsets {onsets:18s} VA coverage {cov}")
    totals = {f"{name}/{plane}": sum(r["collisions"] for r in rs)
              for name, planes in table.items() for plane, rs in planes.items()}  # fmt: skip
    print(json.dumps({"uav": args.uav, "at_s": args.at, "seeds": seeds,
                      "collision_onsets_total": totals, "runs": rows}))  # fmt: skip


if __name__ == "__main__":
    main()
