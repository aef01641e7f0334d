"""Camera footprint (eq. 2-3) and the ideal detector."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmon.core.grid import Grid
from fmon.core.sensing import coverage_radius_m, detect, footprint_cells, footprint_width_m

GRID = Grid(200, 200, 10.0)


def test_eq_3_and_eq_2() -> None:
    # eq. 3 applied exactly: at 1.047 rad it gives 346.3 m, not the text's 305.65 m ...
    assert footprint_width_m(300.0, 1.047) == pytest.approx(346.33, abs=0.01)
    # ... which eq. 3 gives for 0.94231 rad, the angle the bundled missions carry.
    assert footprint_width_m(300.0, 0.94231) == pytest.approx(305.65, abs=0.01)
    assert coverage_radius_m(150.0, 305.65) == pytest.approx(302.825)


@pytest.mark.parametrize("yaw", [0.0, 0.3, math.pi / 4, 2.0, -1.2])
def test_footprint_is_the_square_under_the_uav(yaw: float) -> None:
    width = 305.65
    ids = footprint_cells(GRID, 1000.0, 1000.0, yaw, width)
    assert ids.size == pytest.approx((width / GRID.cell_m) ** 2, rel=0.05)
    rows, cols = GRID.rowcol(ids)
    east, north = GRID.cell_centre_m(rows, cols)
    dx, dy = east - 1000.0, north - 1000.0
    along = dx * math.cos(yaw) + dy * math.sin(yaw)
    across = -dx * math.sin(yaw) + dy * math.cos(yaw)
    assert np.abs(along).max() <= width / 2
    assert np.abs(across).max() <= width / 2
    # every cell centre inside the square is seen
    every = np.arange(GRID.size)
    r, c = GRID.rowcol(every)
    e, n = GRID.cell_centre_m(r, c)
    dx, dy = e - 1000.0, n - 1000.0
    inside = (np.abs(dx * math.cos(yaw) + dy * math.sin(yaw)) <= width / 2) & (
        np.abs(-dx * math.sin(yaw) + dy * math.cos(yaw)) <= width / 2
    )
    assert set(ids.tolist()) == set(np.flatnonzero(inside).tolist())


def test_footprint_equals_the_whole_grid_search_off_the_cell_lattice() -> None:
    """Any position and heading (right angles included): the cells whose centres lie in
    the square, found among all the grid's cells, are the footprint's (its candidate box
    is the rotated square's bounding box)."""
    rng = np.random.default_rng(3)
    r, c = GRID.rowcol(np.arange(GRID.size))
    e, n = GRID.cell_centre_m(r, c)
    half = 305.65 / 2
    yaws = [*rng.uniform(-math.pi, math.pi, 30), 0.0, math.pi / 2, -math.pi, math.pi / 4]
    for yaw in yaws:
        east, north = rng.uniform(0.0, 2000.0, 2)
        dx, dy = e - east, n - north
        inside = (np.abs(dx * math.cos(yaw) + dy * math.sin(yaw)) <= half) & (
            np.abs(-dx * math.sin(yaw) + dy * math.cos(yaw)) <= half
        )
        ids = footprint_cells(GRID, east, north, yaw, 2 * half)
        assert ids.tolist() == np.flatnonzero(inside).tolist()


def test_footprint_clipped_at_the_border_and_empty_outside() -> None:
    ids = footprint_cells(GRID, 0.0, 0.0, 0.0, 100.0)
    assert ids.size == 25  # a quarter of 10 x 10 cells
    assert footprint_cells(GRID, -500.0, -500.0, 0.0, 100.0).size == 0


def test_ideal_detector_reports_the_truth() -> None:
    truth = np.zeros(GRID.shape, dtype=bool)
    truth[100, 100:103] = True
    ids = GRID.ids([100, 100, 50], [101, 120, 50])
    assert detect(truth, ids).tolist() == [True, False, False]
