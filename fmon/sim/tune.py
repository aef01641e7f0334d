"""Tuning the formation constants with the paper's GA (sec. 5.2.6).

Fitness of a chromosome: the mean over random scenarios of its virtual-agent coverage, the
VAs alone on a growing fire (no planes, as the paper's fitness does), minus a large penalty
for VA-steps inside the (paper's) augmentation map, where a loitering UAV would be over
fire. Half the scenarios are 50 x 50 cells unrolled 250 placement steps, half 100 x 100
cells unrolled 500 steps. The score of a scenario is its VA coverage averaged over the
last tenth of the unroll (the paper's observation that short unrolls favour constants that
freeze VAs early suggests the end state is what counts).

Scenario geometry (our choice; the paper gives grid sizes only): the UAV constants of the
bundled experiments (r_l 150 m, r_cov 302.8 m, d_mon 350 m, vel_max 25 m/s) on cells of
60 m (50 x 50, 3 km) or 40 m (100 x 100, 4 km), so the constants are tuned at the scale
they fly at; fires of 0.04 to 0.34 km^2 (table 2's range), grown from a random ignition
with a fast cellular automaton for ragged shapes, then spreading during the unroll at the
missions' rates (p_spread 0.01-0.025, 190 updates per 1200 s); 4 or 8 VAs starting from a
random corner.

All chromosomes of a generation are evaluated at once on each scenario (the placement
functions take a batch axis); scenarios go to worker processes. Every generation ends with
an atomic JSON checkpoint holding the population and the generator state, so a resumed run
is bit-identical to an uninterrupted one.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import functools
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from fmon import mission as mission_mod
from fmon.core import fire_spread, metrics, placement
from fmon.core.fire_map import FireMaps
from fmon.core.grid import Grid
from fmon.core.kernels import MapRadii
from fmon.sim import ga
from fmon.sim import pool as pool_mod

PENALTY = 10.0  #: fitness lost per unit of the share of VA-steps inside the augmentation map
KINDS = {"small": (50, 60.0, 250), "large": (100, 40.0, 500)}  # cells, cell_m, steps
CHECKPOINT_FORMAT = 1


@dataclass(frozen=True)
class Scenario:
    """A growing fire and the radii of the maps the VAs place on and are scored on.

    The fire spreads during the unroll (``growth[step]`` are the cells that catch fire at
    that placement step), so constants that let the fire overtake VAs are penalised; with a
    static fire the GA learned to switch the fire repulsion off (c4 -> 0.06) and its VAs
    then sat inside the augmentation map for most of the real missions.
    """

    grid: Grid
    fire: npt.NDArray[np.bool_]  #: the fire when the unroll starts
    growth: dict[int, npt.NDArray[np.int64]]
    own: MapRadii  #: placement maps (the UAVs' widened augmentation)
    paper: MapRadii  #: the paper's maps, for the score and the penalty
    start: npt.NDArray[np.float64]  #: (N, 2) initial VA positions
    steps: int
    r_cov_m: float
    vel_max: float
    lattice_d_m: float
    dt: float


def _base() -> mission_mod.Mission:
    return mission_mod.load("exp2_1")


@functools.lru_cache(maxsize=64)
def make_scenario(seed: int, kind: str) -> Scenario:
    """The scenario of a seed and kind ("small" or "large"): deterministic."""
    cells, cell_m, steps = KINDS[kind]
    rng = np.random.default_rng(seed)
    m = _base()
    grid = Grid(cells, cells, cell_m)
    target = int(rng.uniform(4e4, 3.4e5) / cell_m**2)
    world = fire_spread.FireWorld(
        grid, fire_spread.uniform_probabilities(0.3, 0.5), 2, rng,
    )  # fmt: skip
    r0, c0 = (int(v) for v in rng.integers(cells * 2 // 5, cells * 3 // 5, 2))
    for _ in range(50):  # relight until it reaches the size (a fast fire rarely dies)
        world.ignite(r0, c0)
        try:
            world.grow_to(target, max_steps=5000)
            break
        except RuntimeError:
            continue
    n = 4 if rng.random() < 0.5 else 8
    corner = rng.integers(0, 2, 2) * (grid.width_m - 400.0) + 200.0
    centre = np.array(grid.centre_m)
    heading = math.atan2(*(centre - corner)[::-1])
    across = np.array([-math.sin(heading), math.cos(heading)])
    line = corner + (np.arange(n) - (n - 1) / 2)[:, None] * 100.0 * across
    start = placement.init_va(line, np.full(n, heading), m.uav.loiter_radius_m)
    paper = MapRadii.from_metres(cell_m, m.uav.loiter_radius_m, m.monitoring.distance_m, m.r_cov_m)
    own = MapRadii.from_metres(
        cell_m, m.uav.loiter_radius_m, m.monitoring.distance_m, m.r_cov_m,
        m.formation.fire_margin_m,
    )  # fmt: skip
    fire = world.on_fire.copy()
    d = placement.adaptive_lattice_distance(
        placement.lattice_distance(m.r_cov_m), FireMaps(grid, own, fire).augmentation_cells,
        cell_m, n,
    )  # fmt: skip
    # From here the fire spreads as in the missions (their law, exp1-exp3 rates), one update
    # every 190/1200 s of placement steps.
    law = dataclasses.replace(m.spread_law, p_spread=rng.uniform(0.01, 0.025))
    spread = fire_spread.world_of(grid, law, rng, world.state.copy())
    every = 1200.0 / 190.0 / m.formation.step_s
    growth = {round(u * every): spread.step() for u in range(1, int(steps / every) + 1)}
    return Scenario(
        grid, fire, growth, own, paper, start, steps, m.r_cov_m, m.uav.vel_max_m_s, d,
        m.formation.step_s,
    )  # fmt: skip


def score(population: ga.Population, seed: int, kind: str) -> npt.NDArray[np.float64]:
    """Fitness of every chromosome on one scenario, shape (P,)."""
    s = make_scenario(seed, kind)
    known = FireMaps(s.grid, s.own, s.fire, priority=False, va_counts=True)
    truth = FireMaps(s.grid, s.paper, s.fire)
    area = metrics.LiveArea(s.grid, truth)
    p, n = len(population), len(s.start)
    q = np.broadcast_to(s.start, (p, n, 2)).copy()
    velocity = np.zeros_like(q)
    linked = np.ones((n, n), dtype=bool)
    rules = placement.PlacementRules(s.lattice_d_m, s.vel_max, s.dt)
    tail = max(1, s.steps // 10)
    coverage = np.zeros(p)
    inside = np.zeros(p)
    for step in range(s.steps):
        if step in s.growth:
            known.apply(s.growth[step])
            truth.apply(s.growth[step])
        centre = np.broadcast_to(np.array(known.centre_m()), q.shape)
        q, velocity, _ = placement.place(
            q, centre, known.within_va_reach(q), linked, population, rules, known, velocity
        )
        inside += truth.in_augmentation(q).mean(axis=-1)
        if step >= s.steps - tail:
            coverage += area.area.share(area.area.within(q, s.r_cov_m))
    return coverage / tail - PENALTY * inside / s.steps


def scenario_plan(seed: int, count: int, held_out: bool = False) -> list[tuple[int, str]]:
    """Scenario (seed, kind) pairs: half small, half large; held-out ones never overlap."""
    offset = 500_000 if held_out else 0
    return [(seed * 1000 + offset + i, "small" if i % 2 == 0 else "large") for i in range(count)]


def evaluate(
    population: ga.Population, plan: list[tuple[int, str]], pool: cf.Executor | None
) -> npt.NDArray[np.float64]:
    """Mean fitness over the plan's scenarios, in the pool's workers if there is one."""
    if pool is None:
        scores = [score(population, s, kind) for s, kind in plan]
    else:
        try:
            scores = list(pool.map(score, [population] * len(plan), *zip(*plan, strict=True)))
        except Exception as err:  # a worker's failure, whatever it was: one line
            raise pool_mod.RunError.of("a GA scenario", err) from err
    return np.mean(scores, axis=0)


@dataclass
class Run:
    """The state of a tuning run: what the checkpoint holds."""

    seed: int
    population_size: int
    generations: int
    scenarios: int
    generation: int
    population: ga.Population
    rng_state: dict
    history: list[dict[str, float]]

    @classmethod
    def start(cls, seed: int, population_size: int, generations: int, scenarios: int) -> Run:
        rng = np.random.default_rng(seed)
        pop = ga.random_population(rng, population_size)
        return cls(seed, population_size, generations, scenarios, 0, pop,
                   rng.bit_generator.state, [])  # fmt: skip

    def save(self, path: Path) -> None:
        """Atomic JSON checkpoint: a crash mid-write leaves the previous one whole."""
        body = {
            "format": CHECKPOINT_FORMAT, "seed": self.seed,
            "population_size": self.population_size, "generations": self.generations,
            "scenarios": self.scenarios, "generation": self.generation,
            "population": self.population.tolist(), "rng": self.rng_state,
            "history": self.history,
        }  # fmt: skip
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(body))
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> Run:
        try:
            body = json.loads(path.read_text())
            if body.get("format") != CHECKPOINT_FORMAT:
                raise ValueError(f"unknown checkpoint format {body.get('format')!r}")
            pop = np.array(body["population"], dtype=np.float64)
            if pop.ndim != 2 or pop.shape[1] != len(ga.GENES):
                raise ValueError("population has the wrong shape")
            return cls(int(body["seed"]), int(body["population_size"]),
                       int(body["generations"]), int(body["scenarios"]),
                       int(body["generation"]), pop, body["rng"],
                       list(body["history"]))  # fmt: skip
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ValueError(f"{path}: not a usable tuning checkpoint: {err}") from None


def tune(
    run: Run, checkpoint: Path | None, workers: int,
    progress: Callable[[dict[str, float]], None] | None = None, cluster: str | None = None,
) -> tuple[Run, npt.NDArray[np.float64]]:  # fmt: skip
    """Run (or continue) the GA to its last generation; return the run and the best genes.

    Each generation: evaluate (inline for one worker and no cluster, else in ``workers``
    processes or on the Dask cluster: ``sim/pool.py``), record best and mean, breed (not
    after the last), checkpoint.
    """
    if cluster is None and workers <= 1:
        return _tune(run, checkpoint, None, progress)
    with pool_mod.executor(workers, cluster) as pool:
        return _tune(run, checkpoint, pool, progress)


def _tune(
    run: Run, checkpoint: Path | None, pool: cf.Executor | None,
    progress: Callable[[dict[str, float]], None] | None,
) -> tuple[Run, npt.NDArray[np.float64]]:  # fmt: skip
    plan = scenario_plan(run.seed, run.scenarios)
    rng = np.random.default_rng()
    rng.bit_generator.state = run.rng_state
    fitness = evaluate(run.population, plan, pool)
    while True:
        best = int(np.argmax(fitness))
        record = {
            "generation": run.generation, "best": float(fitness[best]),
            "mean": float(fitness.mean()), "genes": run.population[best].tolist(),
        }  # fmt: skip
        if len(run.history) <= run.generation:
            run.history.append(record)
        if progress:
            progress(record)
        if run.generation + 1 >= run.generations:
            if checkpoint is not None:
                run.save(checkpoint)
            return run, run.population[best].copy()
        run.population = ga.next_generation(run.population, fitness, rng)
        run.generation += 1
        run.rng_state = rng.bit_generator.state
        if checkpoint is not None:
            run.save(checkpoint)
        fitness = evaluate(run.population, plan, pool)


def held_out_fitness(genes: npt.NDArray[np.float64], seed: int, scenarios: int) -> float:
    """Fitness of one chromosome on scenarios that training never saw."""
    return float(evaluate(genes[None, :], scenario_plan(seed, scenarios, held_out=True), None)[0])


def constants_toml(genes: npt.NDArray[np.float64], note: str) -> str:
    """A ``[formation]`` table a mission can hold (or point at)."""
    lines = [f"# {line}" for line in note.splitlines()]
    lines.append("[formation]")
    lines += [f"{g} = {float(v):.6g}" for g, v in zip(ga.GENES, genes, strict=True)]
    return "\n".join(lines) + "\n"
