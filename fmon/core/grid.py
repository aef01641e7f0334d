"""The mission grid: cell indices <-> local east/north metres (paper sec. 3).

Frames (docs/architecture.md): cell ``(row, col)``, row 0 is the southern-most row and col 0 the
western-most column; the local frame is east/north metres from the grid's south-west corner.
A cell's position is its centre. Flat cell ids are ``row * cols + col`` (int32 on the wire).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Grid:
    """Geometry of the square-cell area of interest."""

    rows: int  #: cells south -> north
    cols: int  #: cells west -> east
    cell_m: float  #: side of one square cell, metres

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    @property
    def size(self) -> int:
        return self.rows * self.cols

    @property
    def width_m(self) -> float:
        return self.cols * self.cell_m

    @property
    def height_m(self) -> float:
        return self.rows * self.cell_m

    @property
    def centre_m(self) -> tuple[float, float]:
        """(east_m, north_m) of the middle of the area."""
        return (0.5 * self.width_m, 0.5 * self.height_m)

    def cell_centre_m(
        self, rows: npt.ArrayLike, cols: npt.ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """(east_m, north_m) of the centres of the given cells."""
        east = (np.asarray(cols, dtype=np.float64) + 0.5) * self.cell_m
        north = (np.asarray(rows, dtype=np.float64) + 0.5) * self.cell_m
        return east, north

    def disc(
        self, radius_m: float, centre_m: tuple[float, float] | None = None
    ) -> npt.NDArray[np.bool_]:
        """(rows, cols): the cells whose centres lie within ``radius_m`` of ``centre_m``
        (default: the middle of the area), e.g. a round fire."""
        east0, north0 = self.centre_m if centre_m is None else centre_m
        east, north = self.cell_centre_m(*np.mgrid[: self.rows, : self.cols])
        return np.hypot(east - east0, north - north0) < radius_m

    def cell_of(self, east_m: npt.ArrayLike, north_m: npt.ArrayLike) -> tuple[IntArray, IntArray]:
        """(row, col) of the cells containing the points (may lie outside the grid)."""
        col = np.floor(np.asarray(east_m, dtype=np.float64) / self.cell_m).astype(np.int64)
        row = np.floor(np.asarray(north_m, dtype=np.float64) / self.cell_m).astype(np.int64)
        return row, col

    def cell_of_point(self, east_m: float, north_m: float) -> tuple[int, int]:
        """``cell_of`` for one point, in plain ints (no numpy call: the per-frame path)."""
        return math.floor(north_m / self.cell_m), math.floor(east_m / self.cell_m)

    def inside(self, rows: npt.ArrayLike, cols: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        r, c = np.asarray(rows), np.asarray(cols)
        return (r >= 0) & (r < self.rows) & (c >= 0) & (c < self.cols)

    def ids(self, rows: npt.ArrayLike, cols: npt.ArrayLike) -> IntArray:
        """Flat cell ids of in-grid cells."""
        return np.asarray(rows, dtype=np.int64) * self.cols + np.asarray(cols, dtype=np.int64)

    def rowcol(self, ids: npt.ArrayLike) -> tuple[IntArray, IntArray]:
        return np.divmod(np.asarray(ids, dtype=np.int64), self.cols)


TILE = 32  #: ``TiledCells``' tiles' side, in cells (a constant of its compiled reads and writes)


class TiledCells:
    """One float32 per cell of a grid, ``fill`` until written, stored in square tiles made on
    their first write: a UAV's camera sees a band along its path, not a 20 km area, so its
    per-cell record (when it last saw each cell) costs what it has seen. Indexed by arrays
    of flat cell ids, as a flat float32 array would be."""

    TILE = TILE  #: cells along a tile's side (4 KiB a tile)

    def __init__(self, grid: Grid, fill: float) -> None:
        self._cols = grid.cols
        self._tile_cols = -(-grid.cols // self.TILE)
        tiles = -(-grid.rows // self.TILE) * self._tile_cols
        self._slot = np.full(tiles, -1, dtype=np.int64)  #: tile -> row of ``_pool``, or -1
        self.fill = np.float32(fill)
        self._pool = np.full((4, self.TILE * self.TILE), self.fill, dtype=np.float32)
        self.tiles = 0  #: tiles made so far

    def __getitem__(self, ids: IntArray) -> npt.NDArray[np.float32]:
        out = np.empty(len(ids), dtype=np.float32)
        _read(np.ascontiguousarray(ids, dtype=np.int64), self._cols, self._tile_cols,
              self._slot, self._pool, self.fill, out)  # fmt: skip
        return out

    def __setitem__(self, ids: IntArray, value: float) -> None:
        ids = np.ascontiguousarray(ids, dtype=np.int64)
        while True:  # tiles made on their first write, the pool doubled as a list grows
            self.tiles = _write(ids, np.float32(value), self._cols, self._tile_cols, self._slot,
                                self._pool, self.tiles)  # fmt: skip
            if self.tiles >= 0:
                return
            self.tiles = -self.tiles - 1  # the pool was full: the writes so far stand
            grown = np.full((2 * len(self._pool), self._pool.shape[1]), self.fill, np.float32)
            grown[: self.tiles] = self._pool[: self.tiles]
            self._pool = grown

    @property
    def nbytes(self) -> int:
        return self._slot.nbytes + self._pool.nbytes


@numba.njit(cache=True, nogil=True)
def _read(ids, cols, tile_cols, slot, pool, fill, out):
    """``TiledCells.__getitem__``: fills ``out``."""
    r = c = 0
    for k in range(ids.shape[0]):
        r, c, tile, at = _place(ids, k, r, c, cols, tile_cols)
        out[k] = fill if slot[tile] < 0 else pool[slot[tile], at]


@numba.njit(cache=True, nogil=True)
def _write(ids, value, cols, tile_cols, slot, pool, tiles):
    """``TiledCells.__setitem__``: the new number of tiles, or ``-(tiles + 1)`` when the
    pool is full before every cell is written (those before stand: the write repeats)."""
    r = c = 0
    for k in range(ids.shape[0]):
        r, c, tile, at = _place(ids, k, r, c, cols, tile_cols)
        if slot[tile] < 0:
            if tiles == pool.shape[0]:
                return -(tiles + 1)
            slot[tile] = tiles
            tiles += 1
        pool[slot[tile], at] = value
    return tiles


@numba.njit(cache=True, nogil=True)
def _place(ids, k, r, c, cols, tile_cols):
    """(row, column, tile, place in the tile) of cell ``ids[k]``; (r, c): the cell before's.
    The next column when it follows that one in its row (a camera's ids run along rows),
    else by division; the tiles' side ``TILE``, a constant (shifts, not divisions)."""
    if k > 0 and ids[k] == ids[k - 1] + 1 and c + 1 < cols:
        c += 1
    else:
        r, c = ids[k] // cols, ids[k] % cols
    return r, c, (r // TILE) * tile_cols + c // TILE, (r % TILE) * TILE + c % TILE


@numba.njit(cache=True, nogil=True)
def in_disc(c, pe, dn, cell_m, r2):
    """Whether the centre of the cell of column ``c``, in a row ``dn`` north of the point
    at east ``pe``, lies within the disc of squared radius ``r2`` (the metrics' test)."""
    de = (c + 0.5) * cell_m - pe
    return dn * dn + de * de <= r2


@numba.njit(cache=True, nogil=True)
def disc_row(pe, dn, cell_m, r2, half, c0, c1):
    """The columns (lo, hi; empty: lo > hi) of ``c0..c1`` whose cells pass ``in_disc`` in a
    row: from the disc's half-width ``half`` there, each end then moved to where the test
    itself flips. Exact: de^2 grows with the distance from the point (rounding keeps the
    order), so the cells that pass make one run, and the half-width puts each end within a
    cell of the run's."""
    lo = min(max(math.ceil((pe - half) / cell_m - 0.5), c0), c1 + 1)
    hi = max(min(math.floor((pe + half) / cell_m - 0.5), c1), lo - 1)
    while lo - 1 >= c0 and in_disc(lo - 1, pe, dn, cell_m, r2):
        lo -= 1
    while lo <= min(c1, hi + 1) and not in_disc(lo, pe, dn, cell_m, r2):
        lo += 1
    if lo > min(c1, hi + 1):
        return 1, 0  # none
    hi = max(hi, lo)
    while hi + 1 <= c1 and in_disc(hi + 1, pe, dn, cell_m, r2):
        hi += 1
    while hi > lo and not in_disc(hi, pe, dn, cell_m, r2):
        hi -= 1
    return lo, hi
