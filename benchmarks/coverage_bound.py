"""How much VA coverage each experiment allows at all: the bar the formation is held to.

For each experiment and seed, on the final TRUE fire the offline engine grows (same seed,
same fire world):

- ``reachable``: the priority share of the monitoring area within r_cov of ANY point a VA
  may occupy (outside the augmentation map). No team of any size can beat it: an upper
  bound. Unburned pockets inside a large fire keep it below 1 (fires with
  ``front_burns = false``; the bundled missions' fires hold none).
- ``placed``: the share covered by N discs placed greedily, then improved one disc at a
  time until no move helps, over candidate points outside the augmentation map (every 7th
  cell of the VA-area map; ``--step``), and the same from ``--restarts`` random placements:
  the best found. Achievable by N VAs, so the optimum lies between the two.
- ``unseeable_cells``: cells that caught fire where no camera loitering over any admissible
  VA could see them at that moment (nor later: the augmentation map only grows). A UAV's
  fire map can only learn them in transit, so they bound the fire-representation
  inaccuracy from below for a formed team.

- ``round_bound``: an upper bound, by geometry alone, on what N discs of r_cov can cover
  of the monitoring area of a ROUND fire as large as the experiment's final one
  (``round_fire_bound``; the shape with the smallest monitoring area for its size).
  ``round_placed``: the ``placed`` search on such a fire drawn on the grid, as a check (it
  must not beat the bound; ``tests/test_coverage_bound.py``).

The formation's figure to compare with is the engine's final VA coverage
(``fmon experiments``). The last line is one JSON object.

    python benchmarks/coverage_bound.py [--experiments exp1 exp2_1 ...] [--seeds 0 1 2]
        [--step 7] [--restarts 0] [--round]
"""

from __future__ import annotations

import argparse
import json
import math

import cv2
import numpy as np

from fmon import mission
from fmon.core import fire_spread, metrics
from fmon.core.fire_map import FireMaps
from fmon.core.kernels import NEAR_PRIORITY as NEAR
from fmon.core.kernels import RING_PRIORITY as RING
from fmon.core.kernels import disc_kernel


def grow(m: mission.Mission, seed: int) -> tuple[FireMaps, int]:
    """The true maps at the mission's end, grown as ``Engine`` grows them for ``seed``, and
    how many cells caught fire out of reach of every loitering camera (``unseeable``)."""
    world = fire_spread.initial_fire(m.grid, m.fire_start, np.random.default_rng(seed))
    truth = FireMaps(m.grid, m.map_radii, world.on_fire)
    unseeable = 0
    for _ in range(m.mission.fire_updates):
        new = world.step()
        truth.apply(new)
        if new.size:
            unseeable += int((~reach_mask(m, truth).reshape(-1)[new]).sum())
    return truth, unseeable


def reach_mask(m: mission.Mission, truth: FireMaps) -> np.ndarray:
    """Cells within r_cov of a point a VA may occupy (outside the augmentation map): all a
    camera loitering over a VA can see."""
    kernel = disc_kernel(m.r_cov_m / m.area.cell_m)
    return cv2.dilate((~truth.augmentation).astype(np.uint8), kernel).astype(bool)


def reachable(m: mission.Mission, truth: FireMaps, area: metrics.MonitoringArea) -> float:
    reach = reach_mask(m, truth).reshape(-1)
    return float(area.share(reach[area.ids]))


def placed(
    m: mission.Mission, truth: FireMaps, area: metrics.MonitoringArea, n: int,
    step: int = 7, restarts: int = 0, seed: int = 0,
) -> float:  # fmt: skip
    """The best of: greedy placement then one-disc-at-a-time improvement, and ``restarts``
    random placements improved the same way; candidates every ``step``-th VA-area cell."""
    ids = np.flatnonzero((truth.va_area & ~truth.augmentation).reshape(-1))[::step]
    east, north = m.grid.cell_centre_m(*m.grid.rowcol(ids))
    r2 = m.r_cov_m**2
    cover = np.array([(area.east - e) ** 2 + (area.north - nn) ** 2 <= r2
                      for e, nn in zip(east, north, strict=True)])  # fmt: skip
    weight = area.weight / area.total
    chosen: list[int] = []
    covered = np.zeros(area.ids.size, dtype=bool)
    for _ in range(n):
        k = int(np.argmax(np.einsum("kc,c->k", cover & ~covered, weight)))
        chosen.append(k)
        covered |= cover[k]
    rng = np.random.default_rng(seed)
    starts = [chosen] + [list(rng.choice(len(ids), n, replace=False)) for _ in range(restarts)]
    return max(_improve(cover, weight, start) for start in starts)


def _improve(cover: np.ndarray, weight: np.ndarray, chosen: list[int]) -> float:
    """Move one disc at a time to its best candidate until no move helps; the share."""
    chosen = list(chosen)
    best, improved = -1.0, True
    while improved:
        improved = False
        for i in range(len(chosen)):
            others = np.zeros(cover.shape[1], dtype=bool)
            for j, k in enumerate(chosen):
                if j != i:
                    others |= cover[k]
            values = np.einsum("kc,c->k", cover | others, weight)
            k = int(np.argmax(values))
            if values[k] > best + 1e-9:
                chosen[i], best, improved = k, float(values[k]), True
    return best


def round_fire_bound(
    fire_cells: float, cell_m: float, d_mon_m: float, r_cov_m: float, n: int
) -> float:  # fmt: skip
    """Most of the monitoring area's priority that ``n`` discs of radius ``r_cov_m`` can
    cover around a round fire of ``fire_cells`` cells (continuous geometry).

    Around a fire of radius R0 the area monitored at priority 0.2 reaches R0 + d_mon. A disc
    of radius r covers at most an arc of 2 asin(r / rho) of the circle of radius rho > r
    about the fire's centre, wherever it is put; so for rho > r / sin(pi / n) the ``n``
    discs leave at least 2 pi rho - 2 n rho asin(r / rho) of that circle uncovered.
    Integrating over rho up to R0 + d_mon bounds the uncovered priority from below; the
    total is taken generously (priority 1 over a band 1.5 cells wide at the fire's edge,
    the 0.2 band to R0 + d_mon + cell / 2), so the bound errs high.
    """
    r0 = math.sqrt(fire_cells / math.pi) * cell_m
    outer = r0 + d_mon_m
    edge = 2 * math.pi * (r0 + cell_m) * 1.5 * cell_m
    total = edge * RING + math.pi * ((outer + cell_m / 2) ** 2 - r0**2) * NEAR
    start = r_cov_m / math.sin(math.pi / n)
    if start >= outer:
        return 1.0
    rho = np.linspace(start, outer, 20_001)
    covered = 2 * n * rho * np.arcsin(np.minimum(1.0, r_cov_m / rho))
    gap = np.clip(2 * math.pi * rho - covered, 0.0, None)
    uncovered = float(np.sum((gap[1:] + gap[:-1]) / 2 * np.diff(rho))) * NEAR
    return 1.0 - uncovered / total


def round_fire(m: mission.Mission, fire_cells: float) -> FireMaps:
    """The true maps of a round fire of about ``fire_cells`` cells at the grid's centre."""
    radius_m = math.sqrt(fire_cells / math.pi) * m.grid.cell_m
    return FireMaps(m.grid, m.map_radii, m.grid.disc(radius_m))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiments", nargs="*",
                        default=["exp1", "exp2", "exp3", "exp2_1", "exp3_1"])  # fmt: skip
    parser.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2])
    parser.add_argument("--step", type=int, default=7, help="every STEP-th VA-area cell")
    parser.add_argument("--restarts", type=int, default=0, help="random starts besides greedy")
    parser.add_argument("--round", action="store_true",
                        help="also bound a round fire of the final size")  # fmt: skip
    args = parser.parse_args()
    out: dict[str, dict[str, float]] = {}
    for name in args.experiments:
        m = mission.load(name)
        rows, sizes = [], []
        for seed in args.seeds:
            truth, unseeable = grow(m, seed)
            sizes.append(truth.fire_cells)
            area = metrics.MonitoringArea(m.grid, truth.priority)
            best = placed(m, truth, area, m.team.uavs, args.step, args.restarts)
            rows.append((reachable(m, truth, area), best, unseeable))
            print(f"{name} seed {seed}: {m.team.uavs} UAVs, fire {truth.fire_cells} cells, "
                  f"reachable {rows[-1][0]:.3f}, placed {rows[-1][1]:.3f}, "
                  f"caught fire out of every camera's reach {unseeable}", flush=True)  # fmt: skip
        up, lo, unseen = np.mean(rows, axis=0)
        out[name] = {"reachable": round(float(up), 4), "placed": round(float(lo), 4),
                     "unseeable_cells": round(float(unseen), 1)}  # fmt: skip
        if args.round:
            cells = float(np.mean(sizes))
            bound = round_fire_bound(cells, m.area.cell_m, m.monitoring.distance_m, m.r_cov_m,
                                     m.team.uavs)  # fmt: skip
            disc = round_fire(m, cells)
            area = metrics.MonitoringArea(m.grid, disc.priority)
            best = placed(m, disc, area, m.team.uavs, args.step, args.restarts)
            print(f"{name}: a round fire of {disc.fire_cells} cells: at most {bound:.3f} "
                  f"by geometry, placed {best:.3f}", flush=True)  # fmt: skip
            out[name] |= {"round_bound": round(bound, 4), "round_placed": round(best, 4)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
