"""Where a VA may be: the operation area, shrunk so its UAV's loiter circle fits (beyond the
paper: an airspace limit; docs/results/edge-fire.md).

A VA is held only once it has been inside (``FormationConfig.inside`` box, or
``inside_shape`` for an operation area of polygons): held from its first step, the team's
first VAs (eq. 4, beside UAVs on a start line near the edge) were pushed against the limit
by their lattice repulsion and crowded there, and without synchronisation their UAVs met.
The UAVs' own geofence is ``fenced_turn``, inside a ``BoxFence`` (the grid) or a
``ShapeFence`` (an operation area of polygons).

Each function takes the VA's position and velocity and returns them, held; pure.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numba
import numpy as np
import numpy.typing as npt
import shapely
import shapely.ops
from shapely.geometry.base import BaseGeometry

from fmon.core.aircraft import Pose
from fmon.core.avoidance import _NO_FIRE, _TURN_STEPS, FIRE_LOOKAHEAD_S, FireGrid, _hits, _turns

Vec = tuple[float, float]
Box = tuple[float, float, float, float]  #: east_min, north_min, east_max, north_max
SLIDE_LOOK = 40  #: steps along the box's edge a pinned VA looks for a way off the fire


def in_box(va: Vec, box: Box) -> bool:
    return box[0] <= va[0] <= box[2] and box[1] <= va[1] <= box[3]


def hold_in_box(
    va: Vec, vel: Vec, box: Box, augmented_at: Callable[[float, float], bool], step_m: float
) -> tuple[Vec, Vec]:
    """The VA put back in the box, the velocity along each axis it was stopped on zeroed.
    A VA the box holds inside its augmentation map (the fire grew to the area's edge)
    cannot leave the way eq. 9 pushes it, out of the box: it moves ``step_m`` along the
    box's edge towards the nearest point of that edge outside the map (``slide_off``)."""
    e, n = va
    lo_e, lo_n, hi_e, hi_n = box
    ce, cn = min(max(e, lo_e), hi_e), min(max(n, lo_n), hi_n)
    if (ce, cn) == (e, n):
        return va, vel
    if augmented_at(ce, cn):  # pinned by the box where the fire is
        ce, cn = slide_off(box, ce, cn, augmented_at, step_m)
    return (ce, cn), (0.0 if ce != e else vel[0], 0.0 if cn != n else vel[1])


def slide_off(
    box: Box, e: float, n: float, augmented_at: Callable[[float, float], bool], step_m: float
) -> Vec:
    """One step along the box's edge(s) the point lies on, towards the nearest point of
    them outside the augmentation map, looked for up to ``SLIDE_LOOK`` steps each way."""
    lo_e, lo_n, hi_e, hi_n = box
    ways = []
    if e in (lo_e, hi_e):
        ways += [(0.0, 1.0), (0.0, -1.0)]
    if n in (lo_n, hi_n):
        ways += [(1.0, 0.0), (-1.0, 0.0)]
    for k in range(1, SLIDE_LOOK + 1):
        for de, dn in ways:
            te = min(max(e + de * k * step_m, lo_e), hi_e)
            tn = min(max(n + dn * k * step_m, lo_n), hi_n)
            if not augmented_at(te, tn):
                return e + de * step_m, n + dn * step_m
    return e, n


def in_shape(va: Vec, shape: BaseGeometry) -> bool:
    return bool(shapely.contains_xy(shape, va[0], va[1]))


def hold_in_shape(va: Vec, vel: Vec, shape: BaseGeometry) -> tuple[Vec, Vec]:
    """The VA put back on the shape's nearest point, the outward part of its velocity
    dropped (an operation area of polygons)."""
    if in_shape(va, shape):
        return va, vel
    e, n = va
    back = shapely.ops.nearest_points(shape, shapely.Point(e, n))[0]
    out_e, out_n = e - back.x, n - back.y
    norm = math.hypot(out_e, out_n)
    if norm == 0:
        return (back.x, back.y), vel
    ue, un = out_e / norm, out_n / norm
    outward = max(0.0, vel[0] * ue + vel[1] * un)
    return (back.x, back.y), (vel[0] - outward * ue, vel[1] - outward * un)


class BoxFence:
    """The airspace as a box: the grid shrunk by the safety radius."""

    def __init__(self, box: Box) -> None:
        self.box = box

    def far_inside(self, east: float, north: float, reach_m: float) -> bool:
        lo_e, lo_n, hi_e, hi_n = self.box
        return lo_e + reach_m < east < hi_e - reach_m and lo_n + reach_m < north < hi_n - reach_m

    def outside(
        self, east: npt.NDArray[np.float64], north: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.bool_]:
        lo_e, lo_n, hi_e, hi_n = self.box
        return (east < lo_e) | (east > hi_e) | (north < lo_n) | (north > hi_n)


class ShapeFence:
    """The airspace as polygons (an operation area, shrunk by the safety radius)."""

    box = None  #: not a box (``Fence``)

    def __init__(self, shape: BaseGeometry) -> None:
        self.shape = shape
        self._edge = shape.boundary
        shapely.prepare(shape)
        shapely.prepare(self._edge)

    def far_inside(self, east: float, north: float, reach_m: float) -> bool:
        point = shapely.Point(east, north)
        return bool(
            shapely.contains(self.shape, point) and not shapely.dwithin(self._edge, point, reach_m)
        )

    def outside(
        self, east: npt.NDArray[np.float64], north: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.bool_]:
        return ~shapely.contains_xy(self.shape, east, north)


FENCE_LOOKAHEAD_S = np.arange(1, 9, dtype=np.float64)  #: arc points a fence checks, s


class Fence(Protocol):
    """Where a UAV's next seconds of flight must stay (``airspace.BoxFence``,
    ``airspace.ShapeFence``)."""

    #: (east_min, north_min, east_max, north_max) for a fence that is that box, checked in
    #: compiled code; None for any other shape
    box: tuple[float, float, float, float] | None

    def far_inside(self, east: float, north: float, reach_m: float) -> bool:
        """Whether the point is inside and at least ``reach_m`` from the fence's edge."""
        ...

    def outside(
        self, east: npt.NDArray[np.float64], north: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.bool_]:
        """Per point, whether it lies outside."""
        ...


def fenced_turn(
    pose: Pose, omega_des: float, omega_max: float, fence: Fence,
    fire_grid: FireGrid | None = None,
) -> float | None:  # fmt: skip
    """The turn rate nearest ``omega_des`` whose arc stays inside ``fence`` (the airspace,
    shrunk by the safety radius) for the next ``FENCE_LOOKAHEAD_S`` (beyond the paper: a
    geofence, as PX4 keeps one); None while the desired arc stays in it (a plane far from
    every edge is not looked at). Each candidate is scored by its arc's points outside the
    fence plus, with ``fire_grid``, those over fire (``FIRE_LOOKAHEAD_S``): by an edge near
    the fire the fence must not turn a plane into it; the least score wins, then the
    nearest rate."""
    east, north, _, yaw, speed = pose
    if fence.box is not None:  # compiled, as the brain's step checks it (``core.control``)
        fire, cell_m = fire_grid if fire_grid is not None else (_NO_FIRE, 0.0)
        omega = _box_fenced(east, north, yaw, speed, omega_des, omega_max, *fence.box, fire,
                            cell_m)  # fmt: skip
        return None if math.isnan(omega) else omega
    if fence.far_inside(east, north, speed * float(FENCE_LOOKAHEAD_S[-1])):
        return None
    cand = np.concatenate([[omega_des], _TURN_STEPS * omega_max])
    e, n = _turns(east, north, yaw, speed, cand, FENCE_LOOKAHEAD_S)
    out = fence.outside(e, n).sum(axis=1)
    if out[0] == 0:
        return None
    if fire_grid is not None:
        fe, fn = _turns(east, north, yaw, speed, cand, FIRE_LOOKAHEAD_S)
        out = out + _hits(fe, fn, *fire_grid)
    best = np.lexsort((np.abs(cand - omega_des), out))[0]  # least outside, then nearest
    return float(cand[best])


@numba.njit(cache=True, nogil=True)
def _box_fenced(east, north, yaw, speed, omega_des, omega_max, lo_e, lo_n, hi_e, hi_n, fire,
                cell_m):  # fmt: skip
    """``fenced_turn`` in a box fence (``airspace.BoxFence``), NaN for None; ``fire``
    empty: no fire map."""
    reach = speed * FENCE_LOOKAHEAD_S[-1]
    if lo_e + reach < east < hi_e - reach and lo_n + reach < north < hi_n - reach:
        return math.nan  # far inside: not looked at
    cand = np.concatenate((np.array([omega_des]), _TURN_STEPS * omega_max))
    e, n = _turns(east, north, yaw, speed, cand, FENCE_LOOKAHEAD_S)
    out = np.zeros(cand.shape[0], dtype=np.int64)
    for i in range(cand.shape[0]):
        for k in range(e.shape[1]):
            if e[i, k] < lo_e or e[i, k] > hi_e or n[i, k] < lo_n or n[i, k] > hi_n:
                out[i] += 1
    if out[0] == 0:
        return math.nan
    if fire.size > 0:
        out += _hits(*_turns(east, north, yaw, speed, cand, FIRE_LOOKAHEAD_S), fire, cell_m)
    best = 0  # the least outside, then the nearest, then the first
    for i in range(1, cand.shape[0]):
        gap, best_gap = abs(cand[i] - omega_des), abs(cand[best] - omega_des)
        if out[i] < out[best] or (out[i] == out[best] and gap < best_gap):
            best = i
    return cand[best]
