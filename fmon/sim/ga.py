"""The genetic algorithm of the paper's sec. 5.2.6, as a small numpy implementation.

A chromosome is the eight formation constants ``{c1, c2, c3, c4, c5, e3, t1, t2}``, each in
the open interval (0, 20). Each generation keeps the fittest 10% unchanged (elitism) and
breeds the rest from the fittest 50%: two distinct parents drawn uniformly, uniform
crossover (each gene from either parent with probability 1/2), then every gene mutates
with probability 0.1 by a step drawn uniformly from (-1, 1), clipped back into the bounds.

Why not a library: DEAP or PyGAD would need their selection and variation operators
configured to exactly these rules and their RNG plumbed for bit-identical resumes; the
rules fit in forty lines over one ``numpy.random.Generator`` that the checkpoint carries.
Pure: numpy only.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

GENES = ("c1", "c2", "c3", "c4", "c5", "e3", "t1", "t2")
LOW, HIGH = 0.0, 20.0  #: the open bounds of every gene
EDGE = 1e-3  #: how close to a bound a gene may come

Population = npt.NDArray[np.float64]  # (P, 8)


def random_population(rng: np.random.Generator, size: int) -> Population:
    return rng.uniform(LOW + EDGE, HIGH - EDGE, (size, len(GENES)))


def next_generation(
    population: Population,
    fitness: npt.NDArray[np.float64],
    rng: np.random.Generator,
    elite: float = 0.1,
    parents: float = 0.5,
    p_mutation: float = 0.1,
    step: float = 1.0,
) -> Population:
    """Elitism, uniform crossover among the fittest, uniform mutation (sec. 5.2.6)."""
    size, genes = population.shape
    order = np.argsort(-fitness, kind="stable")
    n_elite = max(1, math.ceil(elite * size))
    pool = population[order[: max(2, math.ceil(parents * size))]]
    n_children = size - n_elite
    pick = np.stack([rng.choice(len(pool), 2, replace=False) for _ in range(n_children)])
    mask = rng.random((n_children, genes)) < 0.5
    children = np.where(mask, pool[pick[:, 0]], pool[pick[:, 1]])
    mutate = rng.random((n_children, genes)) < p_mutation
    children = children + mutate * rng.uniform(-step, step, (n_children, genes))
    children = np.clip(children, LOW + EDGE, HIGH - EDGE)
    return np.concatenate([population[order[:n_elite]], children])
