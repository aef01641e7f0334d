"""The six metrics of table 3 on hand-made cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon.core import grid, metrics
from fmon.core.grid import Grid

GRID = Grid(50, 50, 10.0)


def test_va_coverage_counts_priorities_within_r_cov() -> None:
    priority = np.zeros(GRID.shape, dtype=np.float32)
    priority[10, 10] = 1.0  # centre (105, 105)
    priority[10, 40] = 0.2  # centre (405, 105)
    vas = np.array([[105.0, 105.0]])
    assert metrics.va_coverage(GRID, priority, vas, 50.0) == pytest.approx(1.0 / 1.2)
    vas = np.array([[105.0, 105.0], [405.0, 150.0]])
    assert metrics.va_coverage(GRID, priority, vas, 50.0) == pytest.approx(1.0)
    assert metrics.va_coverage(GRID, priority, vas, 40.0) == pytest.approx(1.0 / 1.2)


def test_no_monitoring_area_is_zero_coverage() -> None:
    empty = np.zeros(GRID.shape, dtype=np.float32)
    assert metrics.va_coverage(GRID, empty, np.array([[100.0, 100.0]]), 50.0) == 0.0


def test_efficiency_is_union_over_sum() -> None:
    priority = np.ones(GRID.shape, dtype=np.float32)
    a, b = np.arange(0, 100), np.arange(100, 200)
    assert metrics.coverage_efficiency(priority, [a, b]) == pytest.approx(1.0)
    assert metrics.coverage_efficiency(priority, [a, a]) == pytest.approx(0.5)
    assert metrics.coverage_efficiency(priority, [a, np.arange(50, 150)]) == pytest.approx(
        150 / 200
    )
    zero = np.zeros(GRID.shape, dtype=np.float32)
    assert metrics.coverage_efficiency(zero, [a, a]) == 1.0  # nothing covered yet


def test_uav_coverage_forgets_after_the_window() -> None:
    priority = np.zeros(GRID.shape, dtype=np.float32)
    priority.reshape(-1)[:10] = 1.0
    seen = metrics.SeenWindow(GRID, 60.0)
    seen.saw(0.0, np.arange(5))
    seen.saw(30.0, np.arange(5, 10))
    assert seen.coverage(50.0, priority) == pytest.approx(1.0)
    assert seen.coverage(70.0, priority) == pytest.approx(0.5)
    assert seen.coverage(100.0, priority) == pytest.approx(0.0)


def test_pair_episodes_count_onsets_once() -> None:
    ep = metrics.PairEpisodes()
    assert ep.update([(0, 1)]) == 1
    assert ep.update([(1, 0)]) == 0  # same pair, still going
    assert ep.update([(0, 1), (2, 3)]) == 1
    assert ep.update([]) == 0
    assert ep.update([(0, 1)]) == 1  # a new episode
    assert ep.count == 3


def test_close_pairs_and_inaccuracy() -> None:
    pos = np.array([[0.0, 0.0], [50.0, 0.0], [500.0, 0.0]])
    assert metrics.close_pairs(pos, 60.0) == [(0, 1)]
    truth = np.zeros(GRID.shape, dtype=bool)
    truth[0, :4] = True
    a, b = truth.copy(), truth.copy()
    b[0, 0] = False
    b[5, 5] = True
    assert metrics.inaccuracy(truth, [a, b]) == pytest.approx(1.0)


def test_monitoring_area_agrees_with_the_full_grid_metrics() -> None:
    rng = np.random.default_rng(1)
    priority = np.where(rng.random(GRID.shape) < 0.3, 0.2, 0.0).astype(np.float32)
    priority[rng.random(GRID.shape) < 0.05] = 1.0
    area = metrics.MonitoringArea(GRID, priority)
    vas = rng.uniform(0, 500, (3, 2))
    assert area.share(area.within(vas, 80.0)) == pytest.approx(
        metrics.va_coverage(GRID, priority, vas, 80.0)
    )
    seen = metrics.SeenWindow(GRID, 60.0)
    seen.saw(10.0, rng.choice(GRID.size, 400, replace=False))
    assert seen.coverage_of(30.0, area) == pytest.approx(seen.coverage(30.0, priority))


def test_one_set_of_discs_matches_the_batched_all_pairs_test() -> None:
    """``within`` draws each disc in its bounding box for one set of points and compares all
    pairs for a batch; both must mark the same cells, discs off the grid's edge included."""
    rng = np.random.default_rng(7)
    priority = np.where(rng.random(GRID.shape) < 0.5, 1.0, 0.0).astype(np.float32)
    area = metrics.MonitoringArea(GRID, priority)
    for _ in range(20):
        vas = rng.uniform(-100, 600, (int(rng.integers(1, 9)), 2))
        radius = float(rng.uniform(5.0, 150.0))
        one = area.within(vas, radius)
        batched = area.within(vas[None], radius)[0]
        assert one.shape == batched.shape == area.ids.shape
        assert np.array_equal(one, batched)


ON_GRID = st.integers(-20, 120).map(lambda k: k * 5.0)  # cell centres and edges: ties
RADII = st.one_of(st.integers(0, 40).map(lambda k: k * 5.0), st.floats(0.0, 200.0))


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**16), n=st.integers(0, 6), radius=RADII,
       t=st.floats(0.0, 120.0))  # fmt: skip
def test_the_compiled_shares_are_the_masks_shares_to_the_bit(seed, n, radius, t) -> None:
    """``covered`` and ``SeenWindow.coverage_of`` sum in their own order: on priority maps
    (0, float32 0.2, 1) the same floats as ``share`` of the masks."""
    rng = np.random.default_rng(seed)
    priority = rng.choice(np.array([0.0, 0.2, 1.0], dtype=np.float32), GRID.shape,
                          p=[0.4, 0.45, 0.15])  # fmt: skip
    area = metrics.MonitoringArea(GRID, priority)
    vas = rng.uniform(-100, 600, (n, 2))
    assert area.covered(vas, radius) == area.share(area.within(vas, radius))
    seen = metrics.SeenWindow(GRID, 60.0)
    for when in (0.0, 30.0, 60.0, 90.0):
        seen.saw(when, rng.choice(GRID.size, 300, replace=False))
    assert seen.coverage_of(t, area) == area.share(seen.last_seen(area.ids) >= t - 60.0)
    none = metrics.MonitoringArea(GRID, np.zeros(GRID.shape, dtype=np.float32))
    assert none.covered(vas, radius) == seen.coverage_of(t, none) == 0.0


@settings(max_examples=300, deadline=None)
@given(points=st.lists(st.tuples(st.one_of(ON_GRID, st.floats(-100.0, 600.0)),
                                 st.one_of(ON_GRID, st.floats(-100.0, 600.0))),
                       min_size=1, max_size=6),
       radius=RADII)  # fmt: skip
def test_the_discs_are_the_cells_whose_centres_pass_the_distance_test(points, radius) -> None:
    """Row by row from the half-width, the same cells as the distance test of each cell
    (squared, as ``disc_cells``), distances equal to the radius included."""
    priority = np.ones(GRID.shape, dtype=np.float32)
    area = metrics.MonitoringArea(GRID, priority)
    vas = np.array(points, dtype=np.float64)
    want = np.zeros(area.ids.shape, dtype=bool)
    for pe, pn in points:
        want |= (area.east - pe) * (area.east - pe) + (area.north - pn) * (
            area.north - pn) <= radius * radius  # fmt: skip
    assert np.array_equal(area.within(vas, radius), want)


@settings(max_examples=300, deadline=None)
@given(pe=st.floats(-100.0, 600.0), across=st.floats(-1.0, 1.0), radius=RADII,
       off=st.floats(-0.99, 0.99), c0=st.integers(0, 49), width=st.integers(0, 49))  # fmt: skip
def test_a_rows_span_ends_where_the_test_flips_from_any_estimate_within_a_cell(
    pe, across, radius, off, c0, width
) -> None:  # fmt: skip
    """``grid.disc_row`` from a half-width off by up to a cell either way: the run of columns
    ``c0..c1`` that pass the distance test, or none."""
    c1 = min(GRID.cols - 1, c0 + width)
    r2, dn = radius * radius, across * radius
    half = max(0.0, math.sqrt(max(0.0, r2 - dn * dn)) + off * GRID.cell_m)
    passing = [c for c in range(c0, c1 + 1)
               if dn * dn + ((c + 0.5) * GRID.cell_m - pe) ** 2 <= r2]  # fmt: skip
    lo, hi = grid.disc_row(pe, dn, GRID.cell_m, r2, half, c0, c1)
    assert list(range(lo, hi + 1)) == passing


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 10_000), changes=st.integers(1, 30))
def test_disagreement_kept_from_changes_equals_a_recount(seed, changes) -> None:
    """Random sets and clears of the truth and of three maps, in any order."""
    from fmon.core.fire_map import FireMaps
    from fmon.core.kernels import MapRadii

    rng = np.random.default_rng(seed)
    radii = MapRadii(1.0, 2.0, 1.0)
    start = rng.random(GRID.shape) < 0.1
    truth = FireMaps(GRID, radii, start)
    maps = [FireMaps(GRID, radii, start | (rng.random(GRID.shape) < 0.02)) for _ in range(3)]
    kept = metrics.Disagreement(truth.fire, [m.fire for m in maps])
    truth.observer = kept.truth_changed
    for i, m in enumerate(maps):
        m.observer = lambda on, off, i=i: kept.map_changed(i, on, off)
    for _ in range(changes):
        target = [truth, *maps][int(rng.integers(0, 4))]
        on, off = rng.integers(0, GRID.size, (2, int(rng.integers(0, 12))))
        target.apply(on, off)
        assert kept.mean() == metrics.inaccuracy(truth.fire, [m.fire for m in maps])


@settings(max_examples=80, deadline=None)
@given(
    n=st.integers(1, 12),
    seed=st.integers(0, 2**32 - 1),
    spread=st.sampled_from([30.0, 100.0, 1000.0]),
    gone=st.integers(0, 2**12 - 1),
)
def test_separations_are_the_pairwise_distances(n, seed, spread, gone) -> None:
    """The closest pair and the pairs within the distance, as the full distance matrix
    gives them, leaving out the planes gone."""
    rng = np.random.default_rng(seed)
    e, nn, a = (rng.uniform(0.0, spread, n) for _ in range(3))
    excluded = np.array([bool(gone >> i & 1) for i in range(n)])
    d2 = (e[:, None] - e[None]) ** 2 + (nn[:, None] - nn[None]) ** 2 + (a[:, None] - a[None]) ** 2
    d2[np.diag_indices(n)] = np.inf
    d2[excluded, :] = np.inf
    d2[:, excluded] = np.inf
    best, i, j, close = metrics.separations(e, nn, a, excluded, 60.0)
    assert best == d2.min()
    if np.isfinite(best):
        assert i < j
        assert d2[i, j] == best
    assert close.tolist() == np.argwhere(np.triu(d2 < 60.0**2, 1)).tolist()
