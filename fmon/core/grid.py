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
