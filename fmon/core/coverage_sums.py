"""The coverage metrics' sums over the monitoring area (sec. 6.2), compiled, for
``metrics``: the cells within r_cov of a set of VAs, the weights of those or of the cells
seen lately, and the footprints' efficiency. A priority map's values (0, float32 0.2, 1)
are multiples of 2^-26, so each sum is exact in whatever order it is taken: the same
floats as numpy's sums of the same cells. Pure: numpy, numba, math.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fmon.core.grid import disc_row


@numba.njit(cache=True, nogil=True)
def disc_mask(rows, cols, cell_m, points, radius, r2):
    """Per cell of the grid, whether its centre is within ``radius`` of one of the (N, 2)
    ``points`` (``r2``: its square, as ``metrics.disc_cells`` compares): each disc by row
    runs."""
    mask = np.zeros(rows * cols, dtype=np.bool_)
    for p in range(points.shape[0]):
        pe, pn = points[p, 0], points[p, 1]
        r_lo, c_lo = math.floor((pn - radius) / cell_m), math.floor((pe - radius) / cell_m)
        r_hi, c_hi = math.floor((pn + radius) / cell_m), math.floor((pe + radius) / cell_m)
        c0, c1 = max(0, c_lo), min(cols - 1, c_hi)
        for r in range(max(0, r_lo), min(rows, r_hi + 1)):
            dn = (r + 0.5) * cell_m - pn
            rest = r2 - dn * dn
            if rest < 0.0 or c0 > c1:  # no cell of this row: dn^2 + de^2 >= dn^2 > r2
                continue
            lo, hi = disc_row(pe, dn, cell_m, r2, math.sqrt(rest), c0, c1)
            for c in range(lo, hi + 1):
                mask[r * cols + c] = True
    return mask


@numba.njit(cache=True, nogil=True)
def discs_over(ids, rows, cols, cell_m, points, radius, r2):
    """``metrics.MonitoringArea.within`` of (N, 2) points: ``disc_mask`` at the cells ``ids``."""
    mask = disc_mask(rows, cols, cell_m, points, radius, r2)
    out = np.empty(ids.shape[0], dtype=np.bool_)
    for k in range(ids.shape[0]):
        out[k] = mask[ids[k]]
    return out


@numba.njit(cache=True, nogil=True)
def masked_sum(mask, ids, weight):
    """The summed ``weight`` of the cells ``ids`` that ``mask`` holds."""
    total = 0.0
    for k in range(ids.shape[0]):
        if mask[ids[k]]:
            total += weight[k]
    return total


@numba.njit(cache=True, nogil=True)
def recent_sum(last, ids, weight, since):
    """The summed ``weight`` of the cells ``ids`` last seen at ``since`` or later."""
    total = 0.0
    for k in range(ids.shape[0]):
        if last[ids[k]] >= since:
            total += weight[k]
    return total


@numba.njit(cache=True, nogil=True)
def efficiency(flat, ids):
    """``metrics.coverage_efficiency`` over the footprints' ids, concatenated: one sum over
    every footprint, and the union as a mask over the span of ids the footprints touch (a
    few rows of the grid)."""
    individual = 0.0
    for i in ids:
        individual += np.float64(flat[i])
    if individual <= 0.0:
        return 1.0
    lo, hi = ids.min(), ids.max()
    seen = np.zeros(hi - lo + 1, dtype=np.bool_)
    union = 0.0
    for i in ids:
        if not seen[i - lo]:
            seen[i - lo] = True
            union += np.float64(flat[i])
    return union / individual
