"""Figures (matplotlib, Agg backend). Not part of the pure core."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
from matplotlib.colors import ListedColormap

from fmon.core.fire_spread import CellState
from fmon.core.grid import Grid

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


def _draw_fire(ax, grid: Grid, state: npt.NDArray[np.uint8], rs: slice, cs: slice) -> tuple:
    """Draw the cropped fire state in local metres; return the extent."""
    sub = state[rs, cs]
    r0, c0 = rs.start or 0, cs.start or 0
    extent = (
        c0 * grid.cell_m, (c0 + sub.shape[1]) * grid.cell_m,
        r0 * grid.cell_m, (r0 + sub.shape[0]) * grid.cell_m,
    )  # fmt: skip
    ax.imshow(sub, origin="lower", cmap=_STATE_COLOURS, vmin=0, vmax=3, extent=extent,
              interpolation="nearest")  # fmt: skip
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    return extent


def _save(fig, out: Path, title: str, dpi: int = 110) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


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
        _draw_fire(ax, grid, state, rs, cs)
        ax.set_title(label)
    return _save(fig, out, title)


def run_tracks(grid: Grid, result, out: Path, title: str) -> Path:
    """Fire at the end with VA and UAV trajectories (like the paper's figs. 6-7)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 6))
    rs, cs = _crop([result.fire_end], pad=70)
    for ax, key, label in ((axes[0], "va", "virtual agents"), (axes[1], "uav", "UAVs")):
        extent = _draw_fire(ax, grid, result.fire_end, rs, cs)
        pts = result.tracks[key]
        for i in range(pts.shape[1]):
            line = ax.plot(pts[:, i, 0], pts[:, i, 1], lw=0.8, label=f"{i}")[0]
            seen = np.flatnonzero(np.isfinite(pts[:, i, 0]))
            if seen.size:  # a dot where it is at the end; a cross where a lost UAV left
                end = seen[-1]
                mark = "o" if end == len(pts) - 1 else "x"
                ax.plot(pts[end, i, 0], pts[end, i, 1], mark, color=line.get_color(), ms=6)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_title(f"{label} trajectories")
        ax.set_aspect("equal")
    axes[0].legend(title="UAV", fontsize=7, loc="upper right")
    return _save(fig, out, title)


def metric_curves(curves: dict[str, list[dict[str, float]]], out: Path, title: str) -> Path:
    """The six metrics over time, one line per run or experiment (like figs. 8-12)."""
    names = [
        ("va_coverage", "VA coverage"), ("uav_coverage", "UAV coverage"),
        ("uav_coverage_efficiency", "UAV coverage efficiency"),
        ("fire_inaccuracy", "fire inaccuracy (cells)"),
        ("conflicts", "conflicts (cumulative)"), ("collisions", "collisions (cumulative)"),
    ]  # fmt: skip
    fig, axes = plt.subplots(2, 3, figsize=(15, 8))
    for ax, (key, label) in zip(axes.flat, names, strict=True):
        for name, series in curves.items():
            ax.plot([row["t"] for row in series], [row[key] for row in series], label=name, lw=1)
        ax.set_title(label)
        ax.set_xlabel("time (s)")
        if "coverage" in key:
            ax.set_ylim(0, 1.05)
        else:  # counts: from 0, whole numbers (an all-zero curve sits on the axis)
            ax.set_ylim(bottom=0, top=max(1.0, ax.get_ylim()[1]))
            ax.yaxis.get_major_locator().set_params(integer=True)
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    return _save(fig, out, title, dpi=100)


def safety_bars(rows: list[dict], out: Path, title: str) -> Path:
    """Conflicts and collisions per experiment, mean over repetitions (like fig. 12)."""
    names = [str(r["experiment"]) for r in rows]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.bar(x - 0.2, [r["final_conflicts"] for r in rows], 0.4, label="conflicts")
    ax.bar(x + 0.2, [r["final_collisions"] for r in rows], 0.4, label="collisions")
    ax.set_xticks(x, names)
    ax.set_ylabel("per run (mean)")
    ax.legend()
    return _save(fig, out, title, dpi=100)
