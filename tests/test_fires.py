"""Several fires: each found in the map, the team split between them by the length of
their rings, every brain choosing alike which fire its VA serves."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core import fires
from fmon.core.fire_map import FireMaps
from fmon.core.grid import Grid
from fmon.sim.engine import Engine

EXP2 = mission.load("exp2")
GRID = Grid(500, 500, 10.0)


def _maps(*discs: tuple[float, float, float]) -> FireMaps:
    fire = np.zeros(GRID.shape, dtype=bool)
    for e, n, r in discs:
        fire |= GRID.disc(r, (e, n))
    return FireMaps(GRID, EXP2.map_radii, fire)


def test_two_fires_apart_are_two_one_ring_is_one() -> None:
    apart = _maps((1500.0, 2500.0, 200.0), (3000.0, 2500.0, 300.0))
    found = fires.separate_fires(apart.fire, apart.augmentation, GRID.cell_m)
    assert [round(c) for f in found for c in f.centre_m] == [1500, 2500, 3000, 2500]
    assert found[1].ring_m > found[0].ring_m  # the larger fire, the longer ring
    assert found[0].augmentation_cells + found[1].augmentation_cells == apart.augmentation_cells
    close = _maps((2000.0, 2500.0, 200.0), (2500.0, 2500.0, 200.0))  # their rings merge
    assert fires.separate_fires(close.fire, close.augmentation, GRID.cell_m) == []
    one = _maps((2500.0, 2500.0, 300.0))
    assert fires.separate_fires(one.fire, one.augmentation, GRID.cell_m) == []


@settings(max_examples=60, deadline=None)
@given(
    rows=st.integers(1, 23),
    cols=st.integers(1, 23),
    density=st.floats(0.0, 0.3),
    seed=st.integers(0, 2**32 - 1),
    transposed=st.booleans(),
)
def test_blocks_any_is_any_cell_of_each_block(rows, cols, density, seed, transposed) -> None:
    """Each block of BLOCK x BLOCK cells (the last ones partial) is set when any of its
    cells is, on maps of every shape and memory layout."""
    cells = np.random.default_rng(seed).random((rows, cols)) < density
    if transposed:  # a view, not C-contiguous
        cells = np.ascontiguousarray(cells.T).T
    b = fires.BLOCK
    expected = np.zeros((-(-rows // b), -(-cols // b)), dtype=bool)
    for r, c in zip(*np.nonzero(cells), strict=True):
        expected[r // b, c // b] = True
    assert np.array_equal(fires.blocks_any(cells), expected)


def _fire(ring_m: float, at: tuple[float, float] = (0.0, 0.0)) -> fires.Fire:
    return fires.Fire(at, 0, ring_m)


@pytest.mark.parametrize(
    ("rings", "team", "want"),
    [
        ((3000.0, 1000.0), 8, [6, 2]),
        ((1000.0, 1000.0), 8, [4, 4]),
        ((3000.0, 1000.0), 2, [1, 1]),  # at least one each, while there are UAVs enough
        ((1000.0, 3000.0, 2000.0), 2, [0, 1, 1]),  # fewer UAVs than fires: the largest
        ((5000.0, 100.0, 100.0), 5, [3, 1, 1]),
    ],
)
def test_the_team_is_split_by_the_rings(rings, team, want) -> None:
    got = fires.quotas([_fire(r) for r in rings], team)
    assert got == want
    assert sum(got) == min(team, sum(want))


def test_every_brain_sends_the_same_ones_to_the_fire_short_of_uavs() -> None:
    west, east = _fire(2000.0, (1500.0, 2500.0)), _fire(2000.0, (3000.0, 2500.0))
    # eight VAs, all by the west fire, spread west to east
    vas = [(1000.0 + 100.0 * k, 2000.0) for k in range(8)]
    chosen = [fires.choose(v, [o for o in vas if o is not v], [west, east], [4, 4]) for v in vas]
    assert chosen == [0, 0, 0, 0, 1, 1, 1, 1]  # the four nearest the east fire go there
    # once four are there, nobody moves
    settled = vas[:4] + [(3000.0, 2000.0 + 10.0 * k) for k in range(4)]
    again = [fires.choose(v, [o for o in settled if o is not v], [west, east], [4, 4])
             for v in settled]  # fmt: skip
    assert again == [0, 0, 0, 0, 1, 1, 1, 1]


def test_a_team_shares_two_fires_and_rings_both() -> None:
    m = mission.load("two_fires")
    r = Engine(m, seed=1).run()
    assert r.final["va_coverage"] >= 0.81  # the best placement found for it: 0.846
    assert r.stats["uav_over_fire_s"] == 0.0
    assert r.final["collisions"] == 0.0
    vas = r.tracks["va"][-1]
    west = vas[:, 0] < 2500.0
    assert west.sum() == 4  # four UAVs a fire: their rings are as long


@settings(max_examples=80, deadline=None)
@given(
    discs=st.lists(
        st.tuples(st.floats(0.0, 5000.0), st.floats(0.0, 5000.0), st.floats(0.0, 400.0)),
        min_size=1, max_size=4,
    ),
    cleared=st.lists(st.integers(0, GRID.size - 1), max_size=300),
)  # fmt: skip
def test_fires_found_in_the_maps_window_are_those_of_the_whole_map(discs, cleared) -> None:
    """The augmentation map's window (``FireMaps.augmentation_window``) holds every cell
    of it, after fire and after corrections, and the fires found in it are the whole
    map's to the bit."""
    maps = FireMaps(GRID, EXP2.map_radii)
    for e, n, r in discs:
        maps.apply(np.flatnonzero(GRID.disc(r, (e, n))))
        r0, r1, c0, c1 = window = maps.augmentation_window
        outside = np.ones(GRID.shape, dtype=bool)
        outside[r0:r1, c0:c1] = False
        assert not maps.augmentation[outside].any()
        whole = fires.separate_fires(maps.fire, maps.augmentation, GRID.cell_m)
        assert fires.separate_fires(maps.fire, maps.augmentation, GRID.cell_m, window) == whole
    maps.apply((), cleared)  # corrections: the window may hold more, never less
    r0, r1, c0, c1 = window = maps.augmentation_window
    assert maps.augmentation[r0:r1, c0:c1].sum() == maps.augmentation_cells
    whole = fires.separate_fires(maps.fire, maps.augmentation, GRID.cell_m)
    assert fires.separate_fires(maps.fire, maps.augmentation, GRID.cell_m, window) == whole


@settings(max_examples=150, deadline=None)
@given(
    boxes=st.lists(
        st.tuples(st.integers(0, 60), st.integers(0, 60), st.integers(1, 9), st.integers(1, 9)),
        min_size=2, max_size=5,
    ),
    pad=st.tuples(st.integers(0, 5), st.integers(0, 5), st.integers(0, 5), st.integers(0, 5)),
)  # fmt: skip
def test_any_window_round_the_augmentation_finds_the_whole_maps_fires(boxes, pad) -> None:
    """Parts a cell or two apart, whichever way the window's edge falls between the
    grid's blocks: a window holding the augmentation map sees the same parts."""
    aug = np.zeros((80, 80), dtype=bool)
    fire = np.zeros_like(aug)
    for r, c, h, w in boxes:
        aug[r : r + h, c : c + w] = True
        fire[r + h // 2, c + w // 2] = True
    rows, cols = np.nonzero(aug)
    window = (max(0, rows.min() - pad[0]), rows.max() + 1 + pad[1],
              max(0, cols.min() - pad[2]), cols.max() + 1 + pad[3])  # fmt: skip
    whole = fires.separate_fires(fire, aug, 10.0)
    assert fires.separate_fires(fire, aug, 10.0, tuple(map(int, window))) == whole
