"""Each UAV's fire maps (sec. 3.4, 5.1): kernels, incremental == from-scratch, priorities."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core import dilation, metrics, placement
from fmon.core.fire_map import FireMaps
from fmon.core.grid import Grid
from fmon.core.kernels import (
    NEAR_PRIORITY,
    RING_PRIORITY,
    MapRadii,
    convolve_count,
    count_dtype,
    disc_kernel,
    recompute,
)
from fmon.core.messages import pack_map

PAPER_KERNEL = np.array(
    [[0, 1, 1, 1, 0], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1], [0, 1, 1, 1, 0]]
)
GRID = Grid(48, 40, 10.0)
RADII = MapRadii(augmentation=3.0, va_area=7.5, monitoring=4.0)


def test_kernel_of_radius_2_is_the_papers_example() -> None:
    assert np.array_equal(disc_kernel(2), PAPER_KERNEL)
    assert disc_kernel(0).tolist() == [[1]]


def test_mission_radii_follow_sec_5_1(exp1: mission.Mission) -> None:
    r = exp1.map_radii
    assert r.augmentation == pytest.approx(150 / 10 + 1)
    assert r.va_area == pytest.approx((350 + exp1.r_cov_m) / 10)
    assert r.monitoring == pytest.approx(35.0)


def _assert_matches_scratch(maps: FireMaps) -> None:
    ref = recompute(maps.fire, maps.kernels)
    # a snapshot's bits: packed whole at the first call, then kept by each change
    assert maps.packed_bits() == pack_map(maps.fire)
    assert np.array_equal(maps.augmentation, ref.augmentation)
    assert maps.augmentation_cells == np.count_nonzero(ref.augmentation)
    assert np.array_equal(maps.va_area, ref.va_area)
    if maps.va_counts.size:
        assert np.array_equal(maps.va_counts, convolve_count(maps.fire, maps.kernels.va_area))
    if maps.has_priority:
        assert np.array_equal(maps.priority, ref.priority)
        window = (slice(3, 30), slice(5, 40))
        assert np.array_equal(maps.priority_windows[window], ref.priority[window])
        r0, r1, c0, c1 = maps.priority_bounds  # the priority is zero outside its window
        outside = np.ones(GRID.shape, dtype=bool)
        outside[r0:r1, c0:c1] = False
        assert not ref.priority[outside].any()
        whole = metrics.MonitoringArea(GRID, maps.priority)  # the same cells from the window
        windowed = metrics.MonitoringArea(GRID, maps.priority, maps.priority_bounds)
        assert np.array_equal(whole.ids, windowed.ids)
        assert np.array_equal(whole.weight, windowed.weight)
        assert whole.total == windowed.total
    else:
        with pytest.raises(LookupError, match="without the priority map"):
            maps.priority  # noqa: B018
    rows, cols = np.nonzero(maps.fire)
    assert maps.fire_cells == rows.size
    if rows.size:
        east, north = maps.centre_m()
        assert east == pytest.approx((cols.mean() + 0.5) * GRID.cell_m)
        assert north == pytest.approx((rows.mean() + 0.5) * GRID.cell_m)
    else:
        assert maps.centre_m() is None


cells = st.integers(0, GRID.size - 1)
deltas = st.lists(
    st.tuples(st.lists(cells, max_size=25), st.lists(cells, max_size=10)), max_size=12
)


@settings(max_examples=150, deadline=None)
@given(deltas=deltas, start=st.lists(cells, max_size=40), uav=st.booleans(), counts=st.booleans())
def test_any_delta_sequence_equals_recompute(deltas, start, uav, counts) -> None:
    """Each derived map, updated in its own window, equals a from-scratch convolution --
    with every layer, with a UAV's (no priority map), with the GA's (VA-area counts)."""
    initial = np.zeros(GRID.shape, dtype=bool)
    initial.reshape(-1)[start] = True
    maps = FireMaps(GRID, RADII, initial, priority=not uav, va_counts=counts)
    _assert_matches_scratch(maps)
    for on, off in deltas:
        maps.apply(on, off)
        _assert_matches_scratch(maps)


@settings(max_examples=100, deadline=None)
@given(seeds=st.lists(cells, min_size=1, max_size=4), steps=st.integers(1, 12),
       p=st.floats(0.05, 0.9), seed=st.integers(0, 2**32 - 1), uav=st.booleans())  # fmt: skip
def test_a_spreading_front_equals_recompute(seeds, steps, p, seed, uav) -> None:
    """Cells coming on fire beside fire (the front's, in every direction: the cells whose
    disc ``or_discs`` takes as the far edge only), a step at a time, with isolated ones."""
    rng = np.random.default_rng(seed)
    maps = FireMaps(GRID, RADII, None, priority=not uav)
    maps.apply(seeds)
    for _ in range(steps):
        fire = maps.fire
        beside = np.zeros_like(fire)
        beside[1:] |= fire[:-1]
        beside[:-1] |= fire[1:]
        beside[:, 1:] |= fire[:, :-1]
        beside[:, :-1] |= fire[:, 1:]
        front = np.flatnonzero((beside & ~fire).reshape(-1))
        on = front[rng.random(front.size) < p]
        lone = rng.integers(0, GRID.size, 2)
        maps.apply(np.concatenate([on, lone]))
        _assert_matches_scratch(maps)


hostile = st.one_of(cells, st.integers(-5, -1), st.integers(GRID.size, GRID.size + 5))


@settings(max_examples=150, deadline=None)
@given(deltas=st.lists(st.tuples(st.lists(hostile, max_size=25), st.lists(cells, max_size=10)),
                       max_size=8),
       start=st.lists(cells, max_size=40), spread_only=st.booleans())  # fmt: skip
def test_deltas_applied_as_one_update_equal_them_in_turn(deltas, start, spread_only) -> None:
    """``apply_each``: the maps, the fire's tally and the observer's counts of applying the
    deltas one by one (a delta with an id outside the grid refused, as ``apply`` does)."""
    if spread_only:
        deltas = [(on, []) for on, _ in deltas]
    initial = np.zeros(GRID.shape, dtype=bool)
    initial.reshape(-1)[start] = True
    truth = np.zeros(GRID.shape, dtype=bool)
    truth.reshape(-1)[::7] = True
    one, each = (FireMaps(GRID, RADII, initial) for _ in range(2))
    counts = []
    for maps in (one, each):
        watch = metrics.Disagreement(truth, [maps.fire])
        maps.observer = functools.partial(watch.map_changed, 0)
        counts.append(watch)
    refused = 0
    for on, off in deltas:
        try:
            one.apply(on, off)
        except ValueError:
            refused += 1
    assert each.apply_each(deltas) == refused
    for name in ("fire", "augmentation", "va_area", "priority"):
        assert np.array_equal(getattr(each, name), getattr(one, name)), name
    assert each.augmentation_cells == one.augmentation_cells
    assert each.fire_cells == one.fire_cells
    assert each.centre_m() == one.centre_m()
    assert counts[1].counts == counts[0].counts
    _assert_matches_scratch(each)


@settings(max_examples=60, deadline=None)
@given(start=st.lists(cells, max_size=300), radius=st.sampled_from([0.0, 1.0, 2.6, 7.5, 30.0]))
def test_count_gradient_is_the_count_maps_central_difference(start, radius) -> None:
    """The gradient summed from the fire map at a cell (``dilation.count_gradient``) equals
    the difference of the paper's count map (a constant border of no fire) at every cell a
    cell inside the grid's edge (where placement asks: ``placement._toward_fire_at``)."""
    fire = np.zeros(GRID.shape, dtype=bool)
    fire.reshape(-1)[start] = True
    kernel = disc_kernel(radius)
    counts = convolve_count(fire, kernel).astype(np.int64)
    widths = dilation.half_widths(kernel)
    for r in range(1, GRID.rows - 1):
        for c in range(1, GRID.cols - 1):
            want = (counts[r, c + 1] - counts[r, c - 1], counts[r + 1, c] - counts[r - 1, c])
            assert dilation.count_gradient(fire, widths, r, c) == want


def test_full_size_random_deltas_equal_recompute(exp1: mission.Mission) -> None:
    grid = exp1.grid
    rng = np.random.default_rng(5)
    maps = FireMaps(grid, exp1.map_radii)
    for k in range(30):
        centre = rng.integers(0, grid.rows, 2)
        rows = np.clip(centre[0] + rng.integers(-8, 9, 20), 0, grid.rows - 1)
        cols = np.clip(centre[1] + rng.integers(-8, 9, 20), 0, grid.cols - 1)
        ids = grid.ids(rows, cols)
        if k % 3 == 2:
            maps.apply((), ids)  # corrections back to not-on-fire
        else:
            maps.apply(ids)
    ref = recompute(maps.fire, maps.kernels)
    assert np.array_equal(maps.augmentation, ref.augmentation)
    assert np.array_equal(maps.va_area, ref.va_area)
    assert np.array_equal(maps.priority, ref.priority)


def test_counts_use_int16_only_where_every_count_fits() -> None:
    """The missions' largest kernel (the VA area, 65 cells) counts in int16; a kernel that
    can hold more fire cells than int16 can count gets int32, and a grid all on fire under
    it counts every cell (no wrap-around)."""
    assert count_dtype(disc_kernel(65.3)) is np.int16
    assert count_dtype(np.ones((3, 3), np.uint8)) is np.int8  # the neighbours: at most 9
    big = disc_kernel(110.0)
    assert int(big.sum()) > np.iinfo(np.int16).max
    assert count_dtype(big) is np.int32
    counts = convolve_count(np.ones((230, 230), dtype=bool), big)
    assert counts.dtype == np.int32
    assert int(counts[115, 115]) == int(big.sum())
    maps = FireMaps(Grid(230, 230, 10.0), MapRadii(3.0, 110.0, 4.0), priority=False)
    maps.apply(np.arange(230 * 230))
    assert maps.within_va_reach(np.array([[1150.0, 1150.0]])).all()
    centre = (10.0, 1150.0, 1150.0)
    flat = placement._toward_fire_at(maps.fire, maps.va_widths, maps.va_counts, *centre)
    assert flat == (0.0, 0.0)  # flat: fire all around


def test_apply_is_idempotent_and_reports_changes() -> None:
    maps = FireMaps(GRID, RADII)
    on, off = maps.apply([5, 6, 6])
    assert on.tolist() == [5, 6]
    assert off.size == 0
    on, off = maps.apply([5, 6])
    assert on.size == 0
    assert off.size == 0
    on, off = maps.apply((), [6, 7])
    assert on.size == 0
    assert off.tolist() == [6]
    assert maps.fire.reshape(-1)[[5, 6, 7]].tolist() == [True, False, False]


def test_cell_both_set_and_cleared_ends_cleared() -> None:
    maps = FireMaps(GRID, RADII)
    maps.apply([10], [10])
    assert not maps.fire.reshape(-1)[10]


def test_out_of_range_ids_are_rejected() -> None:
    maps = FireMaps(GRID, RADII)
    with pytest.raises(ValueError, match="out of range"):
        maps.apply([GRID.size])
    with pytest.raises(ValueError, match="out of range"):
        maps.apply((), [-1])
    assert maps.fire_cells == 0


def test_maps_are_read_only_views() -> None:
    maps = FireMaps(GRID, RADII)
    with pytest.raises(ValueError, match="read-only"):
        maps.fire[0, 0] = True


def test_priority_ring_near_and_far() -> None:
    fire = np.zeros(GRID.shape, dtype=bool)
    fire[20:23, 20:23] = True
    maps = FireMaps(GRID, RADII, fire)
    p = maps.priority
    assert p[21, 21] == 0.0  # fire itself
    assert p[19, 19] == RING_PRIORITY  # 8-adjacent (diagonal)
    assert p[23, 21] == RING_PRIORITY
    assert p[24, 21] == pytest.approx(NEAR_PRIORITY)  # within d_mon, not adjacent
    assert p[22 + 5, 21] == 0.0  # 5 cells from the fire edge > d_mon of 4
    assert maps.augmentation[21, 21]
    assert maps.augmentation[22 + 3, 21]
    assert not maps.augmentation[22 + 4, 21]
    assert not maps.va_area[21, 21]
    assert maps.va_area[22 + 7, 21]
    assert not maps.va_area[22 + 9, 21]


def test_brain_maps_widen_only_the_augmentation(exp1: mission.Mission) -> None:
    paper, own = exp1.map_radii, exp1.brain_radii
    assert own.augmentation == pytest.approx(
        paper.augmentation + exp1.formation.fire_margin_m / exp1.area.cell_m
    )
    assert (own.va_area, own.monitoring) == (paper.va_area, paper.monitoring)


def test_a_copy_of_observed_maps_is_not_observed() -> None:
    """The engine observes each brain's maps; a copy of them must not report to it."""
    import copy

    seen: list[list[int]] = []
    maps = FireMaps(GRID, RADII)
    maps.observer = lambda on, off: seen.append(on.tolist())
    twin = copy.deepcopy(maps)
    twin.apply([3])
    maps.apply([4])
    assert seen == [[4]]
    assert twin.observer is None


def test_a_copy_reads_its_own_maps_through_read_only_views() -> None:
    """The views are made once; a copy's must show the copy's arrays, not the original's."""
    import copy

    maps = FireMaps(GRID, RADII)
    twin = copy.deepcopy(maps)
    twin.apply([GRID.cols * 20 + 20])
    assert twin.fire[20, 20]
    assert twin.fire_clearance()[0][20, 20]
    assert twin.augmentation[20, 20]
    for layer in (maps.fire, maps.augmentation, maps.fire_clearance()[0]):
        assert not layer.any()  # the original is untouched
    with pytest.raises(ValueError, match="read-only"):
        twin.fire[0, 0] = True


@settings(max_examples=60, deadline=None)
@given(deltas=deltas, start=st.lists(cells, max_size=40))
def test_maps_adopted_into_given_arrays_update_there_as_before(deltas, start) -> None:
    """A brain's maps in its rows of a team's arrays (``FireMaps.adopt``) take every delta
    there, as maps in their own arrays do; the other rows stay as they were."""
    initial = np.zeros(GRID.shape, dtype=bool)
    initial.reshape(-1)[start] = True
    own = FireMaps(GRID, RADII, initial, priority=False)
    adopted = FireMaps(GRID, RADII, initial, priority=False)
    fire, aug = np.zeros((3, *GRID.shape), bool), np.ones((3, *GRID.shape), bool)
    adopted.adopt(fire[1], aug[1])
    for on, off in [((), ()), *deltas]:
        own.apply(on, off)
        adopted.apply(on, off)
        assert np.array_equal(fire[1], own.fire)
        assert np.array_equal(aug[1], own.augmentation)
        assert np.array_equal(adopted.va_area, own.va_area)
        assert adopted.augmentation_cells == own.augmentation_cells
    assert not fire[[0, 2]].any()
    assert aug[[0, 2]].all()
    with pytest.raises(ValueError, match="read-only"):
        adopted.fire[0, 0] = True
    with pytest.raises(ValueError, match="map, not"):
        adopted.adopt(np.zeros((2, 2), bool), aug[0])
