"""The true fire: a cellular automaton of wildfire spread (paper sec. 3.3).

Each cell is in one of four states (``CellState``). At every fire update a burning cell
tries to ignite each of its eight (Moore) neighbours that is burnable.

Two spread laws are offered:

* ``uniform`` — the paper's simplification: every burning neighbour ignites a burnable cell
  with the same probability ``p_spread``.
* ``alexandridis`` — Alexandridis et al. 2008 (the paper's ref. [21]):
  ``p_burn = p_h (1 + p_veg)(1 + p_den) p_w p_s`` clipped to 1, with
  ``p_w = exp(c1 V) exp(c2 V (cos(theta) - 1))`` (V wind speed in m/s, theta the angle between
  the spread direction, source -> target, and the direction the wind blows to) and
  ``p_s = exp(a theta_s)`` with the slope angle ``theta_s = atan(dE / l)`` in DEGREES,
  ``dE = E_target - E_source`` (uphill spreads faster) and ``l`` the cell size, or ``l sqrt(2)``
  for diagonal neighbours.

Burning duration (a documented departure from the paper). The paper says a burning cell
becomes burned after one step; with ``p_spread = 0.01`` such a fire dies out at once (each
cell would ignite on average 0.08 neighbours). Our reading, ``front_burns`` (the missions'
default): a burning cell with a burnable neighbour keeps burning; once none of its eight
neighbours is burnable it goes out after ``burn_steps`` updates (which then only sets how
long the plume lasts behind the front, ``camera.thermometer``). It is what spreading from
every on-fire cell gives, as the fire maps treat burning and burned alike (sec. 3.4).

Why not a fixed burning time (``front_burns = false``: every cell burns ``burn_steps``
updates, then goes out whatever is left beside it): at a small p a cell can outlast all of
its burning neighbours unlit, so the burned area keeps unburned pockets. They are
monitoring area of priority 1 (sec. 3.4) out of every camera's reach, and no placement
can then reach the coverage the paper reports. A front that burns leaves no pocket, only
cells the passing front has not reached yet (docs/results/readings.md has the figures).

Calibration: one constant, diagonal neighbours igniting with ``p_spread * 0.05``
(``diagonal_factor``; 0 is the von Neumann neighbourhood, 1 the full Moore one). Growth is
then nearly linear in p, where table 2's is not: no factor fits all three growth curves,
and 0.05 splits the error (``benchmarks/fire_growth.py``; docs/results/readings.md).

The Alexandridis law keeps its own constants (p_h = 0.58 is meant for cells that burn one
step): use it with ``burn_steps = 1`` and ``front_burns = false``.

Pure: no I/O (numpy, numba); randomness from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from fmon.core.grid import Grid

#: Moore neighbourhood offsets (d_row, d_col) from a target cell to its source neighbour.
NEIGHBOURS: tuple[tuple[int, int], ...] = (
    (-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1),
)  # fmt: skip


# Alexandridis et al. 2008 constants.
P_H = 0.58
WIND_C1 = 0.045
WIND_C2 = 0.131
SLOPE_A = 0.078


@dataclass(frozen=True, slots=True)
class SpreadLaw:
    """How the true fire spreads (sec. 3.3), resolved from a mission's ``[fire]``."""

    law: str  #: "uniform" (the paper's), "alexandridis" (Alexandridis et al. 2008) or
    #: "elliptical" (``fire_ellipse``: a head rate and Anderson 1983's shape)
    p_spread: float  #: uniform law: p per burning edge neighbour per update
    diagonal_factor: float  #: uniform law: diagonal p = p_spread * this
    burn_steps: int  #: updates a cell burns (with ``front_burns``: at least)
    front_burns: bool  #: a burning cell with a burnable neighbour does not burn out
    wind_speed_m_s: float = 0.0
    wind_toward_deg: float = 0.0  #: compass bearing the wind blows TO
    p_veg: float = 0.0
    p_den: float = 0.0
    slope_deg: float = 0.0  #: a planar slope
    uphill_toward_deg: float = 0.0  #: compass bearing of the uphill direction
    head_rate_m_min: float = 0.0  #: elliptical law: forward rate of spread
    update_s: float = 0.0  #: elliptical law: the time one fire update stands for
    rate_jitter: float = 0.0  #: elliptical law: the rates' variation between updates (gusts)


@dataclass(frozen=True, slots=True)
class FireStart:
    """Where the true fire starts and how big it is when the mission begins."""

    law: SpreadLaw
    ignition_cells: tuple[tuple[int, int], ...]  #: (row, col) of each fire lit
    initial_cells: int  #: grown from the ignitions before the mission begins
    #: (rows, cols): the fire when the mission begins (a perimeter), instead of ignitions
    perimeter: npt.NDArray[np.bool_] | None = None
    unburnable: npt.NDArray[np.bool_] | None = None  #: (rows, cols): ground that cannot burn


class CellState(enum.IntEnum):
    """State of one cell of the true fire (paper sec. 3.3)."""

    NON_BURNABLE = 0
    BURNABLE = 1
    BURNING = 2
    BURNED = 3


@dataclass(frozen=True, slots=True)
class Terrain:
    """Per-cell inputs of the Alexandridis spread law; arrays are (rows, cols)."""

    elevation_m: npt.NDArray[np.float64]  #: terrain height above any datum, metres
    p_veg: npt.NDArray[np.float64]  #: vegetation type factor (-1..1)
    p_den: npt.NDArray[np.float64]  #: vegetation density factor (-1..1)


@dataclass(frozen=True, slots=True)
class Wind:
    speed_m_s: float  #: wind speed V
    toward_east: float  #: unit vector (east component) of where the wind blows to
    toward_north: float  #: unit vector (north component)


def uniform_probabilities(p_spread: float, diagonal_factor: float) -> npt.NDArray[np.float32]:
    """The paper's uniform law, one p_burn per direction, shape (8,).

    Edge neighbours ignite with ``p_spread``, diagonal ones with ``p_spread * diagonal_factor``.
    """
    diag = np.array([dr != 0 and dc != 0 for dr, dc in NEIGHBOURS])
    return np.where(diag, p_spread * diagonal_factor, p_spread).astype(np.float32)


def alexandridis_probabilities(grid: Grid, terrain: Terrain, wind: Wind) -> npt.NDArray[np.float32]:
    """p_burn per spread direction and target cell, shape (8, rows, cols).

    Entry ``[k, r, c]`` is the probability that a burning cell at ``(r, c) + NEIGHBOURS[k]``
    ignites the burnable cell ``(r, c)`` in one update. Cells whose source lies outside the
    grid get 0.
    """
    rows, cols = grid.shape
    base = P_H * (1.0 + terrain.p_veg) * (1.0 + terrain.p_den)
    elev = terrain.elevation_m
    out = np.zeros((len(NEIGHBOURS), rows, cols), dtype=np.float32)
    for k, (dr, dc) in enumerate(NEIGHBOURS):
        # Spread direction source -> target is (-dr, -dc) in (north, east) cells.
        dist = np.hypot(dr, dc)
        cos_theta = (-dc * wind.toward_east - dr * wind.toward_north) / dist
        p_w = np.exp(WIND_C1 * wind.speed_m_s) * np.exp(
            WIND_C2 * wind.speed_m_s * (cos_theta - 1.0)
        )
        tr, sr = _overlap(rows, dr), _overlap(rows, -dr)
        tc, sc = _overlap(cols, dc), _overlap(cols, -dc)
        d_e = elev[tr, tc] - elev[sr, sc]
        theta_s_deg = np.degrees(np.arctan(d_e / (grid.cell_m * dist)))
        p = base[tr, tc] * p_w * np.exp(SLOPE_A * theta_s_deg)
        out[k, tr, tc] = np.clip(p, 0.0, 1.0)
    return out


def _overlap(n: int, d: int) -> slice:
    """Slice of target indices whose neighbour at offset ``d`` is inside ``[0, n)``."""
    return slice(max(0, -d), n - max(0, d))


class FireWorld:
    """The true state of the fire on the mission grid.

    ``p_dir`` is the per-direction p_burn: shape (8,) from ``uniform_probabilities`` or
    (8, rows, cols) from ``alexandridis_probabilities``. ``state`` changes only through
    ``ignite`` and ``step`` (the ``on_fire`` and ``burning`` masks are kept up to date by
    them, not re-derived from ``state`` on every read).
    """

    def __init__(
        self,
        grid: Grid,
        p_dir: npt.NDArray[np.float32],
        burn_steps: int,
        rng: np.random.Generator,
        state: npt.NDArray[np.uint8] | None = None,
        front_burns: bool = False,
    ) -> None:
        """``front_burns``: a burning cell with a burnable neighbour does not burn out
        (``burn_steps`` then only says when the cells behind the front go out)."""
        if burn_steps < 1:
            raise ValueError("burn_steps must be >= 1")
        self.grid = grid
        self.burn_steps = burn_steps
        self.front_burns = front_burns
        self._p = np.asarray(p_dir, dtype=np.float32)
        self._rng = rng
        if state is None:
            state = np.full(grid.shape, CellState.BURNABLE, dtype=np.uint8)
        self.state = state
        self.burn_age = np.zeros(grid.shape, dtype=np.int32)
        self.steps = 0
        self._masks: tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]] | None = None

    def _cached(self) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        if self._masks is None:
            self._masks = _frozen(*_masks_of(self.state))
        return self._masks

    def _refresh_masks(self, r0: int, r1: int, c0: int, c1: int) -> None:
        """New masks after a step that changed only the box: copies (a caller may hold the
        old ones), re-derived in the box alone (a whole-grid pass cost ~0.3 ms a step)."""
        on, burning = (m.copy() for m in self._cached())
        on[r0:r1, c0:c1], burning[r0:r1, c0:c1] = _masks_of(self.state[r0:r1, c0:c1])
        self._masks = _frozen(on, burning)

    @property
    def on_fire(self) -> npt.NDArray[np.bool_]:
        """Burning or burned: what counts as fire in the fire maps (sec. 3.4). Read-only."""
        return self._cached()[0]

    @property
    def burning(self) -> npt.NDArray[np.bool_]:
        return self._cached()[1]

    @property
    def fire_cells(self) -> int:
        return int(np.count_nonzero(self.on_fire))

    @property
    def burning_cells(self) -> int:
        return int(np.count_nonzero(self.burning))

    def ignite(self, row: int, col: int) -> None:
        self._masks = None
        if self.state[row, col] == CellState.BURNABLE:
            self.state[row, col] = CellState.BURNING
            self.burn_age[row, col] = 0

    def light(self, area: npt.NDArray[np.bool_]) -> None:
        """Set the burnable cells of ``area`` on fire as a fire of that perimeter is: its
        edge (cells next to burnable ground outside it, 8-neighbours) burning, the rest
        burned."""
        self._masks = None
        inside = area & (self.state != CellState.NON_BURNABLE)
        edge = _any_neighbour((self.state == CellState.BURNABLE) & ~inside)
        self.state[inside & edge] = CellState.BURNING
        self.burn_age[inside & edge] = 0
        self.state[inside & ~edge] = CellState.BURNED

    def step(self) -> npt.NDArray[np.int64]:
        """Advance one fire update; return the flat ids of cells that caught fire."""
        self.steps += 1
        burning = self.burning
        if not burning.any():
            return np.empty(0, dtype=np.int64)
        r0, r1, c0, c1 = _bbox(burning, pad=1, shape=self.grid.shape)
        sub_state = self.state[r0:r1, c0:c1]
        spatial = self._p.ndim == 3
        p = self._p if spatial else self._p.reshape(-1, 1, 1)
        draw = self._rng.random(sub_state.shape)
        new = np.empty(sub_state.shape, dtype=np.bool_)
        # whole arrays and the box, not slices: one type for the kernel whatever the box
        _ignitions(burning, self.state, p, spatial, r0, c0, draw, new)
        return self._advance((r0, r1, c0, c1), new)

    def _advance(
        self, box: tuple[int, int, int, int], new: npt.NDArray[np.bool_]
    ) -> npt.NDArray[np.int64]:
        """Light the ``new`` cells of the box (r0, r1, c0, c1), which holds every burning
        cell and its neighbours; age the burning ones and put out those that are done."""
        r0, r1, c0, c1 = box
        sub_state = self.state[r0:r1, c0:c1]
        sub_burn = self.burning[r0:r1, c0:c1]
        # Age the cells that were burning; those that have burned long enough go out.
        age = self.burn_age[r0:r1, c0:c1]
        age[sub_burn] += 1
        out = sub_burn & (age >= self.burn_steps)
        if self.front_burns and out.any():  # ... unless a neighbour is still burnable
            out &= ~_any_neighbour((sub_state == CellState.BURNABLE) & ~new)  # in the box
        sub_state[out] = CellState.BURNED
        sub_state[new] = CellState.BURNING
        age[new] = 0
        self._refresh_masks(r0, r1, c0, c1)
        rr, cc = np.nonzero(new)
        return self.grid.ids(rr + r0, cc + c0)

    def grow_to(self, cells: int, max_steps: int = 20_000, stall_steps: int = 500) -> int:
        """Step until at least ``cells`` cells are on fire; return the steps taken.

        Raises ``RuntimeError`` if the fire dies out, ``max_steps`` pass first, or it stops
        growing for ``stall_steps`` (a spread probability too small to ever get there).
        """
        taken, last_growth, size = 0, 0, self.fire_cells
        while self.fire_cells < cells:
            if self.burning_cells == 0:
                raise RuntimeError(f"fire died out at {self.fire_cells} cells (< {cells})")
            if taken >= max_steps or taken - last_growth >= stall_steps:
                raise FireStalled(f"fire reached only {self.fire_cells} cells in {taken} steps")
            self.step()
            taken += 1
            if self.fire_cells > size:
                size, last_growth = self.fire_cells, taken
        return taken


def _shift(a: npt.NDArray[np.bool_], dr: int, dc: int) -> npt.NDArray[np.bool_]:
    """``out[r, c] = a[r + dr, c + dc]`` with False outside ``a``."""
    out = np.zeros_like(a)
    rows, cols = a.shape
    out[_overlap(rows, dr), _overlap(cols, dc)] = a[_overlap(rows, -dr), _overlap(cols, -dc)]
    return out


def _masks_of(state: npt.NDArray[np.uint8]) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """(on fire: burning or burned, burning) of the cells of ``state``."""
    return state >= CellState.BURNING, state == CellState.BURNING


def _frozen(
    on: npt.NDArray[np.bool_], burning: npt.NDArray[np.bool_]
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """The masks, made read-only (they are handed to callers)."""
    on.flags.writeable = burning.flags.writeable = False
    return on, burning


def _any_neighbour(a: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """Cells with at least one of their eight neighbours True in ``a``."""
    out = np.zeros_like(a)
    for dr, dc in NEIGHBOURS:
        out |= _shift(a, dr, dc)
    return out


def _bbox(
    mask: npt.NDArray[np.bool_], pad: int, shape: tuple[int, int]
) -> tuple[int, int, int, int]:
    """Bounding box (r0, r1, c0, c1) of the True cells of ``mask``, padded and clipped."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return (
        max(0, int(rows[0]) - pad),
        min(shape[0], int(rows[-1]) + pad + 1),
        max(0, int(cols[0]) - pad),
        min(shape[1], int(cols[-1]) + pad + 1),
    )


def terrain_of(grid: Grid, fire: SpreadLaw) -> tuple[Terrain, Wind]:
    """Uniform vegetation and a planar slope, and a steady wind, of a spread law."""
    up = np.radians(fire.uphill_toward_deg)  # compass bearing: east = sin, north = cos
    east, north = grid.cell_centre_m(np.arange(grid.rows)[:, None], np.arange(grid.cols)[None, :])
    along = east * np.sin(up) + north * np.cos(up)
    elevation = np.tan(np.radians(fire.slope_deg)) * along
    terrain = Terrain(
        elevation_m=elevation,
        p_veg=np.full(grid.shape, fire.p_veg),
        p_den=np.full(grid.shape, fire.p_den),
    )
    to = np.radians(fire.wind_toward_deg)
    return terrain, Wind(fire.wind_speed_m_s, float(np.sin(to)), float(np.cos(to)))


def spread_probabilities(grid: Grid, spec: SpreadLaw) -> npt.NDArray[np.float32]:
    """``FireWorld``'s ``p_dir`` for a spread law (none for the elliptical one)."""
    if spec.law == "elliptical":
        return np.zeros(len(NEIGHBOURS), dtype=np.float32)
    if spec.law == "uniform":
        return uniform_probabilities(spec.p_spread, spec.diagonal_factor)
    return alexandridis_probabilities(grid, *terrain_of(grid, spec))


def world_of(
    grid: Grid, spec: SpreadLaw, rng: np.random.Generator,
    state: npt.NDArray[np.uint8] | None = None, p_dir: npt.NDArray[np.float32] | None = None,
) -> FireWorld:  # fmt: skip
    """A fire that spreads by ``spec`` (law, burning duration, front rule) from ``state``;
    ``p_dir``: ``spread_probabilities`` already worked out."""
    if spec.law == "elliptical":
        from fmon.core.fire_ellipse import EllipticalFire  # it builds on this module

        return EllipticalFire(grid, spec, rng, state)
    if p_dir is None:
        p_dir = spread_probabilities(grid, spec)
    return FireWorld(grid, p_dir, spec.burn_steps, rng, state, front_burns=spec.front_burns)


class FireStalled(RuntimeError):
    """The fire stopped growing before it reached the size asked for."""


class FireGrowthError(RuntimeError):
    """The mission's first fire cannot be grown to its size (bad input: one line)."""


def initial_fire(
    grid: Grid, start: FireStart, rng: np.random.Generator, attempts: int = 20
) -> FireWorld:
    """The true fire: its ``perimeter`` lit (``FireWorld.light``), or grown from its
    ignition cells together to ``initial_cells``; ``unburnable`` ground never burns.

    A fire that dies out while growing (possible near the spread threshold) is lit again,
    drawing from the same generator, so the result stays deterministic for a seed.
    """
    spec = start.law
    p_dir = spread_probabilities(grid, spec)
    ground = np.full(grid.shape, CellState.BURNABLE, dtype=np.uint8)
    if start.unburnable is not None:
        ground[start.unburnable] = CellState.NON_BURNABLE
    if start.perimeter is not None:
        world = world_of(grid, spec, rng, state=ground, p_dir=p_dir)
        world.light(start.perimeter)
        return world
    for _ in range(attempts):
        world = world_of(grid, spec, rng, state=ground.copy(), p_dir=p_dir)
        for row, col in start.ignition_cells:
            world.ignite(row, col)
        try:
            world.grow_to(start.initial_cells)
        except FireStalled as err:  # another try would stall the same way
            raise FireGrowthError(f"the fire could not be grown to {start.initial_cells} cells: "
                                  f"{err} (p_spread {spec.p_spread})") from None  # fmt: skip
        except RuntimeError:
            continue
        world.steps = 0
        return world
    raise FireGrowthError(
        f"the fire could not be grown to {start.initial_cells} cells in {attempts} attempts "
        f"(p_spread {spec.p_spread}, burn_steps {spec.burn_steps})"
    )


_OFFSETS = np.array(NEIGHBOURS, dtype=np.int64)
_BURNABLE = int(CellState.BURNABLE)


@numba.njit(cache=True, nogil=True)
def _ignitions(burning, state, p, spatial, r0, c0, draw, new):
    """Which cells of the box from (r0, c0), ``new``'s shape, catch fire (into ``new``): a
    burnable cell stays unlit with the product over its burning neighbours k of (1 - p[k])
    (``p``: (8, rows, cols) float32 when ``spatial``, else (8, 1, 1); in float32 as numpy
    computes it), and catches fire when its ``draw`` falls below one less that. Neighbours
    outside the box count as not burning (the box holds every burning cell and a border)."""
    rows, cols = new.shape
    for r in range(rows):
        for c in range(cols):
            if state[r0 + r, c0 + c] != _BURNABLE:  # burning, burned or bare: not lit
                new[r, c] = False
                continue
            unlit = 1.0
            for k in range(_OFFSETS.shape[0]):
                rr, cc = r + _OFFSETS[k, 0], c + _OFFSETS[k, 1]
                if 0 <= rr < rows and 0 <= cc < cols and burning[r0 + rr, c0 + cc]:
                    pk = p[k, r0 + r, c0 + c] if spatial else p[k, 0, 0]
                    unlit *= np.float64(np.float32(1.0) - pk)
            new[r, c] = draw[r, c] < 1.0 - unlit
