"""benchmarks/coverage_bound.py's geometric bound: no placement found on the grid beats it."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from fmon import mission
from fmon.core import metrics

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from coverage_bound import placed, round_fire, round_fire_bound

CASES = [("exp1", 790, 4), ("small", 150, 2), ("small", 300, 3), ("small", 80, 2)]


@pytest.mark.parametrize(("name", "cells", "n"), CASES)
def test_no_placement_found_beats_the_round_fire_bound(name: str, cells: int, n: int) -> None:
    m = mission.load(name)
    bound = round_fire_bound(cells, m.area.cell_m, m.monitoring.distance_m, m.r_cov_m, n)
    fire = round_fire(m, cells)
    area = metrics.MonitoringArea(m.grid, fire.priority)
    best = placed(m, fire, area, n, step=1 if name == "small" else 7, restarts=3)
    assert 0.5 < best <= bound < 1.0


def test_exp1_bound_is_below_the_papers_full_coverage() -> None:
    """Four discs of r_cov = 302.8 m around exp1's ~800-cell fire with d_mon = 350 m: even a
    round fire leaves over 2% of the monitoring area's priority uncovered."""
    m = mission.load("exp1")
    bound = round_fire_bound(800, m.area.cell_m, m.monitoring.distance_m, m.r_cov_m, 4)
    assert bound < 0.98


def test_enough_discs_for_the_outer_circle_leave_no_bound() -> None:
    m = mission.load("exp2_1")
    assert round_fire_bound(3400, m.area.cell_m, m.monitoring.distance_m, m.r_cov_m, 8) == 1.0
