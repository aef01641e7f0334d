"""What an orphaned plane costs the team: a UAV's agent dies and its autopilot flies on.

Runs the offline engine with UAV ``--uav`` lost at ``--at`` s on each mission and seed, for
each ``--lost-plane`` behaviour side by side: ``hold`` (PX4's Hold where it was, in the
formation's layer, unseen by the team), ``return`` (fmon's failsafe: home, above the
formation, ``fmon/core/failsafe.py``) and ``vanish`` (the plane is gone: the reference).
Collisions are judged in three dimensions. ``--silent on,off`` flies each case with the
team keeping the silent peer as an obstacle (``[guidance] silent_obstacles``, the default)
and without. Prints a table of collision onsets per seed, conflicts and the final VA
coverage; the last line is one JSON object.

    python benchmarks/lost_plane.py [--missions exp2_1,exp3_1] [--seeds 0-5] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

import msgspec

from fmon import mission
from fmon.sim.engine import Engine


def one(case: tuple[str, int, str, int, float, bool]) -> dict[str, object]:
    name, seed, plane, uav, at, silent = case
    m = mission.load(name)
    m = msgspec.structs.replace(
        m, guidance=msgspec.structs.replace(m.guidance, silent_obstacles=silent)
    )
    r = Engine(m, seed=seed, lost={uav: at}, lost_plane=plane).run()
    return {"mission": name, "seed": seed, "plane": plane, "silent": silent,
            "collisions": int(r.final["collisions"]), "conflicts": int(r.final["conflicts"]),
            "va_coverage": round(r.final["va_coverage"], 4),
            "min_separation_m": round(float(r.stats["min_separation_m"]), 1)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", default="exp2_1,exp3_1")
    parser.add_argument("--seeds", default="0-5")
    parser.add_argument("--uav", type=int, default=3)
    parser.add_argument("--at", type=float, default=600.0)
    parser.add_argument("--planes", default="hold,return,vanish")
    parser.add_argument("--silent", default="on", help="on, off or on,off")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    lo, _, hi = args.seeds.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    cases = [(name, s, p, args.uav, args.at, silent == "on")
             for name in args.missions.split(",") for p in args.planes.split(",")
             for silent in args.silent.split(",") for s in seeds]  # fmt: skip
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, cases))
    table: dict[str, dict[str, list]] = {}
    for r in rows:
        label = f"{r['plane']}{'' if r['silent'] else ' (no silent obstacle)'}"
        table.setdefault(r["mission"], {}).setdefault(label, []).append(r)
    for name, planes in table.items():
        for plane, rs in planes.items():
            onsets = "/".join(str(r["collisions"]) for r in rs)
            conflicts = "/".join(str(r["conflicts"]) for r in rs)
            cov = " ".join(f"{r['va_coverage']:.3f}" for r in rs)
            print(f"{name} {plane:28s} collision onsets {onsets:18s} conflicts {conflicts:24s} "
                  f"VA coverage {cov}")  # fmt: skip
    totals = {f"{name}/{plane}": sum(r["collisions"] for r in rs)
              for name, planes in table.items() for plane, rs in planes.items()}  # fmt: skip
    print(json.dumps({"uav": args.uav, "at_s": args.at, "seeds": seeds,
                      "collision_onsets_total": totals, "runs": rows}))  # fmt: skip


if __name__ == "__main__":
    main()
