"""Where a VA may be: the operation area, shrunk so its UAV's loiter circle fits (beyond the
paper: an airspace limit; docs/results/edge-fire.md).

A VA is held only once it has been inside (``FormationConfig.inside`` box, or
``inside_shape`` for an operation area of polygons): held from its first step, the team's
first VAs (eq. 4, beside UAVs on a start line near the edge) were pushed against the limit
by their lattice repulsion and crowded there, and without synchronisation their UAVs met.
The UAVs' own geofence is ``avoidance.fenced_turn``, inside a ``BoxFence`` (the grid) or a
``ShapeFence`` (an operation area of polygons).

Each function takes the VA's position and velocity and returns them, held; pure.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import shapely
import shapely.ops
from shapely.geometry.base import BaseGeometry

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

    box = None  #: not a box (``avoidance.Fence``)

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
