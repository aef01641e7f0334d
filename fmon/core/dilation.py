"""Dilation of a fire map by the paper's disc kernels (sec. 5.1), compiled by numba.

A disc kernel of half-size h is held as its row half-widths: offset ``dr`` in ``-h..h``
covers the columns ``-w[dr + h] .. w[dr + h]`` (``half_widths``). The disc is symmetric
under reflection and transposition, so the same widths serve its columns.

* ``or_discs`` sets every cell within the disc of each given cell (the incremental update
  of a dilated map when cells come on fire), and counts the cells it turned True; beside a
  fire cell, only the disc's far edge can be new;
  ``add_discs`` adds or takes one there (a count map's update).
* ``count_gradient`` is the central difference of the fire-cell count under the disc at a
  cell, east and north, without a count map: ``count(r, c + 1) - count(r, c - 1)`` keeps
  only the four cells at each row's ends, ``F(c + w) + F(c + w + 1) - F(c - w) - F(c - w -
  1)`` summed over the disc's rows, and likewise by columns. Cells outside the grid count
  0, as the paper's convolution with a constant border. Exact integers: the same gradient a
  whole count map gives, from the bool map alone (a UAV's maps of a 20 km fire keep no
  count maps: ``fire_map``).

Pure: numpy and numba only.
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt

_jit = numba.njit(cache=True, nogil=True)


def half_widths(kernel: npt.NDArray[np.uint8]) -> npt.NDArray[np.int64]:
    """(2h + 1,): per row offset of a disc ``kernel`` (``kernels.disc_kernel``), the
    half-width of its row (every disc row holds its centre column)."""
    h = kernel.shape[0] // 2
    rows = kernel.astype(bool)
    if kernel.shape != (2 * h + 1, 2 * h + 1) or not rows[:, h].all():
        raise ValueError("not a disc kernel of odd size with every row through its centre")
    if not (np.array_equal(rows, rows.T) and np.array_equal(rows, rows[::-1, ::-1])):
        raise ValueError("not a disc kernel: asymmetric (or_discs reads it by rows and columns)")
    widths = rows.sum(axis=1) // 2
    return np.ascontiguousarray(widths, dtype=np.int64)


@_jit
def _spans(
    r: int, c: int, widths: npt.NDArray[np.int64], n_rows: int, n_cols: int,
    out: npt.NDArray[np.int64],
) -> int:  # fmt: skip
    """The disc of ``widths`` round (r, c) clipped to the grid, as rows of ``out``: (row,
    first column, column past the last); returns how many rows it fills."""
    h = widths.shape[0] // 2
    k = 0
    for dr in range(-h, h + 1):
        i = r + dr
        if 0 <= i < n_rows:
            out[k, 0], out[k, 1] = i, max(0, c - widths[dr + h])
            out[k, 2] = min(n_cols, c + widths[dr + h] + 1)
            k += 1
    return k


@_jit
def or_discs(
    near: npt.NDArray[np.bool_], rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64],
    widths: npt.NDArray[np.int64], fire: npt.NDArray[np.bool_],
) -> int:  # fmt: skip
    """Set True every cell of ``near`` within the disc of ``widths`` round each (row, col),
    clipped to the grid; returns how many cells turned True.

    ``fire``: the map ``near`` dilates, the given cells already set in it (cells just come
    on fire), every other fire cell's disc already in ``near``. A given cell beside a fire
    cell whose disc is in needs only its disc's edge on the far side: the disc of (r, c)
    lies in that of (r, c - 1) but for the last cell of each row, (r + d, c + w_d), and
    likewise by columns (the disc is symmetric under transposition), 2h + 1 cells instead
    of the disc's ~3h^2: a spreading front's cells all have such a neighbour. With the
    cells in row-major order, the neighbour before a cell (left, above) is in ``near``
    whether old or given; one after it only if old (not given)."""
    n_rows, n_cols = near.shape
    h = widths.shape[0] // 2
    ids = rows * n_cols + cols
    ordered = True
    for k in range(1, ids.shape[0]):
        ordered = ordered and ids[k] > ids[k - 1]
    spans = np.empty((widths.shape[0], 3), dtype=np.int64)
    turned = 0
    for k in range(rows.shape[0]):
        r, c = rows[k], cols[k]
        side = _dilated_side(fire, ids, k, r, c) if ordered else 0
        if side == 0:  # the whole disc
            for s in range(_spans(r, c, widths, n_rows, n_cols, spans)):
                i = spans[s, 0]
                for j in range(spans[s, 1], spans[s, 2]):
                    if not near[i, j]:
                        near[i, j] = True
                        turned += 1
            continue
        for d in range(-h, h + 1):  # the edge away from the dilated neighbour
            w = widths[d + h]
            if side == 1:
                i, j = r + d, c + w
            elif side == 2:
                i, j = r + w, c + d
            elif side == 3:
                i, j = r + d, c - w
            else:
                i, j = r - w, c + d
            if 0 <= i < n_rows and 0 <= j < n_cols and not near[i, j]:
                near[i, j] = True
                turned += 1
    return turned


@_jit
def _dilated_side(fire, ids, k, r, c):
    """``or_discs``: which neighbour of given cell ``k`` at (r, c) has its disc in ``near``
    already: 1 left, 2 above, 3 right, 4 below, 0 none."""
    n_rows, n_cols = fire.shape
    if c > 0 and fire[r, c - 1]:
        return 1
    if r > 0 and fire[r - 1, c]:
        return 2
    if (
        c + 1 < n_cols
        and fire[r, c + 1]
        and not (k + 1 < ids.shape[0] and ids[k + 1] == ids[k] + 1)
    ):
        return 3
    if r + 1 < n_rows and fire[r + 1, c]:
        below = ids[k] + n_cols
        at = np.searchsorted(ids, below)
        if not (at < ids.shape[0] and ids[at] == below):
            return 4
    return 0


@_jit
def _at(fire: npt.NDArray[np.bool_], i: int, j: int) -> int:
    """1 for a fire cell, 0 for any other or one outside the grid."""
    if 0 <= i < fire.shape[0] and 0 <= j < fire.shape[1] and fire[i, j]:
        return 1
    return 0


@_jit
def count_gradient(
    fire: npt.NDArray[np.bool_], widths: npt.NDArray[np.int64], r: int, c: int
) -> tuple[int, int]:
    """``(count(r, c + 1) - count(r, c - 1), count(r + 1, c) - count(r - 1, c))``, where
    ``count`` is the number of fire cells under the disc of ``widths`` centred on a cell;
    for a cell a cell inside the grid's edge (the four neighbours inside it)."""
    h = widths.shape[0] // 2
    g_east = g_north = 0
    for d in range(-h, h + 1):
        w = widths[d + h]
        g_east += (_at(fire, r + d, c + w) + _at(fire, r + d, c + w + 1)
                   - _at(fire, r + d, c - w) - _at(fire, r + d, c - w - 1))  # fmt: skip
        g_north += (_at(fire, r + w, c + d) + _at(fire, r + w + 1, c + d)
                    - _at(fire, r - w, c + d) - _at(fire, r - w - 1, c + d))  # fmt: skip
    return g_east, g_north


@_jit
def add_discs(
    counts: npt.NDArray[np.int16], rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64],
    widths: npt.NDArray[np.int64], sign: int,
) -> None:  # fmt: skip
    """Add ``sign`` (+1 or -1) to every cell of ``counts`` within the disc of ``widths``
    round each (row, col), clipped to the grid: a count map's update as cells come on fire
    or are cleared."""
    spans = np.empty((widths.shape[0], 3), dtype=np.int64)
    for k in range(rows.shape[0]):
        n = _spans(rows[k], cols[k], widths, counts.shape[0], counts.shape[1], spans)
        for s in range(n):
            counts[spans[s, 0], spans[s, 1] : spans[s, 2]] += sign
