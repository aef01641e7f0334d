"""Virtual agents alone on the true fire: the placement part of a mission, fast.

VAs start where the UAVs would put them (eq. 4 from the start line) and move by the forces
of sec. 5.2 with perfect knowledge of the true fire, as the paper's GA fitness does
(sec. 5.2.6): placed on maps with the UAVs' radii (``brain_radii``), scored on the
paper's (``map_radii``). Used to tune the formation constants and in tests.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from fmon.core import fire_spread, metrics, placement
from fmon.core.fire_map import FireMaps
from fmon.mission import Mission
from fmon.sim.engine import start_poses


def run(
    m: Mission, k: placement.FormationConstants, seed: int, uavs: int | None = None,
    duration_s: float | None = None, adaptive: bool | None = None,
) -> tuple[list[float], npt.NDArray[np.float64], FireMaps]:  # fmt: skip
    """VA coverage every placement step, the final VA positions and the final true maps."""
    n = uavs or m.team.uavs
    adaptive = m.formation.adaptive_spacing if adaptive is None else adaptive
    world = fire_spread.initial_fire(m.grid, m.fire_start, np.random.default_rng(seed))
    truth = FireMaps(m.grid, m.map_radii, world.on_fire)
    known = FireMaps(m.grid, m.brain_radii, world.on_fire, priority=False, va_counts=True)
    poses = start_poses(m, n, 20.0)
    q = placement.init_va(
        np.array([[p.east_m, p.north_m] for p in poses]), [p.yaw_rad for p in poses],
        m.uav.loiter_radius_m,
    )  # fmt: skip
    dt = m.formation.step_s
    duration = m.mission.duration_s if duration_s is None else duration_s
    fire_every = m.mission.duration_s / max(1, m.mission.fire_updates)
    d0 = placement.lattice_distance(m.r_cov_m)
    linked = np.ones((n, n), dtype=bool)
    velocity = np.zeros_like(q)
    coverage = []
    area = metrics.LiveArea(m.grid, truth)
    next_fire = fire_every
    for step in range(1, math.ceil(duration / dt) + 1):
        t = step * dt
        while t >= next_fire - 1e-9 and world.steps < m.mission.fire_updates:
            new = world.step()
            truth.apply(new)
            known.apply(new)
            next_fire += fire_every
        d = (
            placement.adaptive_lattice_distance(d0, known.augmentation_cells, m.area.cell_m, n)
            if adaptive
            else d0
        )
        centre = np.broadcast_to(np.array(known.centre_m()), q.shape)
        rules = placement.PlacementRules(
            d, m.uav.vel_max_m_s, dt, m.formation.minimum_test == "realised",
            m.formation.va_tau_s, m.formation.fire_constraint,
        )  # fmt: skip
        q, velocity, _ = placement.place(
            q, centre, known.within_va_reach(q), linked, k, rules, known, velocity
        )
        coverage.append(area.area.covered(q, m.r_cov_m))
    return coverage, q, truth
