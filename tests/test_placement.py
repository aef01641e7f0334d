"""Virtual-agent placement (sec. 5.2): physics of the forces (on the numpy reference, which
the compiled step equals: test_placement_one.py) and of the formation (on production)."""

from __future__ import annotations

import numpy as np
import pytest
import reference_placement as ref
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fmon import mission
from fmon.core import metrics, placement
from fmon.core.fire_map import FireMaps

K = placement.FormationConstants(c1=9, c2=19, c3=18, c4=13, c5=15, e3=1.5, t1=0.5, t2=0.5)
D = 430.0
coords = st.floats(-2000, 2000, allow_nan=False)


def _no_maps(q: np.ndarray) -> np.ndarray:
    return np.zeros(len(q), dtype=bool)


def test_eq_4_va_is_r_l_ahead() -> None:
    q = placement.init_va(np.array([[100.0, 50.0]]), [np.pi / 2], 150.0)
    assert q[0] == pytest.approx([100.0, 200.0])


def test_eq_8_lattice_distance() -> None:
    assert placement.lattice_distance(302.8) == pytest.approx(428.2, abs=0.1)


@given(a=st.tuples(coords, coords), b=st.tuples(coords, coords))
def test_formation_force_is_antisymmetric(a, b) -> None:
    q = np.array([a, b], dtype=float)
    f = ref.formation_force(q, np.ones((2, 2), bool), D, K)
    assert f[0] == pytest.approx(-f[1], abs=1e-9)
    dist = np.linalg.norm(q[0] - q[1])
    if 1e-6 < dist < D:  # repulsive: pushes each VA away from the other
        assert np.dot(f[0], q[0] - q[1]) > 0
    elif dist >= D:
        assert np.allclose(f, 0.0)


@settings(max_examples=60)
@given(
    q=arrays(np.float64, (6, 2), elements=coords),
    centre=st.tuples(coords, coords),
    shift=st.tuples(coords, coords),
    perm_seed=st.integers(0, 1000),
)
def test_resultant_invariant_to_order_and_shift(q, centre, shift, perm_seed) -> None:
    # Exactly coincident VAs are split by index (a symmetry breaker), so keep them apart.
    gaps = np.linalg.norm(q[:, None] - q[None], axis=-1) + np.eye(6) * 1e9
    assume(gaps.min() > 1e-3)
    c = np.broadcast_to(np.array(centre), q.shape)
    # Likewise a VA (almost) on the fire centre: its direction to the centre is ill-conditioned
    # (hypothesis found q = (0, 1e-9): shifted by 128 m, float rounding turns it by 8e-5 rad).
    assume(np.linalg.norm(q - c, axis=1).min() > 1e-3)
    in_area = np.linalg.norm(q - c, axis=1) < 800
    in_aug = np.linalg.norm(q - c, axis=1) < 200
    linked = np.ones((6, 6), bool)
    base = ref.resultant(q, c, in_area, in_aug, linked, D, K, 25.0).velocity
    perm = np.random.default_rng(perm_seed).permutation(6)
    permuted = ref.resultant(
        q[perm], c[perm], in_area[perm], in_aug[perm], linked, D, K, 25.0
    ).velocity
    assert permuted == pytest.approx(base[perm], abs=1e-6)
    moved = ref.resultant(q + shift, c + shift, in_area, in_aug, linked, D, K, 25.0)
    assert moved.velocity == pytest.approx(base, abs=1e-6)
    assert (np.linalg.norm(base, axis=1) <= 25.0 + 1e-9).all()


def test_weak_forces_are_ignored_and_local_minima_escape() -> None:
    weak = placement.FormationConstants(c1=0.2, c2=0.2, c3=1, c4=1, c5=3, e3=1, t1=0.5, t2=0.1)
    q = np.array([[0.0, 1000.0]])
    f = ref.resultant(q, np.zeros((1, 2)), np.ones(1, bool), np.zeros(1, bool),
                            np.ones((1, 1), bool), D, weak, 25.0)  # fmt: skip
    assert np.allclose(f.velocity, 0.0)  # |F| < t1 and no formation force: at rest
    # two VAs pressed together whose forces cancel against the attraction: escape sideways
    q = np.array([[0.0, 1000.0 + 0.98 * D], [0.0, 1000.0]])
    centre = np.zeros((2, 2))
    k = placement.FormationConstants(c1=0.36, c2=1, c3=18, c4=1, c5=3, e3=1, t1=0.5, t2=0.1)
    f = ref.resultant(
        q, centre, np.ones(2, bool), np.zeros(2, bool), np.ones((2, 2), bool), D, k, 25.0
    )
    assert f.local_minimum[0]
    assert f.velocity[0] == pytest.approx([-3.0, 0.0])  # anticlockwise tangent (north of fire)


def _round_fire(m: mission.Mission, radius_cells: int) -> FireMaps:
    return FireMaps(m.grid, m.map_radii, m.grid.disc(radius_cells * m.grid.cell_m))


def test_lone_va_converges_onto_the_ring_around_a_round_fire() -> None:
    m = mission.load("exp1")
    maps = _round_fire(m, 15)
    centre = np.array([maps.centre_m()])
    k = m.formation_constants
    for start in ([600.0, 700.0], [4400.0, 2500.0], [2500.0, 4300.0]):
        q = np.array([start])
        for _ in range(400):
            q, _, _ = placement.place(q, centre, maps.within_va_reach(q), np.ones((1, 1), bool),
                                      k, placement.PlacementRules(D, m.uav.vel_max_m_s, 1.0),
                                      maps)  # fmt: skip
        assert not maps.in_augmentation(q)[0]
        dist = np.linalg.norm(q[0] - centre[0])
        ring = 15 * m.area.cell_m + m.map_radii.augmentation * m.area.cell_m
        assert ring <= dist <= ring + 3 * m.area.cell_m + m.uav.vel_max_m_s


def test_formed_vas_never_enter_the_augmentation_map() -> None:
    m = mission.load("exp1")
    maps = _round_fire(m, 20)
    centre = np.broadcast_to(np.array(maps.centre_m()), (6, 2))
    rng = np.random.default_rng(3)
    angles = rng.uniform(0, 2 * np.pi, 6)
    q = centre + 800 * np.stack([np.cos(angles), np.sin(angles)], 1)
    k = m.formation_constants
    for step in range(600):
        q, _, _ = placement.place(q, centre, maps.within_va_reach(q), np.ones((6, 6), bool),
                                  k, placement.PlacementRules(D, m.uav.vel_max_m_s, 1.0),
                                  maps)  # fmt: skip
        assert not maps.in_augmentation(q).any(), step
    # and they spread round the fire: every pair at least some way apart
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(q) for b in q[i + 1 :]]
    assert min(gaps) > 200.0
    cover = metrics.va_coverage(m.grid, maps.priority, q, m.r_cov_m)
    assert cover > 0.9
