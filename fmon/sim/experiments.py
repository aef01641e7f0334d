"""The paper's experiments (table 2) with repetitions: tables and figures like figs. 8-12.

Each experiment runs ``reps`` times with seeds 0..reps-1 on the offline engine, in worker
processes. The summary holds, per experiment, the mean (and spread) over repetitions of the
final and of the time-averaged metrics; the curves are the per-second means.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmon import mission as mission_mod
from fmon.core.run_result import METRIC_NAMES
from fmon.sim.engine import Engine

EXPERIMENTS = ("exp1", "exp2", "exp2_1", "exp3", "exp3_1", "exp4", "exp5")


@dataclass(frozen=True)
class RunSummary:
    experiment: str
    seed: int
    final: dict[str, float]
    averaged: dict[str, float]
    stats: dict[str, float]
    series: list[dict[str, float]]
    wall_seconds: float


def run_one(
    experiment: str, seed: int, duration_s: float | None = None, paper: bool = False
) -> RunSummary:
    """One repetition of an experiment, in fmon's profile or the paper's."""
    m = mission_mod.load(experiment)
    if paper:
        m = mission_mod.paper_profile(m)
    r = Engine(m, seed=seed, duration_s=duration_s).run()
    return RunSummary(experiment, seed, r.final, r.averaged(), r.stats, r.series, r.wall_seconds)


def run_all(
    experiments: tuple[str, ...], reps: int, workers: int, duration_s: float | None = None,
    progress: Callable[[RunSummary], None] | None = None, paper: bool = False,
) -> list[RunSummary]:  # fmt: skip
    """Every experiment x repetition, in ``workers`` processes; results in a stable order."""
    jobs = [(e, s) for e in experiments for s in range(reps)]
    out: dict[tuple[str, int], RunSummary] = {}
    with cf.ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(run_one, e, s, duration_s, paper): (e, s) for e, s in jobs}
        for fut in cf.as_completed(futures):
            res = fut.result()
            out[futures[fut]] = res
            if progress:
                progress(res)
    return [out[j] for j in jobs]


def mean_curves(runs: list[RunSummary]) -> dict[str, list[dict[str, float]]]:
    """Per experiment, the per-second mean of every metric over its repetitions."""
    curves: dict[str, list[dict[str, float]]] = {}
    for exp in dict.fromkeys(r.experiment for r in runs):
        group = [r.series for r in runs if r.experiment == exp]
        length = min(len(s) for s in group)
        curves[exp] = [
            {k: float(np.mean([s[i][k] for s in group])) for k in group[0][0]}
            for i in range(length)
        ]
    return curves


def summary_rows(runs: list[RunSummary]) -> list[dict[str, float | str]]:
    """One row per experiment: mean and std of final and averaged metrics, safety stats."""
    rows: list[dict[str, float | str]] = []
    stats = list(dict.fromkeys(k for r in runs for k in r.stats))  # every row: every column
    for exp in dict.fromkeys(r.experiment for r in runs):
        group = [r for r in runs if r.experiment == exp]
        row: dict[str, float | str] = {"experiment": exp, "reps": len(group)}
        for k in METRIC_NAMES:
            finals = [r.final[k] for r in group]
            row[f"final_{k}"] = float(np.mean(finals))
            row[f"final_{k}_std"] = float(np.std(finals))
            row[f"mean_{k}"] = float(np.mean([r.averaged[k] for r in group]))
        for k in stats:
            have = [r.stats[k] for r in group if k in r.stats]
            if not have:  # e.g. a flight phase no run of this experiment flew
                row[k] = math.nan
            elif k.startswith("min_airspeed_"):  # the lowest of the runs, not a mean
                row[k] = float(min(have))
            else:
                row[k] = float(np.mean(have))
        conflicts = sum(r.final["conflicts"] for r in group)
        row["collisions_per_conflict"] = (
            sum(r.final["collisions"] for r in group) / conflicts if conflicts else 0.0
        )
        rows.append(row)
    return rows


def write_csv(rows: list[dict[str, float | str]], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


PAPER_FINAL_VA = {"exp1": "~1.0", "exp2": "<=0.67", "exp2_1": "~1.0", "exp3": "<=0.83",
                  "exp3_1": "~1.0", "exp4": "~1.0", "exp5": "~1.0"}  # fmt: skip


def markdown(rows: list[dict[str, float | str]]) -> str:
    """The summary as a Markdown table (final values, mean over repetitions)."""
    head = ("| experiment | reps | VA cov. (paper) | UAV cov. | efficiency | conflicts | "
            "collisions | inaccuracy (cells) | UAV over fire (s) |")  # fmt: skip
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        exp = str(r["experiment"])
        lines.append(
            f"| {exp} | {r['reps']} | {r['final_va_coverage']:.3f} "
            f"(+-{r['final_va_coverage_std']:.3f}; {PAPER_FINAL_VA.get(exp, '')}) | "
            f"{r['final_uav_coverage']:.3f} | {r['final_uav_coverage_efficiency']:.3f} | "
            f"{r['final_conflicts']:.1f} | {r['final_collisions']:.1f} | "
            f"{r['final_fire_inaccuracy']:.1f} | {r.get('uav_over_fire_s', 0.0):.1f} |"
        )
    return "\n".join(lines) + "\n"
