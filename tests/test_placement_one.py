"""The brain's scalar placement step matches the vectorised reference (placement.place)."""

from __future__ import annotations

import numpy as np
from conftest import disc_fire
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core import placement
from fmon.core.brain import Brain, Observation, Pose
from fmon.core.fire_map import FireMaps
from fmon.core.grid import Grid
from fmon.core.placement_one import place_one

GRID = Grid(80, 80, 10.0)
M = mission.load("exp2_1")
K = M.formation_constants


def _maps(seed: int) -> FireMaps:
    rng = np.random.default_rng(seed)
    fire = np.zeros(GRID.shape, dtype=bool)
    r, c = rng.integers(25, 55, 2)
    fire[r - 12 : r + 12, c - 12 : c + 12] = rng.random((24, 24)) < 0.7
    return FireMaps(GRID, M.brain_radii, fire)


MAPS = [_maps(s) for s in range(4)]


@settings(max_examples=400, deadline=None)
@given(
    which=st.integers(0, 3),
    va=st.tuples(st.floats(-50, 850), st.floats(-50, 850)),
    sources=st.lists(st.tuples(st.floats(-50, 850), st.floats(-50, 850)), max_size=6),
    coincident=st.booleans(),
    velocity=st.tuples(st.floats(-25, 25), st.floats(-25, 25)),
    d=st.floats(50.0, 600.0), tau=st.sampled_from([0.0, 5.0]), realised=st.booleans(),
)  # fmt: skip
def test_one_va_step_equals_the_reference(
    which, va, sources, coincident, velocity, d, tau, realised
) -> None:
    maps = MAPS[which]
    if coincident:
        sources = [*sources, va]  # a neighbour on the same point: the split direction
    centre = maps.centre_m()
    q = np.array([va])
    src = np.array(sources, dtype=np.float64).reshape(-1, 2)
    in_area = maps.within_va_reach(q)
    moved, vel, stuck = placement.place(
        q, np.array([centre]), in_area, np.ones((1, len(src)), dtype=bool), d, K,
        M.uav.vel_max_m_s, 1.0, maps, realised, np.array([velocity]), tau, src,
    )  # fmt: skip
    assert maps.va_reach_at(*va) == bool(in_area[0])
    one = place_one(va, centre, bool(in_area[0]), [tuple(s) for s in src], d, K,
                    M.uav.vel_max_m_s, 1.0, maps, realised, velocity, tau)  # fmt: skip
    np.testing.assert_allclose(one[0], moved[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(one[1], vel[0], rtol=0, atol=1e-9)
    assert one[2] == bool(stuck[0])


def test_point_queries_match_the_array_queries() -> None:
    rng = np.random.default_rng(3)
    maps = MAPS[0]
    points = rng.uniform(-30, 830, (500, 2))
    aug, reach, toward = (maps.in_augmentation(points), maps.within_va_reach(points),
                          maps.toward_fire(points))  # fmt: skip
    assert aug.any()
    assert not aug.all()
    assert reach.any()
    assert (np.abs(toward) > 0).any()
    for p, a, r, t in zip(points, aug, reach, toward, strict=True):
        assert maps.augmented_at(*p) == a
        assert maps.va_reach_at(*p) == r
        assert maps.toward_fire_at(*p) == tuple(t)


def _far_brain(east_m: float) -> tuple[Brain, Observation]:
    """A brain on the small mission's round fire whose UAV is beyond the re-initialisation
    distance from its VA, heading east at ``east_m`` on the fire's centre line."""
    m = mission.load("small")
    fire = disc_fire(m)
    cfg = m.brain_config()
    centre_n = m.grid.rows / 2 * m.area.cell_m
    pose = Pose(east_m, centre_n, m.uav.alt_m, 0.0, 20.0)
    brain = Brain(0, cfg, fire, pose)
    brain.va = np.array([east_m, centre_n + m.formation.reinit_distance_m + 50.0])
    return brain, Observation(t=0.0, pose=pose)


def test_a_far_va_is_reinitialised_ahead_of_its_uav_but_never_by_the_fire() -> None:
    """Sec. 5.2's re-initialisation puts the VA r_l ahead of its UAV (eq. 4) unless that
    point is in the augmentation map: then the VA keeps its safe place."""
    m = mission.load("small")
    centre_e = m.grid.cols / 2 * m.area.cell_m
    # eq. 4's point: well clear of the fire's 120 m radius, or on its edge
    clear = _far_brain(centre_e + 600.0)
    by_fire = _far_brain(centre_e - 120.0 - m.uav.loiter_radius_m)
    for brain, obs in (clear, by_fire):
        ahead = (obs.pose.east_m + m.uav.loiter_radius_m, obs.pose.north_m)
        assert brain.maps.augmented_at(*ahead) == (brain is by_fire[0])
        before = brain.va.copy()
        brain._place(obs)
        if brain is clear[0]:
            assert brain.reinits == 1
            assert np.linalg.norm(brain.va - ahead) <= m.uav.vel_max_m_s * m.formation.step_s
        else:
            assert brain.reinits == 0
            assert np.linalg.norm(brain.va - before) <= m.uav.vel_max_m_s * m.formation.step_s
            assert not brain.maps.augmented_at(*brain.va.tolist())
