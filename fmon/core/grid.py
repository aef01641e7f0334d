"""The mission grid: cell indices <-> local east/north metres (paper sec. 3).

Frames (docs/architecture.md): cell ``(row, col)``, row 0 is the southern-most row and col 0 the
western-most column; the local frame is east/north metres from the grid's south-west corner.
A cell's position is its centre. Flat cell ids are ``row * cols + col`` (int32 on the wire).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


class TiledCells:
    """One float32 per cell of a grid, ``fill`` until written, stored in square tiles made on
    their first write: a UAV's camera sees a band along its path, not a 20 km area, so its
    per-cell record (when it last saw each cell) costs what it has seen. Indexed by arrays
    of flat cell ids, as a flat float32 array would be."""

    TILE = 32  #: cells along a tile's side (4 KiB a tile)

    def __init__(self, grid: Grid, fill: float) -> None:
        self._cols = grid.cols
        self._tile_cols = -(-grid.cols // self.TILE)
        tiles = -(-grid.rows // self.TILE) * self._tile_cols
        self._slot = np.full(tiles, -1, dtype=np.int64)  #: tile -> row of ``_pool``, or -1
        self.fill = np.float32(fill)
        self._pool = np.full((4, self.TILE * self.TILE), self.fill, dtype=np.float32)
        self.tiles = 0  #: tiles made so far

    def _split(self, ids: IntArray) -> tuple[IntArray, IntArray]:
        rows, cols = np.divmod(np.asarray(ids, dtype=np.int64), self._cols)
        t = self.TILE
        return (rows // t) * self._tile_cols + cols // t, (rows % t) * t + cols % t

    def __getitem__(self, ids: IntArray) -> npt.NDArray[np.float32]:
        tile, offset = self._split(ids)
        slot = self._slot[tile]
        out = np.full(slot.shape, self.fill, dtype=np.float32)
        made = slot >= 0
        out[made] = self._pool[slot[made], offset[made]]
        return out

    def __setitem__(self, ids: IntArray, value: float) -> None:
        tile, offset = self._split(ids)
        slot = self._slot[tile]
        missing = slot < 0
        if missing.any():  # tiles made on their first write
            new = np.unique(tile[missing])
            need = self.tiles + new.size
            if need > len(self._pool):  # double the pool, as a list grows
                grown = np.full((max(need, 2 * len(self._pool)), self._pool.shape[1]),
                                self.fill, dtype=np.float32)  # fmt: skip
                grown[: self.tiles] = self._pool[: self.tiles]
                self._pool = grown
            self._slot[new] = np.arange(self.tiles, need)
            self.tiles = need
            slot = self._slot[tile]
        self._pool[slot, offset] = value

    @property
    def nbytes(self) -> int:
        return self._slot.nbytes + self._pool.nbytes
