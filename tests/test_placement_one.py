"""The compiled placement step (``placement.place_one`` for a brain's VA, ``placement.place``
for a batch) matches the plain numpy reference of eq. 5-13 (``reference_placement``)."""

from __future__ import annotations

import cv2
import numpy as np
import reference_placement as ref
from conftest import disc_fire
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core import placement
from fmon.core.brain import Brain, Observation, Pose
from fmon.core.fire_map import FireMaps
from fmon.core.grid import Grid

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
    constrained=st.booleans(), gradient=st.booleans(), patrol=st.sampled_from([0.0, 8.0, -8.0]),
)  # fmt: skip
def test_one_va_step_equals_the_reference(
    which, va, sources, coincident, velocity, d, tau, realised, constrained, gradient, patrol
) -> None:
    maps = MAPS[which]
    if coincident:
        sources = [*sources, va]  # a neighbour on the same point: the split direction
    centre = maps.centre_m()
    q = np.array([va])
    src = np.array(sources, dtype=np.float64).reshape(-1, 2)
    in_area = maps.within_va_reach(q)
    moved, vel, stuck = ref.place(
        q, np.array([centre]), in_area, np.ones((1, len(src)), dtype=bool), d, K,
        M.uav.vel_max_m_s, 1.0, maps, realised, np.array([velocity]), tau, src, constrained,
        gradient, patrol,
    )  # fmt: skip
    assert maps.va_reach_at(*va) == bool(in_area[0])
    rules = placement.PlacementRules(
        d, M.uav.vel_max_m_s, 1.0, realised, tau, constrained, gradient, patrol
    )
    one = placement.place_one(va, centre, bool(in_area[0]), [tuple(s) for s in src], K, rules,
                              maps, velocity)  # fmt: skip
    np.testing.assert_allclose(one.q, moved[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(one.velocity, vel[0], rtol=0, atol=1e-9)
    assert one.local_minimum == bool(stuck[0])


def _band(maps: FireMaps) -> np.ndarray:
    """(B, 2) cell centres outside the augmentation map within three cells of it."""
    aug = np.ascontiguousarray(maps.augmentation)
    near = cv2.dilate(aug.view(np.uint8), np.ones((7, 7), np.uint8)).view(bool)
    rows, cols = np.nonzero(near & ~aug)
    return np.column_stack(GRID.cell_centre_m(rows, cols))


BANDS = [_band(m) for m in MAPS]


@settings(max_examples=300, deadline=None)
@given(
    which=st.integers(0, 3), pick=st.integers(0, 10**6),
    offset=st.tuples(st.floats(-4.9, 4.9), st.floats(-4.9, 4.9)),
    sources=st.lists(st.tuples(st.floats(-50, 850), st.floats(-50, 850)), max_size=4),
    velocity=st.tuples(st.floats(-25, 25), st.floats(-25, 25)),
    d=st.floats(50.0, 600.0), tau=st.sampled_from([0.0, 5.0]), realised=st.booleans(),
    gradient=st.booleans(),
)  # fmt: skip
def test_a_step_from_the_augmentation_maps_edge_equals_the_reference(
    which, pick, offset, sources, velocity, d, tau, realised, gradient
) -> None:
    """The constrained step of a VA just outside the augmentation map, where its move would
    carry it in: the slide reads "away from fire", which the step takes only then."""
    maps, band = MAPS[which], BANDS[which]
    va = tuple(band[pick % len(band)] + np.array(offset))
    centre = maps.centre_m()
    src = np.array(sources, dtype=np.float64).reshape(-1, 2)
    in_area = maps.within_va_reach(np.array([va]))
    moved, vel, stuck = ref.place(
        np.array([va]), np.array([centre]), in_area, np.ones((1, len(src)), dtype=bool), d, K,
        M.uav.vel_max_m_s, 1.0, maps, realised, np.array([velocity]), tau, src, True,
        gradient, 0.0,
    )  # fmt: skip
    rules = placement.PlacementRules(d, M.uav.vel_max_m_s, 1.0, realised, tau, True, gradient)
    one = placement.place_one(va, centre, bool(in_area[0]), [tuple(s) for s in src], K, rules,
                              maps, velocity)  # fmt: skip
    np.testing.assert_allclose(one.q, moved[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(one.velocity, vel[0], rtol=0, atol=1e-9)
    assert one.local_minimum == bool(stuck[0])


@settings(max_examples=150, deadline=None)
@given(
    which=st.integers(0, 3), seed=st.integers(0, 2**32 - 1), n=st.integers(1, 8),
    teams=st.integers(1, 3), realised=st.booleans(), constrained=st.booleans(),
    tau=st.sampled_from([0.0, 5.0]), coincident=st.booleans(), gradient=st.booleans(),
    patrol=st.sampled_from([0.0, 8.0, -8.0]),
)  # fmt: skip
def test_a_batch_of_teams_equals_the_reference(
    which, seed, n, teams, realised, constrained, tau, coincident, gradient, patrol
) -> None:
    """The GA's batch: every team of VAs pushed by its own linked VAs, one row of constants
    per team (the reference broadcasts constants of shape (P, 1))."""
    maps = MAPS[which]
    rng = np.random.default_rng(seed)
    q = rng.uniform(-50, 850, (teams, n, 2))
    if coincident and n > 1:
        q[:, 1] = q[:, 0]  # the index-ordered split
    velocity = rng.uniform(-25, 25, (teams, n, 2))
    linked = rng.random((n, n)) < 0.7
    genes = rng.uniform(0.05, 19.95, (teams, 8))
    k_ref = placement.FormationConstants(*(genes[:, i : i + 1] for i in range(8)))
    centre = np.broadcast_to(np.array(maps.centre_m()), q.shape)
    in_area = maps.within_va_reach(q)
    want = ref.place(q, centre, in_area, linked, 430.0, k_ref, 25.0, 1.0, maps, realised,
                     velocity, tau, None, constrained, gradient, patrol)  # fmt: skip
    rules = placement.PlacementRules(430.0, 25.0, 1.0, realised, tau, constrained, gradient,
                                     patrol)  # fmt: skip
    got = placement.place(q, centre, in_area, linked, genes, rules, maps, velocity)
    for g, w in zip(got[:2], want[:2], strict=True):
        np.testing.assert_allclose(g, w, rtol=0, atol=1e-9)
    assert (got[2] == want[2]).all()


def test_point_queries_match_the_array_queries() -> None:
    rng = np.random.default_rng(3)
    maps = MAPS[0]
    counted = FireMaps(maps.grid, maps.kernels.radii, maps.fire, priority=False, va_counts=True)
    cell = maps.grid.cell_m
    points = rng.uniform(-30, 830, (500, 2))
    aug, reach, toward = (maps.in_augmentation(points), maps.within_va_reach(points),
                          ref.toward_fire(maps, points))  # fmt: skip
    assert aug.any()
    assert not aug.all()
    assert reach.any()
    assert (np.abs(toward) > 0).any()
    for p, a, r, t in zip(points, aug, reach, toward, strict=True):
        assert maps.augmented_at(*p) == a
        assert maps.va_reach_at(*p) == r
        for counts in (maps.va_counts, counted.va_counts):  # summed, and read from counts
            got = placement._toward_fire_at(maps.fire, maps.va_widths, counts, cell, *p)
            assert got == tuple(t)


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
