"""Every compiled kernel a brain's step can call, compiled (or loaded from numba's cache)
before the flight, with the types the step calls it with.

numba compiles a function the first time it is called with new argument types, and a
first compile takes seconds. Left to the step, that was a control step of 4.5 s on a fresh
machine: the plane's first step in offboard (its autopilot's offboard-loss failsafe takes
over after 1 s), and again at its first conflict and its first fire delta. The agent makes
its brain at the climb-out, before offboard: it compiles while the autopilot flies the
takeoff. A kernel compiles its callees with it, whatever path a call takes; a kernel
called from Python on a rare path is called here directly. The types must be the step's
own: read-only arrays (the maps' views, the silent peers' rows) are other types than
writable ones, so the brain's own objects are used where they are handed to a kernel.

Pure: numpy and the modules it warms.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np

from fmon.core import airspace, avoidance, control, placement, refinement, standoff
from fmon.core.aircraft import Pose
from fmon.core.fire_map import FireMaps
from fmon.core.grid import Grid, TiledCells
from fmon.core.kernels import MapRadii
from fmon.core.messages import UavState
from fmon.core.neighbourhood import Neighbourhood, StateBlock

if TYPE_CHECKING:
    from fmon.core.brain import Brain


def step_kernels(brain: Brain) -> None:
    """Compile what ``brain``'s step calls (module docstring)."""
    placement.warm_up(brain.maps)
    _map_updates(brain.cfg.maps.radii, brain.cfg.maps.grid.cell_m, brain.cfg.maps.priority)
    g = brain.cfg.guidance
    pose = Pose(0.0, 0.0, g.alt_m, 0.0, 20.0)
    peer = 1 if brain.uav == 0 else 0
    head_on = UavState(
        uav=peer, seq=1, t=0.0, east_m=40.0, north_m=0.0, alt_m=g.alt_m, yaw_rad=math.pi,
        speed_m_s=20.0, vel_east_m_s=-20.0, vel_north_m_s=0.0, va_east_m=40.0, va_north_m=0.0,
        phase_rad=0.0,
    )  # fmt: skip
    nearby = Neighbourhood(brain.uav, peer + 1)
    nearby.take(StateBlock([head_on]), None, 0.0)
    nearby.take(StateBlock([head_on]), np.array([0], dtype=np.int64), 0.0)  # the bus's way
    nearby.formation_within(0.0, 0.0, 1e9)
    nearby.sweep(0.0, g.neighbour_timeout_s, g.silent_obstacle_s)
    e, n, alt, yaw, speed = pose
    omega, omega_max, thrust, _, _, m = control.steer(
        brain._params, e, n, alt, yaw, speed, brain.va.copy(), brain.va_vel.copy(), math.nan,
        math.nan, 0.0, 20.0, g.alt_m, nearby.table, nearby.order, nearby.count,
        nearby.near_idx, nearby.near_rows,
    )  # fmt: skip
    out_ids = np.zeros(len(nearby.table), dtype=np.int64)
    control.avoid(
        brain._params, e, n, yaw, speed, omega, omega_max, False, brain._box, thrust, 0.0, 0.0,
        0.0,
        nearby.near_idx, nearby.near_rows, m, nearby.silent_rows(), brain._homes,
        brain.maps.fire, brain.maps.augmentation, brain._times, brain._hold.copy(), out_ids,
    )  # fmt: skip
    control.attitude(brain._params, omega, alt, speed, g.alt_m, thrust, math.nan)
    control.step(
        brain._params, e, n, alt, yaw, speed, brain.va.copy(), brain.va_vel.copy(), math.nan,
        math.nan, 0.0, 20.0, g.alt_m, nearby.table, nearby.order, nearby.count,
        nearby.near_idx, nearby.near_rows, brain._box, nearby.silent_rows(), brain._homes,
        brain.maps.fire, brain.maps.augmentation, brain._times, brain._hold.copy(), out_ids,
        math.nan,
    )  # fmt: skip
    if brain.cfg.maps.priority:  # coverage refinement's disc sums (``formation.refine``)
        maps = brain.maps
        refinement.refine_windows((0.0, 0.0), maps.priority_windows, maps.augmentation, 10.0,
                                  np.ones((1, 2)), 1.0, 1.0)  # fmt: skip
    if brain.cfg.formation.reserve:  # the reserve's ranking (a team over the ring's capacity)
        ring = standoff.Profile((0.0, 0.0), np.zeros(standoff.BINS))
        standoff.ranks(np.zeros(1, np.int64), np.zeros((1, 2)), ring, 0, 0.0)
    fire = brain._fire_grid if g.fire_safe_turns else None
    # the fire-safe and fenced turns' candidates, called from Python when a turn is refused
    cand = np.concatenate([[0.0], avoidance._TURN_STEPS * 0.3])
    for times in (avoidance.FIRE_LOOKAHEAD_S, airspace.FENCE_LOOKAHEAD_S):
        e, n = avoidance._turns(0.0, 0.0, 0.0, 20.0, cand, times)
        if fire is not None:
            avoidance._hits(e, n, *fire)


@functools.cache
def _map_updates(radii: MapRadii, cell_m: float, priority: bool) -> None:
    """A fire delta on and off a small map of these radii: the dilations' update kernels
    (once a process: their types do not depend on the map's size)."""
    grid = Grid(48, 48, cell_m)
    maps = FireMaps(grid, radii, np.zeros(grid.shape, dtype=bool), priority=priority)
    cell = grid.size // 2 + grid.cols // 2
    maps.packed_bits()  # a snapshot's bits, kept from then on by every change
    maps.apply([cell], [])
    maps.apply([], [cell])
    seen = TiledCells(grid, -np.inf)  # a camera frame's record, and a snapshot's reading
    seen[np.array([cell])] = 1.0
    seen[np.array([cell])]
