"""The ideal downward camera of each UAV (paper sec. 3.2, eq. 2-3).

The camera sits on a gimbal that keeps it pointing straight down; its footprint is a square
of side ``width_fov`` centred under the UAV and turned with the UAV's heading (a square
sensor: the paper gives one angle only). Its detector is ideal: it reports the true
on-fire state of every cell whose centre lies in the footprint (sec. 6.1).

A note on the paper's numbers: eq. 3 with 1.047 rad at 300 m gives 346.3 m, not the
305.65 m the text quotes; 305.65 m (and r_cov = 302.8 m, used by the paper throughout)
follows from eq. 3 for 0.94231 rad (54 deg). The bundled missions keep the paper's geometry
by carrying 0.94231 rad; eq. 3 itself is applied exactly.

Pure: numpy and numba only.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

from fmon.core.grid import Grid


def footprint_width_m(alt_m: float, hfov_rad: float) -> float:
    """Width of the camera footprint on the ground (eq. 3)."""
    return 2.0 * alt_m * math.tan(hfov_rad / 2.0)


def coverage_radius_m(loiter_radius_m: float, width_fov_m: float) -> float:
    """Radius covered during one loiter circle (eq. 2); needs width/2 > r_l."""
    return loiter_radius_m + width_fov_m / 2.0


def footprint_cells(
    grid: Grid, east_m: float, north_m: float, yaw_rad: float, width_m: float
) -> npt.NDArray[np.int64]:
    """Flat ids of the in-grid cells whose centres the camera sees.

    ``yaw_rad`` is the paper's heading (counter-clockwise from east); the footprint square
    has its sides along and across the heading.
    """
    half = width_m / 2.0
    cos_y, sin_y = math.cos(yaw_rad), math.sin(yaw_rad)
    # the rotated square's bounding box (a hair wider: the test below rounds too), not the
    # circle around it: ~20% fewer candidate cells on average over headings
    reach = half * (abs(cos_y) + abs(sin_y)) + 1e-6
    r_lo, c_lo = grid.cell_of_point(east_m - reach, north_m - reach)
    r_hi, c_hi = grid.cell_of_point(east_m + reach, north_m + reach)
    r_lo, c_lo = max(0, r_lo), max(0, c_lo)
    r_hi, c_hi = min(grid.rows - 1, r_hi), min(grid.cols - 1, c_hi)
    if r_lo > r_hi or c_lo > c_hi:
        return np.empty(0, dtype=np.int64)
    return _footprint(r_lo, r_hi, c_lo, c_hi, grid.cols, grid.cell_m, east_m, north_m, cos_y,
                      sin_y, half)  # fmt: skip


@numba.njit(cache=True, nogil=True)
def _footprint(r_lo, r_hi, c_lo, c_hi, n_cols, cell_m, east_m, north_m, cos_y, sin_y, half):
    """The ids of the cells of rows ``r_lo..r_hi`` and columns ``c_lo..c_hi`` whose centres
    lie within ``half`` of (east, north) along and across the heading (cos, sin), row-major
    as ``np.nonzero`` orders them (every UAV's every camera frame: one compiled call)."""
    out = np.empty((r_hi - r_lo + 1) * (c_hi - c_lo + 1), dtype=np.int64)
    k = 0
    for r in range(r_lo, r_hi + 1):
        dy = (r + 0.5) * cell_m - north_m
        for c in range(c_lo, c_hi + 1):
            dx = (c + 0.5) * cell_m - east_m
            if abs(dx * cos_y + dy * sin_y) <= half and abs(-dx * sin_y + dy * cos_y) <= half:
                out[k] = r * n_cols + c
                k += 1
    return out[:k]


def detect(
    true_on_fire: npt.NDArray[np.bool_], ids: npt.NDArray[np.int64]
) -> npt.NDArray[np.bool_]:
    """Ideal detector: the true on-fire state of the seen cells (same order as ``ids``)."""
    return true_on_fire.reshape(-1)[ids]


AMBIENT_C = 20.0
PLUME_PEAK_C = 1200.0  #: reading right above a fully burning area at ground level
PLUME_DECAY_M = 150.0  #: e-folding height of the plume temperature
PLUME_RADIUS_M = 60.0  #: radius of the area under the UAV that heats it


def thermometer(
    grid: Grid, burning: npt.NDArray[np.bool_], east_m: float, north_m: float, alt_m: float
) -> float:
    """Air temperature at the UAV, degrees C: a simple plume model (sec. 3, 5.3.3).

    ``AMBIENT + PEAK * (burning fraction within PLUME_RADIUS below) * exp(-alt / DECAY)``:
    about 180 C at 300 m over a fully burning patch, ambient away from burning cells.
    """
    r = math.ceil(PLUME_RADIUS_M / grid.cell_m)
    row, col = grid.cell_of_point(east_m, north_m)
    r0, r1 = max(0, row - r), min(grid.rows, row + r + 1)
    c0, c1 = max(0, col - r), min(grid.cols, col + r + 1)
    if r0 >= r1 or c0 >= c1:
        return AMBIENT_C
    fraction = _share(burning, r0, r1, c0, c1)
    return AMBIENT_C + PLUME_PEAK_C * fraction * math.exp(-max(alt_m, 0.0) / PLUME_DECAY_M)


@numba.njit(cache=True, nogil=True)
def _share(cells, r0, r1, c0, c1):
    """The share of set cells in the window (one compiled call: every UAV's every step)."""
    count = 0
    for r in range(r0, r1):
        for c in range(c0, c1):
            if cells[r, c]:
                count += 1
    return count / ((r1 - r0) * (c1 - c0))
