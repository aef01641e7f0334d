"""Figures (matplotlib, Agg backend). Not part of the pure core."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
from matplotlib.colors import ListedColormap

from fmon.grid import Grid
from fmon.simplane.fire_world import CellState

# Indexed by CellState: non-burnable grey, burnable pale green, burning red, burned black.
_STATE_COLOURS = ListedColormap(["#9e9e9e", "#eef5e6", "#e0201b", "#111111"])


def _crop(states: list[npt.NDArray[np.uint8]], pad: int) -> tuple[slice, slice]:
    fire = np.zeros_like(states[0], dtype=bool)
    for s in states:
        fire |= s >= CellState.BURNING
    if not fire.any():
        return slice(None), slice(None)
    rows = np.flatnonzero(fire.any(axis=1))
    cols = np.flatnonzero(fire.any(axis=0))
    half = max(rows[-1] - rows[0], cols[-1] - cols[0]) // 2 + pad
    rc, cc = (rows[0] + rows[-1]) // 2, (cols[0] + cols[-1]) // 2
    n_rows, n_cols = fire.shape
    return (
        slice(max(0, rc - half), min(n_rows, rc + half + 1)),
        slice(max(0, cc - half), min(n_cols, cc + half + 1)),
    )


def fire_states(
    grid: Grid,
    panels: list[tuple[str, npt.NDArray[np.uint8]]],
    out: Path,
    title: str,
    pad_cells: int = 40,
) -> Path:
    """Side-by-side pictures of fire states (burning red, burned black), like fig. 2."""
    rs, cs = _crop([s for _, s in panels], pad_cells)
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 5.0), squeeze=False)
    for ax, (label, state) in zip(axes[0], panels, strict=True):
        sub = state[rs, cs]
        r0 = rs.start or 0
        c0 = cs.start or 0
        extent = (
            c0 * grid.cell_m, (c0 + sub.shape[1]) * grid.cell_m,
            r0 * grid.cell_m, (r0 + sub.shape[0]) * grid.cell_m,
        )  # fmt: skip
        ax.imshow(
            sub, origin="lower", cmap=_STATE_COLOURS, vmin=0, vmax=3,
            extent=extent, interpolation="nearest",
        )  # fmt: skip
        ax.set_title(label)
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
    fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
