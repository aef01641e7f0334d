"""The paper's experiments (table 2) with repetitions: tables and figures like figs. 8-12.

Each experiment runs ``reps`` times with seeds 0..reps-1 on the offline engine, in worker
processes or on a Dask cluster (``sim/pool.py``). The summary holds, per experiment, the
mean (and spread) over repetitions of the final and of the time-averaged metrics; the
curves are the per-second means; ``runs.csv`` has every run.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from fmon import mission as mission_mod
from fmon.core.run_result import METRIC_NAMES, RunResult
from fmon.sim import pool as pool_mod
from fmon.sim.engine import Engine

EXPERIMENTS = ("exp1", "exp2", "exp2_1", "exp3", "exp3_1", "exp4", "exp5")


@dataclass(frozen=True)
class RunSummary:
    experiment: str
    seed: int
    final: dict[str, float]
    averaged: dict[str, float]
    stats: dict[str, float]
    #: (seconds, columns) per-second rows as one float array: a thousand-seed sweep holds
    #: every run's curve (``mean_curves``) in a tenth of what a list of dicts takes
    series: npt.NDArray[np.float64]
    wall_seconds: float
    columns: tuple[str, ...] = ()

    @classmethod
    def of(cls, experiment: str, seed: int, r: RunResult) -> RunSummary:
        columns = tuple(r.series[0]) if r.series else ()
        rows = np.array([[row[k] for k in columns] for row in r.series], dtype=np.float64)
        return cls(experiment, seed, r.final, r.averaged(), r.stats,
                   rows.reshape(len(r.series), len(columns)), r.wall_seconds, columns)  # fmt: skip


def run_one(
    experiment: str, seed: int, duration_s: float | None = None, paper: bool = False
) -> RunSummary:
    """One repetition of an experiment, in fmon's profile or the paper's."""
    m = mission_mod.load(experiment)
    if paper:
        m = mission_mod.paper_profile(m)
    return RunSummary.of(experiment, seed, Engine(m, seed=seed, duration_s=duration_s).run())


def run_all(
    experiments: tuple[str, ...], reps: int, workers: int, duration_s: float | None = None,
    progress: Callable[[RunSummary], None] | None = None, paper: bool = False,
    cluster: str | None = None,
) -> list[RunSummary]:  # fmt: skip
    """Every experiment x repetition, in ``workers`` processes or on a Dask cluster
    (``sim/pool.py``); results in a stable order whichever finishes first."""
    jobs = [(e, s) for e in experiments for s in range(reps)]
    out: dict[tuple[str, int], RunSummary] = {}
    with pool_mod.executor(workers, cluster) as pool:
        futures = {pool.submit(run_one, e, s, duration_s, paper): (e, s) for e, s in jobs}
        for fut in cf.as_completed(futures):
            try:
                res = fut.result()
            except Exception as err:  # a worker's failure, whatever it was: one line
                e, s = futures[fut]
                raise pool_mod.RunError.of(f"{e} seed {s}", err) from err
            out[futures[fut]] = res
            if progress:
                progress(res)
    return [out[j] for j in jobs]


def mean_curves(runs: list[RunSummary]) -> dict[str, list[dict[str, float]]]:
    """Per experiment, the per-second mean of every metric over its repetitions."""
    curves: dict[str, list[dict[str, float]]] = {}
    for exp in dict.fromkeys(r.experiment for r in runs):
        group = [r for r in runs if r.experiment == exp]
        length = min(len(r.series) for r in group)
        mean = np.mean([r.series[:length] for r in group], axis=0)
        columns = group[0].columns
        curves[exp] = [dict(zip(columns, map(float, row), strict=True)) for row in mean]
    return curves


def write_runs_csv(runs: list[RunSummary], path: Path) -> Path:
    """One row per run (experiment, seed, final metrics, stats, wall seconds): the whole
    distribution of a sweep, where ``summary_rows`` keeps mean and spread."""
    stats = list(dict.fromkeys(k for r in runs for k in r.stats))
    rows = [{"experiment": r.experiment, "seed": r.seed,
             **{f"final_{k}": r.final[k] for k in METRIC_NAMES},
             **{k: r.stats.get(k, math.nan) for k in stats},
             "wall_seconds": round(r.wall_seconds, 3)} for r in runs]  # fmt: skip
    return write_csv(rows, path)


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
