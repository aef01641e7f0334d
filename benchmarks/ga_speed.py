"""Wall time of the paper-size GA run (sec. 5.2.6) on this machine.

Population 50, 6 scenarios (3 x 50x50 cells / 250 steps, 3 x 100x100 / 500 steps), 200
generations. Measures ``--generations`` generations (default 12, >= 10) with ``--workers``
processes and extrapolates linearly (every generation costs the same: the same scenarios,
the same population size). Target: <= 15 minutes on a 2-core machine. Also prints the
single-process time per generation, measured in the same run, for the parallel speed-up.
The last line is one JSON object.

    python benchmarks/ga_speed.py [--generations 12] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import time

from fmon.sim import tune

PAPER = {"population": 50, "scenarios": 6, "generations": 200}


def _time(generations: int, workers: int) -> float:
    run = tune.Run.start(0, PAPER["population"], generations, PAPER["scenarios"])
    t0 = time.perf_counter()
    tune.tune(run, None, workers)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=12)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    n = max(10, args.generations)
    for seed, kind in tune.scenario_plan(0, PAPER["scenarios"]):
        tune.make_scenario(seed, kind)  # build once outside the clock
    wall = _time(n, args.workers)
    single = _time(2, 1) / 2
    per_gen = wall / n
    full_min = per_gen * PAPER["generations"] / 60
    print(f"{n} generations, {args.workers} workers: {wall:.1f} s ({per_gen:.2f} s/generation); "
          f"1 worker: {single:.2f} s/generation")  # fmt: skip
    print(f"paper-size run (200 generations): {full_min:.1f} min extrapolated (target 15)")
    print(json.dumps({
        "generations_measured": n, "workers": args.workers,
        "seconds_per_generation": round(per_gen, 3),
        "seconds_per_generation_1_worker": round(single, 3),
        "full_run_minutes": round(full_min, 2), "target_minutes": 15,
        "meets_target": full_min <= 15,
    }))  # fmt: skip


if __name__ == "__main__":
    main()
