"""Coverage refinement: a formed VA climbs towards uncovered priority (beyond the paper).

An extension of the paper (``[formation] refine``, on by default). The virtual forces of
sec. 5.2 spread the VAs at the lattice spacing (eq. 6-8) around the fire's centre of
gravity (eq. 5). They never look at the coverage itself: the formation settles wherever
the spacing balances the pull to the centre -- rotated by chance, blind to the fire's bays
and bulges, where moving a settled VA by a fraction of r_cov can gain coverage.

Once the forces have spread the team (its VA has stayed inside the VA area for
``[formation] refine_after_s``), a brain tries, each placement step, ``candidates`` around
its VA (16 directions at 0.4 and 1 times the step's reach vel_max * dt, none inside its
augmentation map) and climbs to the one whose disc of radius r_cov holds the most priority
(the monitoring map of sec. 3.4, built from its own fire map) outside its neighbours' discs
-- its marginal share of the VA coverage metric (sec. 6.2): given the neighbours' VAs (from
their state messages; no new message), that maximises the team's union. A climb must gain
``MIN_GAIN``; otherwise the brain looks again ``RETRY_S`` later, the VA holds still until
``HOLD_S`` after its last climb, and then the forces move it again, as they do whenever it
lies inside its augmentation map (eq. 9, the way out of the fire). It looks only while its
UAV is within ``UAV_NEAR`` r_l of the VA: climbs chain at up to vel_max, and a chain can
otherwise take a VA far ahead of its UAV, next to cells no camera has seen yet.

Why the forces keep the VA when the gain is small: climbing for every gain, however small,
lets VAs drift apart to grab the last cells at the outer edge of the monitoring area once
coverage is complete; the fire edge then lies under fewer discs, is revisited less often,
and the fire-representation inaccuracy rises. With ``MIN_GAIN`` the forces keep such a
team on the fire edge. Without the hold, forces and climbs undo each other every step (a
dither). The figures behind these choices: docs/results/readings.md.

The disc sums are the metric's (cell centres within r_cov of the point), taken row by row
from prefix sums over a window of the priority map.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numba
import numpy as np
import numpy.typing as npt

from fmon.core.grid import disc_row
from fmon.core.kernels import PriorityWindows, priority_window

Vec = tuple[float, float]

#: unit directions tried around the VA (16, 2), and the shares of the step's reach tried
#: along each
DIRECTIONS = np.array([(math.cos(k * math.pi / 8.0), math.sin(k * math.pi / 8.0))
                       for k in range(16)])  # fmt: skip
REACH_SHARES = (0.4, 1.0)
#: the priority map: an array, or one that gives its windows (``FireMaps.priority_windows``)
PriorityMap = npt.NDArray[np.float32] | PriorityWindows

#: a candidate must beat staying by this much summed priority (cells x priority: half a
#: fire-edge cell, 2.5 cells of the 0.2 band), or the forces keep the VA
MIN_GAIN = 0.5
#: after its last climb, a VA holds still this long before the forces move it again (they
#: would pull it back to the lattice spacing, and the next climb undo that: a dither)
HOLD_S = 30.0
#: a VA that found no climb looks again this much later (a climb is tried again next step):
#: most looks find nothing once the team is formed
RETRY_S = 5.0
#: a VA climbs only while its UAV is within this many r_l of it (a wider leash let VAs
#: climb into the true augmentation map ahead of their UAVs: docs/results/readings.md)
UAV_NEAR = 1.2


def candidates(q: Vec, reach_m: float) -> npt.NDArray[np.float64]:
    """(33, 2): the VA's own point first, then ``DIRECTIONS`` x ``REACH_SHARES`` around it."""
    return _candidates(float(q[0]), float(q[1]), float(reach_m))


@numba.njit(cache=True, nogil=True)
def _candidates(qe, qn, reach_m):
    out = np.empty((1 + len(REACH_SHARES) * DIRECTIONS.shape[0], 2))
    out[0, 0], out[0, 1] = qe, qn
    k = 1
    for share in REACH_SHARES:
        step = share * reach_m
        for d in range(DIRECTIONS.shape[0]):
            out[k, 0] = qe + DIRECTIONS[d, 0] * step
            out[k, 1] = qn + DIRECTIONS[d, 1] * step
            k += 1
    return out


class Climber:
    """When one VA climbs, holds still or is left to the forces: the timing of the rules
    above (one per brain)."""

    def __init__(self, after_s: float) -> None:
        self.after_s = after_s  #: time in the VA area before the first look
        self.in_area_since = math.inf  #: since when the VA has been in the VA area unbroken
        self.climbed_t = -math.inf  #: when it last climbed
        self._next_look_t = -math.inf  #: no climb found: when to look again

    def step(
        self, t: float, q: Vec, in_area: bool, in_augmentation: bool,
        look: Callable[[], Vec | None], uav_near: bool,
    ) -> Vec | None:  # fmt: skip
        """Where the VA at ``q`` goes this placement step: a climb's point, ``q`` itself to
        hold still, or None to leave it to the forces. ``look``: ``refine`` from ``q``.
        ``uav_near``: the UAV is within ``UAV_NEAR`` r_l of its VA; only then does it look."""
        if not in_area:
            self.in_area_since = math.inf
            return None
        self.in_area_since = min(self.in_area_since, t)
        if t - self.in_area_since < self.after_s or in_augmentation:
            return None
        if t >= self._next_look_t and uav_near:
            climbed = look()
            if climbed is not None:
                self.climbed_t = t
                return climbed
            self._next_look_t = t + RETRY_S - 1e-9  # nothing to gain here and now
        return q if t - self.climbed_t < HOLD_S else None


def marginal_shares(
    priority: PriorityMap, cell_m: float,
    points: Sequence[Vec] | npt.NDArray[np.float64], others: Sequence[Vec], r_cov_m: float,
) -> npt.NDArray[np.float64]:  # fmt: skip
    """Summed priority of the cells within ``r_cov_m`` of each point and of no point in
    ``others`` (cell centres, as the VA coverage metric counts them)."""
    pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    r0, r1, c0, c1 = _window_of(pts, float(r_cov_m), float(cell_m), *priority.shape)
    if c0 >= c1 or r0 >= r1:
        return np.zeros(len(pts))
    window = np.ascontiguousarray(priority[r0:r1, c0:c1], dtype=np.float32)
    away = np.ascontiguousarray(others, dtype=np.float64).reshape(-1, 2)
    return _shares(window, r0, c0, float(cell_m), pts, away, float(r_cov_m))


@numba.njit(cache=True, nogil=True)
def _window_of(points, r_cov_m, cell_m, rows, cols):
    """(r0, r1, c0, c1): the rows and columns of a map of ``rows`` x ``cols`` cells within
    ``r_cov_m`` of the (N, 2) points' bounding box, half-open (empty: none)."""
    c0 = max(0, math.floor((points[:, 0].min() - r_cov_m) / cell_m))
    c1 = min(cols, math.ceil((points[:, 0].max() + r_cov_m) / cell_m) + 1)
    r0 = max(0, math.floor((points[:, 1].min() - r_cov_m) / cell_m))
    r1 = min(rows, math.ceil((points[:, 1].max() + r_cov_m) / cell_m) + 1)
    return r0, r1, c0, c1


@numba.njit(cache=True, nogil=True)
def _shares(window, r0, c0, cell_m, pts, others, r_cov_m):
    """``marginal_shares`` in the priority ``window`` whose first cell is (r0, c0): the
    others' discs cleared (``grid.disc_row``: the cells the metric's test puts in them), then
    each point's disc summed row by row from prefix sums (a row's cells whose centres lie
    within the disc's half-width of the point).

    A priority map's values (0, 0.2 in float32, 1) are multiples of 2^-26: every sum of a
    few million of them is exact in float64, in whatever order it is taken."""
    n_rows, n_cols = window.shape
    r2 = r_cov_m * r_cov_m
    east_lo, east_hi = (c0 + 0.5) * cell_m, (c0 + n_cols - 1 + 0.5) * cell_m
    north_lo, north_hi = (r0 + 0.5) * cell_m, (r0 + n_rows - 1 + 0.5) * cell_m
    kept = np.empty((n_rows, n_cols))
    for i in range(n_rows):
        for j in range(n_cols):
            kept[i, j] = window[i, j]
    for k in range(others.shape[0]):  # the others' discs cleared, row by row
        oe, on = others[k, 0], others[k, 1]
        if oe < east_lo - r_cov_m or oe > east_hi + r_cov_m:
            continue
        if on < north_lo - r_cov_m or on > north_hi + r_cov_m:
            continue
        for i in range(n_rows):
            dn = (r0 + i + 0.5) * cell_m - on
            rest = r2 - dn * dn
            if rest >= 0.0:
                lo, hi = disc_row(oe, dn, cell_m, r2, math.sqrt(rest), c0, c0 + n_cols - 1)
                for c in range(lo, hi + 1):
                    kept[i, c - c0] = 0.0
    prefix = np.zeros((n_rows, n_cols + 1))
    for i in range(n_rows):
        total = 0.0
        for j in range(n_cols):
            total += kept[i, j]
            prefix[i, j + 1] = total
    out = np.zeros(pts.shape[0])
    for p in range(pts.shape[0]):
        pe, pn = pts[p, 0], pts[p, 1]
        s = 0.0
        for i in range(n_rows):
            dy = (r0 + i + 0.5) * cell_m - pn
            half2 = r2 - dy * dy
            if half2 < 0.0:
                continue
            half = math.sqrt(half2)
            # columns j whose centre (c0 + j + 0.5) cell lies within half of the point
            lo = min(max(math.ceil((pe - half) / cell_m - 0.5 - c0), 0), n_cols)
            hi = min(max(math.floor((pe + half) / cell_m - 0.5 - c0) + 1, 0), n_cols)
            if hi > lo:
                s += prefix[i, hi] - prefix[i, lo]
        out[p] = s
    return out


def refine(
    q: Vec, priority: PriorityMap, cell_m: float, others: Sequence[Vec],
    r_cov_m: float, reach_m: float,
    in_augmentation: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.bool_]],
) -> Vec | None:  # fmt: skip
    """The candidate the VA at ``q`` climbs to, or None when none gains ``MIN_GAIN``.
    ``in_augmentation``: which of (N, 2) points lie in the UAV's augmentation map."""
    points = candidates(q, reach_m)
    keep = ~in_augmentation(points)
    keep[0] = True  # staying is always a choice
    points = points[keep]
    shares = marginal_shares(priority, cell_m, points, others, r_cov_m)
    return _chosen(*_climb(points, shares))


def refine_windows(
    q: Vec, windows: PriorityWindows, augmentation: npt.NDArray[np.bool_], cell_m: float,
    others: npt.NDArray[np.float64], r_cov_m: float, reach_m: float,
) -> Vec | None:  # fmt: skip
    """``refine`` on a brain's maps (its priority ``windows`` and ``augmentation`` map, cells
    of ``cell_m`` from the origin) in one compiled call: the same candidates, shares and
    choice, without a round of numpy calls per look."""
    fire, ring, near = windows.maps
    away = np.ascontiguousarray(others, dtype=np.float64).reshape(-1, 2)
    return _chosen(*_look(float(q[0]), float(q[1]), float(reach_m), augmentation, fire, ring,
                          near, float(cell_m), away, float(r_cov_m)))  # fmt: skip


def _chosen(east: float, north: float) -> Vec | None:
    return None if math.isnan(east) else (east, north)


@numba.njit(cache=True, nogil=True)
def _climb(points, shares):
    """The point of the largest share (the first of equals), if it beats staying (the first
    point) by ``MIN_GAIN``; else NaNs."""
    best = 0
    for p in range(1, shares.shape[0]):
        if shares[p] > shares[best]:
            best = p
    if shares[best] - shares[0] < MIN_GAIN:
        return math.nan, math.nan
    return points[best, 0], points[best, 1]


@numba.njit(cache=True, nogil=True)
def _look(qe, qn, reach_m, aug, fire, ring, near, cell_m, others, r_cov_m):
    """``refine_windows``' look: the candidates outside ``aug`` (``FireMaps.in_augmentation``'s
    cells; the VA's own point always), their window of the priority map
    (``kernels.priority_window`` over ``_window_of``) and ``_climb``."""
    every = _candidates(qe, qn, reach_m)
    points = np.empty_like(every)
    m = 0
    for p in range(every.shape[0]):
        r, c = math.floor(every[p, 1] / cell_m), math.floor(every[p, 0] / cell_m)
        inside = 0 <= r < aug.shape[0] and 0 <= c < aug.shape[1]
        if p == 0 or not (inside and aug[r, c]):
            points[m, 0], points[m, 1] = every[p, 0], every[p, 1]
            m += 1
    points = points[:m]
    r0, r1, c0, c1 = _window_of(points, r_cov_m, cell_m, fire.shape[0], fire.shape[1])
    if c0 >= c1 or r0 >= r1:  # no cell of the map within reach: no share to gain
        return math.nan, math.nan
    window = priority_window(fire, ring, near, r0, r1, c0, c1)
    return _climb(points, _shares(window, r0, c0, cell_m, points, others, r_cov_m))
