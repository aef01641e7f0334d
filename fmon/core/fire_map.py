"""Each UAV's fire maps (paper sec. 3.4 and 5.1).

* fire map — True where the UAV believes the cell is on fire (burning and burned alike); a
  cell once on fire stays so unless an explicit correction clears it.
* fire augmentation map — fire cells and every cell within ``r_l / cell + 1`` cells of fire:
  a virtual agent outside it keeps its UAV's loiter circle off the fire.
* virtual agent area map — non-fire cells within ``(d_mon + r_cov) / cell`` cells of fire:
  where a virtual agent provides useful coverage.
* monitoring-area priority map (sec. 3.4; also for ``refinement``) — 1.0 for the ring of
  non-fire cells 8-adjacent to fire, 0.2 for the other non-fire cells within ``d_mon / cell``.

Kernels, their radii and the paper's from-scratch convolution: ``kernels``.

Incremental update. Each derived map is kept as the fire map dilated by its kernel (a bool
per cell: "a fire cell lies under the kernel here", the paper's convolution >= 1), not as
counts: a UAV's maps of a 20 km grid then cost 1 byte per cell and map. Cells coming on fire
OR their kernel into each dilation (``dilation.or_discs``); a correction back to
not-on-fire convolves the fire afresh in the window its kernel lets the change reach (rare:
fire only spreads). So any sequence of deltas leaves exactly what a from-scratch
convolution gives (``kernels.recompute``). The priority map is derived from its two
dilations when asked for, in windows for a brain's refinement (``priority_windows``), whole
for the truth's metrics (``priority``, kept per map version). The fire-count gradient that
placement follows is summed from the fire map at the point (``dilation.count_gradient``),
or read from the VA-area counts where the maps keep them (the GA's: ``va_counts``).

Pure: numpy, OpenCV and numba arithmetic only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numba
import numpy as np
import numpy.typing as npt

from fmon.core import dilation
from fmon.core.grid import Grid
from fmon.core.kernels import (
    PRIORITY_KERNELS,
    BoolMap,
    Kernels,
    MapRadii,
    PriorityWindows,
    convolve_count,
    priority_window,
)  # fmt: skip

ChangeObserver = Callable[[npt.NDArray[np.int64], npt.NDArray[np.int64]], None]


#: (map version, whole priority map, its window: ``FireMaps.priority_bounds``)
_WholePriority = tuple[int, npt.NDArray[np.float32], tuple[int, int, int, int]]


class FireMaps:
    """One UAV's fire map and its derived maps, updated incrementally from deltas."""

    def __init__(
        self, grid: Grid, radii: MapRadii, fire: BoolMap | None = None, priority: bool = True,
        va_counts: bool = False,
    ) -> None:  # fmt: skip
        """``priority=False`` leaves out the priority map and its two kernels (a share of
        the work of every update), for a UAV that does not refine (``brain.own_maps``).
        ``va_counts=True`` keeps the VA-area kernel's fire-cell count at every cell too (2
        bytes a cell): placement then reads its gradient there instead of summing it from
        the fire map, for the GA, which places thousands of VAs a step on one map."""
        self.grid = grid
        self.kernels = Kernels(radii)
        self._fire = np.zeros(grid.shape, dtype=bool) if fire is None else fire.astype(bool)
        if self._fire.shape != grid.shape:
            raise ValueError(f"fire map shape {self._fire.shape} != grid {grid.shape}")
        kernels = {
            n: k for n, k in self.kernels.all().items() if priority or n not in PRIORITY_KERNELS
        }
        self._kept = kernels
        self._widths = {n: dilation.half_widths(k) for n, k in kernels.items()}
        #: per kernel, the fire map dilated by it (True: a fire cell lies under the kernel)
        self._near = {n: convolve_count(self._fire, k) > 0 for n, k in kernels.items()}
        self._aug = self._near["augmentation"]
        if va_counts and int(kernels["va_area"].sum()) > np.iinfo(np.int16).max:
            raise ValueError("the VA-area kernel holds more cells than an int16 count can")
        #: the VA-area counts, or an empty map when not kept (``va_counts``)
        self._va_counts = (
            convolve_count(self._fire, kernels["va_area"]).astype(np.int16)
            if va_counts else np.zeros((0, 0), dtype=np.int16)
        )  # fmt: skip
        self._has_priority = priority
        #: the whole priority map and its window (``priority_bounds``), of a map version
        self._whole_priority: _WholePriority | None = None
        rows, cols = np.nonzero(self._fire)
        self._n = 0
        self._sum_r = self._sum_c = 0  # exact: Python ints
        #: (r0, r1, c0, c1): a half-open window holding every fire cell (widened as cells
        #: come on fire; a correction leaves it as it was)
        self._fire_box = (grid.rows, 0, grid.cols, 0)
        self._tally(rows.astype(np.int64), cols.astype(np.int64), +1)
        self.version = 0  #: bumped whenever the map changes
        #: told the cells every change set and cleared (the offline engine's metrics)
        self.observer: ChangeObserver | None = None
        self._aug_cells = int(np.count_nonzero(self._aug))  #: kept by ``_dilate``, ``_erode``
        #: the fire map's bits (``packed_bits``), kept by every change once asked for
        self._packed: npt.NDArray[np.uint8] | None = None
        self._make_views()

    def _make_views(self) -> None:
        # Read-only views, made once (the maps change in place): the maps belong to this
        # object, and the brain reads two of them every control step.
        self._fire_view, self._aug_view = _readonly(self._fire), _readonly(self._aug)
        self._clearance = (
            self._aug_view, (self.kernels.radii.augmentation + 0.5) * self.grid.cell_m
        )  # fmt: skip

    def packed_bits(self) -> bytes:
        """The fire map as bits, row-major (``messages.pack_map``: a snapshot's). Packed
        whole on the first call; from then on every change sets or clears its bits, so a
        snapshot of a large map costs a copy, not a pass over the map."""
        if self._packed is None:
            self._packed = np.packbits(self._fire.reshape(-1))
        return self._packed.tobytes()

    def adopt(self, fire: BoolMap, augmentation: BoolMap) -> None:
        """Keep the fire and augmentation maps in the arrays given (a brain's rows of a
        team's, ``team_control.TeamRows``), their contents copied in: views of the maps
        taken before then are of the old arrays."""
        for into, now in ((fire, self._fire), (augmentation, self._aug)):
            if into.shape != now.shape or into.dtype != now.dtype:
                raise ValueError(f"a {into.dtype} {into.shape} map, not {now.dtype} {now.shape}")
            into[...] = now
        self._fire = fire
        self._aug = self._near["augmentation"] = augmentation
        self._make_views()

    def __getstate__(self) -> dict[str, object]:
        """A copy (``copy.deepcopy``, pickling) is not observed: the observer stays behind.
        The views are made anew for the copy's own arrays."""
        state = self.__dict__.copy()
        state["observer"] = None
        state["_whole_priority"] = None
        for view in ("_fire_view", "_aug_view", "_clearance"):
            del state[view]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._make_views()

    @property
    def fire(self) -> BoolMap:
        return self._fire_view

    @property
    def augmentation(self) -> BoolMap:
        return self._aug_view

    @property
    def va_counts(self) -> npt.NDArray[np.int16]:
        """The VA-area kernel's fire-cell count at every cell, or an empty (0, 0) map when
        these maps do not keep it (``va_counts=False``: placement sums the gradient)."""
        return _readonly(self._va_counts)

    @property
    def va_widths(self) -> npt.NDArray[np.int64]:
        """The VA-area kernel's row half-widths (``dilation``): placement sums its fire-count
        gradient from the fire map with them."""
        return self._widths["va_area"]

    @property
    def va_area(self) -> BoolMap:
        """A whole-grid pass on each access: not for a control loop; the brain asks
        ``va_reach_at``, the GA ``within_va_reach``."""
        return _readonly(~self._fire & self._near["va_area"])

    @property
    def has_priority(self) -> bool:
        return self._has_priority

    def _check_priority(self) -> None:
        if not self._has_priority:
            raise LookupError("these maps were built without the priority map (priority=False)")

    @property
    def priority(self) -> npt.NDArray[np.float32]:
        """The whole priority map, derived once per map version (the truth's metrics): zero
        but in the rows and columns its two dilations reach (``priority_bounds``)."""
        return self._priority_and_bounds()[0]

    @property
    def priority_bounds(self) -> tuple[int, int, int, int]:
        """(r0, r1, c0, c1): the half-open window of rows and columns outside which the
        priority map is zero (empty when the map holds no fire)."""
        return self._priority_and_bounds()[1]

    def _priority_and_bounds(
        self,
    ) -> tuple[npt.NDArray[np.float32], tuple[int, int, int, int]]:  # fmt: skip
        self._check_priority()
        if self._whole_priority is None or self._whole_priority[0] != self.version:
            ring, near = self._near["adjacent"], self._near["monitoring"]
            rows = np.flatnonzero(ring.any(axis=1) | near.any(axis=1))
            cols = np.flatnonzero(ring.any(axis=0) | near.any(axis=0))
            whole = np.zeros(self.grid.shape, dtype=np.float32)
            bounds = (0, 0, 0, 0)
            if rows.size:
                bounds = (int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1)
                r0, r1, c0, c1 = bounds
                whole[r0:r1, c0:c1] = priority_window(self._fire, ring, near, *bounds)
            self._whole_priority = (self.version, _readonly(whole), bounds)
        return self._whole_priority[1], self._whole_priority[2]

    @property
    def priority_windows(self) -> PriorityWindows:
        """The priority map window by window (``PriorityWindows``): a brain's refinement."""
        self._check_priority()
        return PriorityWindows(self._fire, self._near["adjacent"], self._near["monitoring"])

    @property
    def fire_cells(self) -> int:
        return self._n

    @property
    def augmentation_window(self) -> tuple[int, int, int, int]:
        """(r0, r1, c0, c1): a half-open window holding every cell of the augmentation map
        (the fire's, widened by the kernel; it may hold more); empty without fire."""
        r0, r1, c0, c1 = self._fire_box
        if r0 >= r1:
            return (0, 0, 0, 0)
        h = self.kernels.augmentation.shape[0] // 2
        g = self.grid
        return (max(0, r0 - h), min(g.rows, r1 + h), max(0, c0 - h), min(g.cols, c1 + h))

    @property
    def augmentation_cells(self) -> int:
        """Cells in the augmentation map (kept up to date with each change)."""
        return self._aug_cells

    def centre_m(self) -> tuple[float, float] | None:
        """(east_m, north_m) of the fire's centre of gravity (sec. 5.2.1), None if no fire."""
        if self._n == 0:
            return None
        r, c = self._sum_r / self._n, self._sum_c / self._n
        return ((c + 0.5) * self.grid.cell_m, (r + 0.5) * self.grid.cell_m)

    def _sample(self, layer: npt.NDArray, points: npt.NDArray[np.float64]) -> npt.NDArray:
        """``layer`` at the cells under (N, 2) east/north points; 0/False outside the grid."""
        rows, cols = self.grid.cell_of(points[..., 0], points[..., 1])
        inside = self.grid.inside(rows, cols)
        out = np.zeros(rows.shape, dtype=layer.dtype)
        out[inside] = layer[rows[inside], cols[inside]]
        return out

    def in_augmentation(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """Whether each point lies in the fire augmentation map."""
        return self._sample(self._aug, points)

    def within_va_reach(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """Whether each point is within (d_mon + r_cov) of fire, fire cells included."""
        return self._sample(self._near["va_area"], points)

    # Point queries for one point (the brain): the same cells as the array queries above.
    def _cell(self, east_m: float, north_m: float) -> tuple[int, int] | None:
        r, c = self.grid.cell_of_point(east_m, north_m)
        return (r, c) if 0 <= r < self.grid.rows and 0 <= c < self.grid.cols else None

    def augmented_at(self, east_m: float, north_m: float) -> bool:
        """``in_augmentation`` of one point."""
        cell = self._cell(east_m, north_m)
        return cell is not None and bool(self._aug[cell])

    def nearest_fire(
        self, east_m: float, north_m: float, within_m: float
    ) -> tuple[float, float] | None:
        """(east_m, north_m) of the centre of the fire cell nearest the point, looked for
        within ``within_m`` of it; None if none is that near."""
        cell, grid = self.grid.cell_m, self.grid
        r, c = grid.cell_of_point(east_m, north_m)
        k = math.ceil(within_m / cell)
        r0, r1 = max(0, r - k), min(grid.rows, r + k + 1)
        c0, c1 = max(0, c - k), min(grid.cols, c + k + 1)
        if r0 >= r1 or c0 >= c1:
            return None
        rows, cols = np.nonzero(self._fire[r0:r1, c0:c1])
        if rows.size == 0:
            return None
        fe, fn = (cols + c0 + 0.5) * cell, (rows + r0 + 0.5) * cell
        d2 = (fe - east_m) ** 2 + (fn - north_m) ** 2
        i = int(np.argmin(d2))
        if d2[i] > within_m * within_m:
            return None
        return float(fe[i]), float(fn[i])

    def fire_clearance(self) -> tuple[BoolMap, float]:
        """The augmentation map and how far its False cells are from fire: no fire cell
        centre lies within that distance of their centre (the kernel holds every offset up
        to ``R + 0.5`` cells, ``disc_kernel``). For ``avoidance.fire_safe_turn``."""
        return self._clearance

    def va_reach_at(self, east_m: float, north_m: float) -> bool:
        """``within_va_reach`` of one point."""
        cell = self._cell(east_m, north_m)
        return cell is not None and bool(self._near["va_area"][cell])

    def apply(
        self, on_ids: npt.ArrayLike = (), off_ids: npt.ArrayLike = ()
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """Set cells on fire / clear them (corrections); return the ids that changed.

        Idempotent: a cell already in the requested state is not a change. Ids outside the
        grid raise ``ValueError``. A cell both set and cleared in one call ends cleared.
        """
        on = self._valid(on_ids)
        off = self._valid(off_ids)
        flat = self._fire.reshape(-1)
        if off.size:
            on = np.setdiff1d(on, off)
        on = on[~flat[on]]
        off = off[flat[off]]
        if on.size == 0 and off.size == 0:
            return on, off
        flat[on] = True
        flat[off] = False
        if self._packed is not None:
            _repack(self._packed, on, off)
        self.version += 1
        if on.size:  # each change's rows and columns, once for the tally and the dilations
            rows, cols = self.grid.rowcol(on)
            self._tally(rows, cols, +1)
            self._dilate(rows, cols)
        if off.size:
            rows, cols = self.grid.rowcol(off)
            self._tally(rows, cols, -1)
            self._erode(rows, cols)
        if self.observer is not None:
            self.observer(on, off)
        return on, off

    def apply_each(self, changes: Sequence[tuple[npt.ArrayLike, npt.ArrayLike]]) -> int:
        """``apply`` of each (on, off) in turn, as one update: the maps and the observer's
        counts of the changes' net effect, which is what they end in (for each cell, the
        last change naming it decides: off over on within a change). A change with ids
        outside the grid is left out, as ``apply`` refuses it; returns how many were."""
        if not changes:
            return 0
        ons = [np.asarray(on, dtype=np.int64).reshape(-1) for on, _ in changes]
        if all(len(off) == 0 for _, off in changes):  # the fire spread: one array of them all
            on = np.concatenate(ons)
            if on.size == 0 or (on.min() >= 0 and on.max() < self.grid.size):
                self.apply(on)
                return 0
        offs = [np.asarray(off, dtype=np.int64).reshape(-1) for _, off in changes]
        every = np.concatenate([*ons, *offs, np.zeros(1, np.int64)])
        left_out = 0
        if every.min() < 0 or every.max() >= self.grid.size:  # rare: find the culprits
            keep = [k for k in range(len(changes)) if self._in_grid(ons[k], offs[k])]
            left_out = len(changes) - len(keep)
            ons, offs = [ons[k] for k in keep], [offs[k] for k in keep]
        if not ons:
            return left_out
        named = [a for on, off in zip(ons, offs, strict=True) for a in (on, off)]
        ids = np.concatenate(named)
        lit = np.repeat(np.tile([True, False], len(ons)), [a.size for a in named])
        cells, last = np.unique(ids[::-1], return_index=True)  # the last naming of each
        final = lit[::-1][last]
        self.apply(cells[final], cells[~final])
        return left_out

    def _in_grid(self, *ids: npt.NDArray[np.int64]) -> bool:
        return all(a.size == 0 or (a.min() >= 0 and a.max() < self.grid.size) for a in ids)

    def _valid(self, ids: npt.ArrayLike) -> npt.NDArray[np.int64]:
        a = np.asarray(ids, dtype=np.int64).reshape(-1)
        if a.size > 1 and not (a[1:] > a[:-1]).all():  # cameras send sorted ids: skip
            a = np.unique(a)
        if a.size and (a[0] < 0 or a[-1] >= self.grid.size):
            raise ValueError(f"cell id out of range 0..{self.grid.size - 1}")
        return a

    def _tally(self, rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64], sign: int) -> None:
        """The fire's cell count and sums of rows and columns (its centre of gravity), for
        the cells at ``rows``, ``cols`` set (``sign`` +1) or cleared (-1), and its window."""
        if rows.size == 0:
            return
        sum_r, sum_c, r_lo, r_hi, c_lo, c_hi = _extent(rows, cols)
        self._n += sign * int(rows.size)
        self._sum_r += sign * sum_r
        self._sum_c += sign * sum_c
        if sign > 0:
            r0, r1, c0, c1 = self._fire_box
            self._fire_box = (min(r0, r_lo), max(r1, r_hi + 1), min(c0, c_lo), max(c1, c_hi + 1))

    def _dilate(self, rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64]) -> None:
        """Cells come on fire (at ``rows``, ``cols``): each dilation gains their kernels."""
        for name, near in self._near.items():
            turned = dilation.or_discs(near, rows, cols, self._widths[name], self._fire)
            if name == "augmentation":
                self._aug_cells += turned
        if self._va_counts.size:
            dilation.add_discs(self._va_counts, rows, cols, self._widths["va_area"], 1)

    def _erode(self, rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64]) -> None:
        """Cells cleared (at ``rows``, ``cols``): each dilation convolved afresh in the
        window their kernel reaches (reading the fire one kernel further out)."""
        if self._va_counts.size:
            dilation.add_discs(self._va_counts, rows, cols, self._widths["va_area"], -1)
        box = (int(rows.min()), int(rows.max()), int(cols.min()), int(cols.max()))
        for name, near in self._near.items():
            kernel = self._kept[name]
            h = kernel.shape[0] // 2
            win = self._window(box, h)
            rows_in, cols_in = win
            reach = self._window((rows_in.start, rows_in.stop - 1, cols_in.start,
                                  cols_in.stop - 1), h)  # fmt: skip
            r0, c0 = rows_in.start - reach[0].start, cols_in.start - reach[1].start
            inner = (slice(r0, r0 + rows_in.stop - rows_in.start),
                     slice(c0, c0 + cols_in.stop - cols_in.start))  # fmt: skip
            fresh = (convolve_count(self._fire[reach], kernel) > 0)[inner]
            if name == "augmentation":
                self._aug_cells += int(np.count_nonzero(fresh)) - int(
                    np.count_nonzero(near[win])
                )  # fmt: skip
            near[win] = fresh

    def _window(self, box: tuple[int, int, int, int], h: int) -> tuple[slice, slice]:
        """The cells within ``h`` rows and columns of the (row_lo, row_hi, col_lo, col_hi)
        box, clipped to the grid."""
        r0, r1 = max(0, box[0] - h), min(self.grid.rows, box[1] + h + 1)
        c0, c1 = max(0, box[2] - h), min(self.grid.cols, box[3] + h + 1)
        return slice(r0, r1), slice(c0, c1)


@numba.njit(cache=True, nogil=True)
def _extent(rows, cols):
    """(sum of ``rows``, of ``cols``, their lowest and highest row, column): one pass."""
    sum_r = sum_c = 0
    r_lo, r_hi, c_lo, c_hi = rows[0], rows[0], cols[0], cols[0]
    for k in range(rows.shape[0]):
        r, c = rows[k], cols[k]
        sum_r += r
        sum_c += c
        r_lo, r_hi = min(r_lo, r), max(r_hi, r)
        c_lo, c_hi = min(c_lo, c), max(c_hi, c)
    return sum_r, sum_c, r_lo, r_hi, c_lo, c_hi


@numba.njit(cache=True, nogil=True)
def _repack(packed, on, off):
    """Set the bits of cells ``on``, then clear those of ``off``, in ``np.packbits``'s
    layout (a cell's bit: byte id // 8, from the high bit down)."""
    for k in on:
        b = k >> 3
        packed[b] = packed[b] | np.uint8(128 >> (k & 7))
    for k in off:
        b = k >> 3
        packed[b] = packed[b] & np.uint8(255 - (128 >> (k & 7)))


def _readonly(a: npt.NDArray) -> npt.NDArray:
    v = a.view()
    v.flags.writeable = False
    return v
