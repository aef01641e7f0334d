"""An arriving team's sectors (core/arrival.py): one each, ranked as the homes are, and a
drift along the fire's edge that ends at the sector."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import msgspec
import numpy as np
import pytest

from fmon.core import arrival
from fmon.sim.engine import Engine

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

CENTRE = (2500.0, 2500.0)


def _homes(n: int) -> list[tuple[float, float]]:
    """``n`` homes on a line across the south-west, as ``launch.start_line`` puts them."""
    return [(647.0 - 70.0 * i, 153.0 + 70.0 * i) for i in range(n)]


@pytest.mark.parametrize("n", [2, 3, 8, 32])
def test_every_uav_gets_its_own_sector_ranked_as_its_home(n) -> None:
    homes = _homes(n)
    bearings = [math.atan2(h[1] - CENTRE[1], h[0] - CENTRE[0]) for h in homes]
    assert bearings == sorted(bearings, reverse=True)  # the line runs clockwise from the fire
    mean = math.atan2(sum(map(math.sin, bearings)), sum(map(math.cos, bearings)))
    width = 2 * math.pi / n
    for i in range(n):
        # sectors in the homes' order round the fire (no two VAs cross on their way), equal,
        # covering the whole ring, centred on the homes' mean bearing
        offset = ((n - 1) / 2 - i) * width
        got = arrival.sector_bearing(i, homes, CENTRE)
        assert math.cos(got - (mean + offset)) == pytest.approx(1.0)
        assert -math.pi - 1e-9 <= got <= math.pi + 1e-9


def test_no_sector_without_a_home() -> None:
    assert arrival.sector_bearing(5, _homes(3), CENTRE) is None
    assert arrival.sector_bearing(0, _homes(1), CENTRE) is None


def test_the_drift_runs_along_the_edge_towards_the_sector_and_ends_there() -> None:
    d, speed, r = 400.0, 16.0, 2000.0
    at = (CENTRE[0] + r, CENTRE[1])  # east of the fire, bearing 0
    # a sector anticlockwise of it: full speed anticlockwise; clockwise: the other way
    assert arrival.drift_m_s(at, CENTRE, 1.0, d, speed) == speed
    assert arrival.drift_m_s(at, CENTRE, -1.0, d, speed) == -speed
    # the short way round: a sector just clockwise across the wrap at pi
    west = (CENTRE[0] - r, CENTRE[1] + 1.0)
    assert arrival.drift_m_s(west, CENTRE, -math.pi + 0.5, d, speed) == speed
    # slowing within a lattice spacing along the ring, stopping within half of one
    assert arrival.drift_m_s(at, CENTRE, 0.75 * d / r, d, speed) == pytest.approx(0.75 * speed)
    assert arrival.drift_m_s(at, CENTRE, 0.4 * d / r, d, speed) == 0.0


def _largest_gap_deg(vas: np.ndarray, centre: float) -> float:
    ang = np.sort(np.arctan2(vas[:, 1] - centre, vas[:, 0] - centre))
    return math.degrees(np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi])).max())


def test_sixteen_uavs_arriving_from_one_side_ring_the_fire_within_eight_minutes() -> None:
    """benchmarks/sim_speed.py's disc fire for 16 UAVs (a 6.7 km ring), the team launched
    from the south-west corner: with sectors the VAs ring it evenly by t = 480 s; by the
    paper's forces alone a third of the ring is still empty then."""
    from sim_speed import big_fire_mission

    gaps, coverage = {}, {}
    for sectors in (True, False):
        m, world = big_fire_mission(16)
        if not sectors:
            m = msgspec.structs.replace(
                m, formation=msgspec.structs.replace(m.formation, arrival_speed_m_s=0.0)
            )
        assert (m.brain_config().formation.arrival_m_s > 0) == sectors
        r = Engine(m, seed=0, duration_s=480.0, world=world).run()
        gaps[sectors] = _largest_gap_deg(r.tracks["va"][-1], m.grid.width_m / 2)
        coverage[sectors] = r.final["va_coverage"]
        assert r.final["collisions"] == 0.0
    even = 360.0 / 16
    assert gaps[True] < 1.5 * even
    assert coverage[True] >= 0.95
    assert gaps[False] > 2.0 * even  # what the sectors are for
    assert coverage[False] < coverage[True]
