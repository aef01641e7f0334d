"""A team larger than its fire needs keeps the surplus in reserve at a stand-off
(core/standoff.py): the ring's capacity, the ranking every brain makes alike, the reserve's
step, and a team of 16 on exp2_1's fire, whole and after losing a UAV of its ring."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core import placement, standoff
from fmon.core.grid import Grid
from fmon.core.messages import UavState
from fmon.sim.engine import Engine

CELL = 10.0
K = placement.FormationConstants(c1=1.0, c2=1.0, c3=8.0, c4=1.0, c5=1.0, e3=1.0, t1=0.1, t2=1.0)


def _disc_profile(radius_cells: float = 20.0) -> standoff.Profile:
    grid = Grid(200, 200, CELL)
    fire = grid.disc(radius_cells * CELL)
    return standoff.profile(fire, CELL, (1000.0, 1000.0))


def test_the_profile_of_a_round_fire_is_its_radius_all_round() -> None:
    prof = _disc_profile(20.0)
    # the farthest cell's corner, half a diagonal beyond its centre, in every bearing
    assert prof.reach_m == pytest.approx(np.full(standoff.BINS, 200.0), abs=CELL)
    for bearing in np.linspace(0, 2 * math.pi, 13):
        q = (1000.0 + 500.0 * math.cos(bearing), 1000.0 + 500.0 * math.sin(bearing))
        assert prof.depth(q) == pytest.approx(300.0, abs=CELL)


def test_a_long_fire_is_measured_from_its_ends_as_from_its_flanks() -> None:
    fire = np.zeros((200, 200), dtype=bool)
    fire[95:105, 40:160] = True  # 1200 m east-west, 100 m north-south
    prof = standoff.profile(fire, CELL, (1000.0, 1000.0))
    assert prof.depth((1000.0 + 600.0 + 300.0, 1000.0)) == pytest.approx(300.0, abs=2 * CELL)
    assert prof.depth((1000.0, 1000.0 + 50.0 + 300.0)) == pytest.approx(300.0, abs=2 * CELL)


def test_profiles_are_kept_by_the_maps_content_not_by_the_array() -> None:
    """A brain asking for the profile of a map another brain's copy of holds gets the one
    computed for it; a map changed in one cell gets its own; only a few are kept."""
    grid = Grid(200, 200, CELL)
    fire = grid.disc(200.0)
    first = standoff.profile_of(fire, CELL, (1000.0, 1000.0))
    assert standoff.profile_of(fire.copy(), CELL, (1000.0, 1000.0)) is first
    grown = fire.copy()
    grown[100, 150] = True  # 500 m east of the centre: the east bearing reaches further
    other = standoff.profile_of(grown, CELL, (1000.0, 1000.0))
    assert other is not first
    assert other.reach_m[0] > first.reach_m[0] + 200.0
    assert standoff.profile_of(fire, CELL, (1010.0, 1000.0)) is not first  # another centre
    for k in range(standoff.PROFILES_KEPT + 2):
        spot = fire.copy()
        spot[0, k] = True
        standoff.profile_of(spot, CELL, (1000.0, 1000.0))
    assert len(standoff._PROFILES) == standoff.PROFILES_KEPT


def test_the_ring_holds_its_length_over_the_lattice_spacing() -> None:
    assert standoff.capacity(3000.0, 428.0) == 8  # 7.01, rounded up
    assert standoff.capacity(428.0 * 6, 428.0) == 6
    assert standoff.capacity(10.0, 428.0) == 1


def test_the_nearest_ring_the_fire_and_the_reserve_is_ranked_by_id() -> None:
    prof = _disc_profile(20.0)
    target = 540.0

    def at(depth: float, bearing: float) -> tuple[float, float]:
        r = 200.0 + depth
        return (1000.0 + r * math.cos(bearing), 1000.0 + r * math.sin(bearing))

    ring = [(k, at(180.0 + 5 * k, 0.7 * k)) for k in (3, 5, 8)]
    # the reserve all at the stand-off within a few metres: ranked by id, not by the metres
    reserve = [(2, at(target + 4.0, 1.0)), (9, at(target - 3.0, 2.0)), (6, at(target, 3.0))]
    ranks = standoff.reserve_ranks([*reserve, *ring], prof, 3, target)
    assert ranks == {2: 0, 6: 1, 9: 2}
    # a ring UAV lost: the first of the reserve is the next in, in every brain's ranking
    assert standoff.reserve_ranks([*reserve, *ring[1:]], prof, 3, target) == {6: 0, 9: 1}


def test_a_reserve_va_goes_to_its_depth_and_is_pushed_only_along_the_ring() -> None:
    prof = _disc_profile(20.0)
    q = (1000.0 + 200.0 + 300.0, 1000.0)  # 300 m outside, target 540
    moved, vel = standoff.hold(1, q, prof, 540.0, [], 428.0, K, 20.0, 1.0)
    assert vel[0] > 0  # straight out
    assert vel[1] == pytest.approx(0.0)
    assert prof.depth(moved) > prof.depth(q)
    # at its depth, a reserve VA 200 m to the north pushes it south along the ring, not out
    at = (1000.0 + 200.0 + 540.0, 1000.0)
    moved, vel = standoff.hold(1, at, prof, 540.0, [(2, (at[0], at[1] + 200.0))], 428.0,
                               K, 20.0, 1.0)  # fmt: skip
    assert vel[1] < 0  # (east: only the spring to the depth, the push adds nothing)
    assert vel[0] == pytest.approx(0.1 * (540.0 - prof.depth(at)), abs=1e-9)
    # two on one point split, each its own way
    _, one = standoff.hold(1, at, prof, 540.0, [(2, at)], 428.0, K, 20.0, 1.0)
    _, two = standoff.hold(2, at, prof, 540.0, [(1, at)], 428.0, K, 20.0, 1.0)
    assert one[1] == pytest.approx(-two[1])
    assert abs(one[1]) > 1.0
    # never faster than vel_max
    far = (1000.0 + 3000.0, 1000.0)
    _, vel = standoff.hold(1, far, prof, 540.0, [], 428.0, K, 20.0, 1.0)
    assert math.hypot(*vel) == pytest.approx(20.0)


def test_a_va_changes_side_only_when_the_ranking_has_said_so_a_while() -> None:
    side = standoff.Side()
    for _ in range(standoff.SETTLE_STEPS - 1):
        assert side.judge(2) is None  # one missed state is not a reason to leave the ring
    assert side.judge(None) is None  # ... and the count starts again
    for _ in range(standoff.SETTLE_STEPS - 1):
        assert side.judge(3) is None
    assert side.judge(1) == 1
    assert side.judge(0) == 0  # a new place in the reserve at once
    assert side.judge(None) == 0
    assert side.judge(None, settle=False) is None  # no reserve to be in: on the ring at once


def test_the_state_says_reserve_to_the_people_watching() -> None:
    base = dict(uav=1, seq=1, t=0.0, east_m=0.0, north_m=0.0, alt_m=0.0, yaw_rad=0.0,
                speed_m_s=0.0, vel_east_m_s=0.0, vel_north_m_s=0.0, va_east_m=0.0,
                va_north_m=0.0, phase_rad=0.0)  # fmt: skip
    assert UavState(**base).activity == "formation"
    assert UavState(**base, reserve=True).activity == "reserve"
    assert UavState(**base, patrolling=True).activity == "patrol"
    assert UavState(**base, reserve=True, mode="operator").activity == "operator"


@pytest.fixture(scope="module")
def exp2_1() -> mission.Mission:
    return mission.load("exp2_1")


def _depths(e: Engine) -> list[float]:
    """Each VA's depth outside the fire as UAV 0's map has it."""
    maps = e.brains[0].maps
    prof = standoff.profile(maps.fire, CELL, maps.centre_m())
    return [prof.depth(tuple(b.va.tolist())) for b in e.brains]


def test_sixteen_uavs_on_a_fire_for_eight_ring_it_and_hold_the_rest_in_reserve(exp2_1) -> None:
    """exp2_1's fire holds 8 VAs at the lattice spacing. 16 UAVs: 8 ring it, 8 stand off
    at the reserve depth, spread (their loiter circles apart), and once formed no plane is
    in conflict with another; by the paper's forces alone the 16 squeeze onto one ring,
    footprint on footprint, in conflict minute after minute."""
    e = Engine(exp2_1, uavs=16, seed=0, duration_s=600.0)
    r = e.run()
    cfg = e.brains[0].cfg.formation
    cap = standoff.capacity(
        placement.ring_length(e.brains[0].maps.augmentation_cells, CELL), cfg.lattice_d_m
    )  # fmt: skip
    reserve = [k for k, b in enumerate(e.brains) if b.reserve is not None]
    assert len(reserve) == 16 - cap
    depth = _depths(e)
    for k, b in enumerate(e.brains):  # the ring in the VA area (sec. 5.1), the reserve out
        if k in reserve:
            assert depth[k] == pytest.approx(cfg.reserve_depth_m, abs=30.0)
        else:
            assert b.maps.va_reach_at(*b.va.tolist())
            assert depth[k] < cfg.reserve_depth_m - cfg.loiter_radius_m
    vas = np.array([e.brains[k].va for k in reserve])
    apart = np.linalg.norm(vas[:, None] - vas[None], axis=-1)[np.triu_indices(len(vas), 1)]
    assert apart.min() > 2 * cfg.loiter_radius_m
    conflicts = [s["conflicts"] for s in r.series]
    assert conflicts[-1] == conflicts[300]  # none in the last five minutes
    assert r.final["va_coverage"] >= 0.99
    assert r.final["uav_coverage_efficiency"] >= 0.97
    assert r.final["collisions"] == 0


def test_a_reserve_uav_takes_the_place_of_a_lost_one_of_the_ring(exp2_1) -> None:
    formed = Engine(exp2_1, uavs=16, seed=0, duration_s=400.0)
    formed.run()
    ring = [k for k, b in enumerate(formed.brains) if b.reserve is None]
    reserve = [k for k, b in enumerate(formed.brains) if b.reserve is not None]
    assert reserve
    lost = ring[0]
    # the same run to 400 s, then one of the ring gone: the first of the reserve (lowest id)
    # leaves the stand-off for the ring; the rest stay
    e = Engine(exp2_1, uavs=16, seed=0, duration_s=700.0, lost={lost: 400.0})
    r = e.run()
    now = [k for k, b in enumerate(e.brains) if b.reserve is not None and k != lost]
    assert len(now) == len(reserve) - 1
    assert min(reserve) not in now
    joined = e.brains[min(reserve)]
    assert joined.maps.va_reach_at(*joined.va.tolist())
    assert r.final["va_coverage"] >= 0.99
    assert r.final["collisions"] == 0


def test_depths_of_many_points_are_each_ones_depth() -> None:
    """The ranking's depths (arrays) are ``depth`` point by point, on every bearing."""
    grid = Grid(200, 200, CELL)
    fire = grid.disc(300.0) | grid.disc(150.0, (1400.0, 1000.0))  # not round: bearings differ
    prof = standoff.profile(fire, CELL, (1000.0, 1000.0))
    at = np.random.default_rng(3).uniform(0.0, 2000.0, (500, 2))
    at[:4] = [(1000.0, 1500.0), (500.0, 1000.0), (1000.0, 500.0), (1800.0, 1000.0)]  # on axes
    each = [prof.depth(tuple(q)) for q in at.tolist()]
    assert prof.depths(at[:, 0], at[:, 1]) == pytest.approx(each, abs=1e-9)
    assert len(set(np.round(each, 3).tolist())) > 100  # the points are not all alike


def _numpy_ranks(ids, at, prof, cap, target_m) -> dict[int, int]:
    """The ranking by numpy: depth steps from ``Profile.depths``, ``np.lexsort``."""
    steps = np.round((prof.depths(at[:, 0], at[:, 1]) - target_m) / standoff.DEPTH_STEP_M)
    order = np.lexsort((ids, steps))  # by depth step, then UAV id
    return {k: rank for rank, k in enumerate(ids[order[cap:]].tolist())}


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 40), cap=st.integers(0, 45),
       spread=st.sampled_from([10.0, 200.0, 3000.0]))  # fmt: skip
def test_the_compiled_ranking_is_numpys(seed, m, cap, spread) -> None:
    """Many members at one depth step (ties broken by id), and members far apart."""
    rng = np.random.default_rng(seed)
    fire = np.zeros((60, 60), dtype=bool)
    fire[20:40, 15:45] = True
    prof = standoff.profile(fire, 10.0, (300.0, 300.0))
    ids = rng.permutation(300)[:m].astype(np.int64)
    at = 300.0 + rng.normal(size=(m, 2)) * spread
    assert standoff.ranks_of(ids, at, prof, cap, 200.0) == _numpy_ranks(ids, at, prof, cap, 200.0)
