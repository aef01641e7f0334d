"""Fire sizes of every bundled experiment against table 2, over several seeds.

Grows each mission's fire from its ignition to the initial size, runs the mission's fire
updates (190 in 20 minutes) and prints initial and final sizes per seed and their mean next
to the paper's figure. The last line is one JSON object.

    python benchmarks/fire_growth.py [--seeds 3]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from fmon import mission
from fmon.core import fire_spread

PAPER_FINAL = {"exp1": 800, "exp2": 3400, "exp2_1": 3400, "exp3": 3050, "exp3_1": 3050,
               "exp4": 3400, "exp5": 3400}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    out = {}
    for name, paper in PAPER_FINAL.items():
        m = mission.load(name)
        t0 = time.perf_counter()
        initial, final = [], []
        for seed in range(args.seeds):
            world = fire_spread.initial_fire(m.grid, m.fire_start, np.random.default_rng(seed))
            initial.append(world.fire_cells)
            for _ in range(m.mission.fire_updates):
                world.step()
            final.append(world.fire_cells)
        mean = float(np.mean(final))
        err = mean / paper - 1.0
        out[name] = {"initial": float(np.mean(initial)), "final": mean, "paper_final": paper,
                     "error": round(err, 4)}  # fmt: skip
        print(f"{name:7s} initial {np.mean(initial):6.0f} (paper ~{m.fire.initial_cells})  "
              f"final {mean:6.0f} (paper ~{paper})  {err:+.1%}  seeds {final}  "
              f"{time.perf_counter() - t0:.1f} s")  # fmt: skip
    out["within_15pct"] = all(abs(v["error"]) <= 0.15 for v in out.values())
    print(json.dumps(out))


if __name__ == "__main__":
    main()
