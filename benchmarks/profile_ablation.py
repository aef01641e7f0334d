"""The paper profile with one of fmon's beyond-the-paper options back on at a time.

For each experiment and each option of ``fmon.mission.PAPER``: the final VA coverage and the
seconds per run with a VA in the true augmentation map and with a UAV over true fire, on
the offline engine. The last line is one JSON object.

    python benchmarks/profile_ablation.py [--experiments exp2_1 exp3] [--seed 0] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

import msgspec

from fmon import mission
from fmon.sim.engine import Engine


def _defaults() -> dict[tuple[str, str], object]:
    """(section, key) -> fmon's default, for every option the paper profile switches."""
    ours = mission.load("small")
    return {
        (section, key): getattr(getattr(ours, section), key)
        for section, values in mission.PAPER.items() if section != "mission"
        for key in values
    }  # fmt: skip


def run(name: str, option: tuple[str, str] | None, seed: int) -> dict[str, object]:
    m = mission.paper_profile(mission.load(name))
    if option is not None:
        section, key = option
        value = _defaults()[option]
        m = msgspec.structs.replace(
            m, **{section: msgspec.structs.replace(getattr(m, section), **{key: value})}
        )
    r = Engine(m, seed=seed).run()
    return {
        "experiment": name, "with": "paper" if option is None else f"+{option[1]}",
        "va_coverage": round(r.final["va_coverage"], 3),
        "va_in_augmentation_s": r.stats["va_in_augmentation_s"],
        "uav_over_fire_s": r.stats["uav_over_fire_s"],
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiments", nargs="+", default=["exp2_1", "exp3"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(e, o) for e in args.experiments for o in [None, *_defaults()]]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run, *zip(*jobs, strict=True), [args.seed] * len(jobs)))
    for row in rows:
        print(f"{row['experiment']:8s} {row['with']:20s} VA cov. {row['va_coverage']:.3f}  "
              f"VA in aug. {row['va_in_augmentation_s']:6.0f} s  "
              f"UAV over fire {row['uav_over_fire_s']:6.0f} s")  # fmt: skip
    print(json.dumps({"seed": args.seed, "runs": rows}))


if __name__ == "__main__":
    main()
