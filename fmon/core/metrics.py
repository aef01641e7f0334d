"""The six metrics of the paper (table 3, sec. 6.2), computed against the TRUE fire.

* VA coverage — cells within r_cov of any virtual agent; summed priorities of the union
  over the summed priorities of the monitoring area (the priority map of the true fire).
* UAV coverage — the same for the cells any UAV's camera saw in the last 60 s.
* UAV coverage efficiency — summed priorities of the union of the UAVs' current
  footprints over the sum of each UAV's own summed priorities (1 when nothing is covered).
* Conflicts — onsets of a pair of UAVs being in conflict (one's desired velocity inside the
  other's reciprocal velocity obstacle, sec. 5.3.3).
* Collisions — onsets of a pair of UAVs closer than 2 r_s.
* Fire-representation inaccuracy — cells whose state in a UAV's fire map differs from the
  true fire, averaged over the UAVs.

Pairs are counted once per episode (onset), not once per control step, so the figures do
not depend on the control rate. Pure: numpy (OpenCV for the fire's edge, numba for the
separations every control step).
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Iterable, Sequence

import cv2
import numba
import numpy as np
import numpy.typing as npt

from fmon.core import coverage_sums
from fmon.core.fire_map import FireMaps
from fmon.core.grid import Grid


class MonitoringArea:
    """The cells of positive priority, with their centres: what coverage is measured on."""

    def __init__(
        self, grid: Grid, priority: npt.NDArray[np.float32],
        bounds: tuple[int, int, int, int] | None = None,
    ) -> None:  # fmt: skip
        """``bounds``: (r0, r1, c0, c1), a window outside which ``priority`` is zero
        (``FireMaps.priority_bounds``): only it is searched, for the same cells."""
        self.grid = grid
        if bounds is None:
            self.ids = np.flatnonzero(priority.reshape(-1) > 0)
        else:
            r0, r1, c0, c1 = bounds
            local = np.flatnonzero(priority[r0:r1, c0:c1] > 0)  # row-major: ids ascending
            rows, cols = np.divmod(local, c1 - c0)
            self.ids = (rows + r0) * grid.cols + (cols + c0)
        self.weight = priority.reshape(-1)[self.ids].astype(np.float64)
        self.total = float(self.weight.sum())

    @functools.cached_property
    def east(self) -> npt.NDArray[np.float64]:
        """The cells' centres, east (made when asked for: the engine's discs need none)."""
        return self._centres[0]

    @functools.cached_property
    def north(self) -> npt.NDArray[np.float64]:
        return self._centres[1]

    @functools.cached_property
    def _centres(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        return self.grid.cell_centre_m(*self.grid.rowcol(self.ids))

    def share(self, covered: npt.NDArray[np.bool_]) -> float | npt.NDArray[np.float64]:
        """Summed priority of the covered cells (mask over ``ids``, leading batch axes
        allowed) over the total: a float, or one per batch row."""
        if self.total <= 0:
            return 0.0 if covered.ndim == 1 else np.zeros(covered.shape[:-1])
        # einsum, not ``@``: a matrix product wakes BLAS's thread pool, whose threads then
        # spin on the other core and slow the offline engine down
        out = np.einsum("...c,c->...", covered, self.weight) / self.total
        return float(out) if covered.ndim == 1 else out

    def covered(self, points: npt.NDArray[np.float64], radius_m: float) -> float:
        """``share`` of the cells within ``radius_m`` of any of the (N, 2) points (the VA
        coverage of VAs at ``points``), in one compiled pass. The sums are exact in any
        order (a priority map's values are multiples of 2^-26): the same float as
        ``share(within(...))``."""
        if self.total <= 0:
            return 0.0
        g, points = self.grid, np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
        mask = coverage_sums.disc_mask(g.rows, g.cols, g.cell_m, points, radius_m, radius_m**2)
        return coverage_sums.masked_sum(mask, self.ids, self.weight) / self.total

    def within(self, points: npt.NDArray[np.float64], radius_m: float) -> npt.NDArray[np.bool_]:
        """Which cells lie within ``radius_m`` of any of the (..., N, 2) points: (..., cells).

        One set of points: each disc is drawn on the grid inside its own bounding box
        (``disc_cells``'s cells, compiled): the cost grows with the discs, not with the
        area (64 VAs over a million-cell area: all pairs took 57 ms per sample).
        """
        if points.ndim == 2:
            g, points = self.grid, np.ascontiguousarray(points, dtype=np.float64)
            return coverage_sums.discs_over(self.ids, g.rows, g.cols, g.cell_m, points,
                                            radius_m, radius_m**2)  # fmt: skip
        d2 = (self.east - points[..., 0:1]) ** 2 + (self.north - points[..., 1:2]) ** 2
        return (d2 <= radius_m * radius_m).any(axis=-2)


class LiveArea:
    """The ``MonitoringArea`` of a fire map, rebuilt only when that map has changed."""

    def __init__(self, grid: Grid, maps: FireMaps) -> None:
        self._grid, self._maps = grid, maps
        self._version = -1
        self._area: MonitoringArea | None = None

    @property
    def area(self) -> MonitoringArea:
        if self._area is None or self._version != self._maps.version:
            maps = self._maps
            self._area = MonitoringArea(self._grid, maps.priority, maps.priority_bounds)
            self._version = self._maps.version
        return self._area


def disc_cells(
    grid: Grid, points: npt.NDArray[np.float64], radius_m: float
) -> npt.NDArray[np.bool_]:
    """Mask of cells whose centres lie within ``radius_m`` of any of the (N, 2) points.

    The distance test for every disc at once, each on its bounding box of cells (the same
    size for all); then each box, clipped to the grid, is OR-ed into the mask.
    """
    out = np.zeros(grid.shape, dtype=bool)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if points.shape[0] == 0:
        return out
    r_lo, c_lo = grid.cell_of(points[:, 0] - radius_m, points[:, 1] - radius_m)
    r_hi, c_hi = grid.cell_of(points[:, 0] + radius_m, points[:, 1] + radius_m)
    span = np.arange(int(max((r_hi - r_lo).max(), (c_hi - c_lo).max())) + 1)
    rows, cols = r_lo[:, None] + span, c_lo[:, None] + span  # (N, S) each
    east, north = grid.cell_centre_m(rows, cols)
    d2 = ((north - points[:, 1:2]) ** 2)[:, :, None] + ((east - points[:, 0:1]) ** 2)[:, None, :]
    hit = d2 <= radius_m**2  # (N, S, S)
    s = span.size
    for box, r0, c0 in zip(hit, r_lo.tolist(), c_lo.tolist(), strict=True):
        i0, j0 = max(0, -r0), max(0, -c0)  # box rows/cols before the grid's first
        i1, j1 = min(s, grid.rows - r0), min(s, grid.cols - c0)  # ... and past its last
        if i0 < i1 and j0 < j1:
            out[r0 + i0 : r0 + i1, c0 + j0 : c0 + j1] |= box[i0:i1, j0:j1]
    return out


def priority_share(priority: npt.NDArray[np.float32], covered: npt.NDArray[np.bool_]) -> float:
    """Summed priority of the covered cells over that of the whole monitoring area."""
    total = float(priority.sum(dtype=np.float64))
    if total <= 0.0:
        return 0.0
    return float(priority[covered].sum(dtype=np.float64)) / total


def va_coverage(
    grid: Grid, priority: npt.NDArray[np.float32], vas: npt.NDArray[np.float64], r_cov_m: float
) -> float:
    return priority_share(priority, disc_cells(grid, vas, r_cov_m))


def coverage_efficiency(
    priority: npt.NDArray[np.float32], footprints: Sequence[npt.NDArray[np.int64]]
) -> float:
    ids = np.concatenate(list(footprints)) if footprints else np.empty(0, np.int64)
    return coverage_sums.efficiency(priority.reshape(-1), ids.astype(np.int64, copy=False))


def inaccuracy(
    truth: npt.NDArray[np.bool_], maps: Iterable[npt.NDArray[np.bool_]],
    sizes: Iterable[int] | None = None,
) -> float:  # fmt: skip
    """Mean over the maps of the cells whose state differs from the truth.

    ``|map xor truth| = |map| + |truth| - 2 |map and truth|``, and the last term only needs
    the truth's bounding box: much cheaper than comparing whole grids. ``sizes`` are the
    maps' fire-cell counts when the caller knows them.
    """
    maps = list(maps)
    known = list(sizes) if sizes is not None else [int(np.count_nonzero(m)) for m in maps]
    rows = np.flatnonzero(truth.any(axis=1))
    cols = np.flatnonzero(truth.any(axis=0))
    n_truth = int(np.count_nonzero(truth))
    counts = []
    for m, size in zip(maps, known, strict=True):
        both = 0
        if rows.size:
            win = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
            both = int(np.count_nonzero(m[win] & truth[win]))
        counts.append(size + n_truth - 2 * both)
    return float(np.mean(counts)) if counts else 0.0


class Disagreement:
    """``inaccuracy`` kept up to date from the changes instead of recounted every sample.

    ``|map_i xor truth|`` changes only at cells where map i or the truth changes: a cell set
    in map i adds 1 where the truth is not on fire and takes 1 where it is (a clear, the
    reverse); a cell the truth sets adds 1 for every map without it and takes 1 for every
    map with it. Fed every change in the order they happen (``FireMaps.observer`` for the
    maps, the truth's ``apply`` for the truth), it equals ``inaccuracy`` at every moment.
    At 64 UAVs on a million-cell grid the recount cost 11 ms a sample.
    """

    def __init__(self, truth: npt.NDArray[np.bool_], maps: Sequence[npt.NDArray[np.bool_]]):
        self._truth = truth.reshape(-1)
        self._maps = [m.reshape(-1) for m in maps]  # views: they follow the live maps
        self.counts = [int(np.count_nonzero(m != self._truth)) for m in self._maps]

    def map_changed(self, i: int, on: npt.NDArray[np.int64], off: npt.NDArray[np.int64]) -> None:
        """Map ``i`` has just set ``on`` and cleared ``off``."""
        self.counts[i] += _xor_change(self._truth, on, off)

    def truth_changed(self, on: npt.NDArray[np.int64], off: npt.NDArray[np.int64]) -> None:
        """The truth has just set ``on`` and cleared ``off``."""
        for i, m in enumerate(self._maps):
            self.counts[i] += _xor_change(m, on, off)

    def mean(self, only: Sequence[int] | npt.NDArray[np.int64] | None = None) -> float:
        """The mean over the maps (``only`` these, if given)."""
        counts = self.counts if only is None else [self.counts[i] for i in only]
        return sum(counts) / len(counts) if counts else 0.0  # ints: np.mean's value


def _xor_change(
    other: npt.NDArray[np.bool_], on: npt.NDArray[np.int64], off: npt.NDArray[np.int64]
) -> int:
    """How ``|a xor other|`` changes when ``a`` sets ``on`` and clears ``off``: +1 per cell
    set where ``other`` is False, -1 where True; the reverse for cleared cells."""
    set_hot, cleared_hot = int(np.count_nonzero(other[on])), int(np.count_nonzero(other[off]))
    return (on.size - 2 * set_hot) + (2 * cleared_hot - off.size)


class SeenWindow:
    """When each cell was last seen by any camera, for the UAV coverage window."""

    def __init__(self, grid: Grid, window_s: float) -> None:
        self.window_s = window_s
        self._last = np.full(grid.size, -np.inf)

    def saw(self, t: float, ids: npt.NDArray[np.int64]) -> None:
        self._last[ids] = t

    def last_seen(self, ids: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        """When each cell was last seen (-inf: never)."""
        return self._last[ids]

    def coverage(self, t: float, priority: npt.NDArray[np.float32]) -> float:
        recent = (self._last >= t - self.window_s).reshape(priority.shape)
        return priority_share(priority, recent)

    def coverage_of(self, t: float, area: MonitoringArea) -> float:
        """``coverage`` on a precomputed monitoring area (same value, much cheaper: one
        compiled pass over its cells, the sums exact as ``MonitoringArea.covered``'s)."""
        if area.total <= 0:
            return 0.0
        since = t - self.window_s
        return coverage_sums.recent_sum(self._last, area.ids, area.weight, since) / area.total


class EdgeAge:
    """The age of the fire-edge information (beyond the paper): seconds since each cell of
    the true fire's edge (on fire, beside a cell that is not) was last seen by any camera.
    Before a camera first sees it a cell counts from the mission's start: the first fire
    map is the ground base's. ``sample`` gives the mean over the edge now; the run keeps the
    time-mean of those and the largest age any edge cell reached (``stats``). Persistent
    monitoring by a team too small to ring the fire shows here: a team that parks leaves
    part of the edge to grow old for the whole mission."""

    def __init__(self) -> None:
        self._version = -1
        self._ids = np.empty(0, np.int64)
        self._sum, self._samples, self.max_s = 0.0, 0, 0.0

    def sample(self, t: float, fire: FireMaps, seen: SeenWindow) -> float:
        if self._version != fire.version:
            self._ids, self._version = np.flatnonzero(edge_cells(fire.fire)), fire.version
        if self._ids.size == 0:
            return 0.0
        age = t - np.maximum(seen.last_seen(self._ids), 0.0)
        mean = float(age.mean())
        self._sum, self._samples = self._sum + mean, self._samples + 1
        self.max_s = max(self.max_s, float(age.max()))
        return mean

    def stats(self) -> dict[str, float]:
        return {"edge_age_mean_s": self._sum / max(self._samples, 1), "edge_age_max_s": self.max_s}


def edge_cells(fire: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """The fire's edge: its cells with one of their eight neighbours not on fire (the
    grid's border counts as fire: the area ends there, the fire need not)."""
    inner = cv2.erode(fire.view(np.uint8), np.ones((3, 3), np.uint8), borderValue=1)
    return fire & ~inner.view(bool)


class PairEpisodes:
    """Counts onsets of a pairwise condition (conflict, collision) between UAVs."""

    def __init__(self) -> None:
        self.count = 0
        self._active: set[tuple[int, int]] = set()

    @property
    def active(self) -> bool:
        """Whether some pair is in an episode now."""
        return bool(self._active)

    def update(self, pairs: Iterable[tuple[int, int]]) -> int:
        """Give the pairs for which the condition holds now; return how many began now."""
        return len(self.onsets(pairs))

    def onsets(self, pairs: Iterable[tuple[int, int]]) -> list[tuple[int, int]]:
        """``update``, returning the (lower, higher) pairs whose episode began now, sorted."""
        now = {(min(a, b), max(a, b)) for a, b in pairs if a != b}
        if not (now or self._active):  # most steps: nothing then, nothing now
            return []
        new = sorted(now - self._active)
        self.count += len(new)
        self._active = now
        return new


@numba.njit(cache=True, nogil=True)
def separations(east, north, alt, excluded, distance_m):
    """The closest approach among the planes not ``excluded`` (3D, (N,) arrays) as (its
    squared distance, i, j), and the (P, 2) pairs i < j closer than ``distance_m``, in row
    order: what the engine checks every control step, in one pass over the pairs."""
    n = east.shape[0]
    limit = distance_m * distance_m
    best, bi, bj = np.inf, 0, 0
    close_i, close_j = [], []
    for i in range(n):
        if excluded[i]:
            continue
        for j in range(i + 1, n):
            if excluded[j]:
                continue
            de, dn, da = east[i] - east[j], north[i] - north[j], alt[i] - alt[j]
            d2 = de * de + dn * dn + da * da
            if d2 < best:
                best, bi, bj = d2, i, j
            if d2 < limit:
                close_i.append(i)
                close_j.append(j)
    pairs = np.empty((len(close_i), 2), dtype=np.int64)
    for k in range(len(close_i)):
        pairs[k, 0], pairs[k, 1] = close_i[k], close_j[k]
    return best, bi, bj, pairs


def close_pairs(pos: npt.NDArray[np.float64], distance_m: float) -> list[tuple[int, int]]:
    """Pairs of (N, 2) positions closer than ``distance_m``."""
    diff = pos[:, None, :] - pos[None, :, :]
    close = (diff**2).sum(-1) < distance_m**2
    return [(i, j) for i, j in itertools.combinations(range(len(pos)), 2) if close[i, j]]


class AirspeedLog:
    """The lowest airspeed in each flight phase (``brain.PHASES``, and "failsafe" for a lost
    UAV's plane under its autopilot), and the seconds any plane flew below the airframe's
    minimum airspeed (``PlaneParams.airframe_min_m_s``: PX4's FW_AIRSPD_MIN)."""

    def __init__(self, airframe_min_m_s: float) -> None:
        self.floor = airframe_min_m_s
        self.lowest: dict[str, float] = {}
        self.below_s = 0.0

    def see(self, phase: str, airspeed_m_s: float) -> None:
        if airspeed_m_s < self.lowest.get(phase, np.inf):
            self.lowest[phase] = airspeed_m_s

    def step(self, airspeeds: npt.NDArray[np.float64], dt: float) -> None:
        if airspeeds.size and min(airspeeds.tolist()) < self.floor:  # a team: Python's min
            self.below_s += dt

    def stats(self) -> dict[str, float]:
        out = {f"min_airspeed_{phase}_m_s": round(v, 3) for phase, v in sorted(self.lowest.items())}
        out["below_min_airspeed_s"] = round(self.below_s, 3)
        return out
