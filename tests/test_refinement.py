"""Coverage refinement: the disc sums are the metric's, and a climb only ever gains."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest
from conftest import disc_fire
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core import metrics, refinement
from fmon.core.brain import Brain, Observation, Pose
from fmon.core.fire_map import FireMaps
from fmon.core.grid import Grid

GRID = Grid(90, 90, 10.0)
R = 302.8
POINT = st.tuples(st.floats(-100.0, 1000.0), st.floats(-100.0, 1000.0))


def _priority(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.choice(
        np.array([0.0, 0.2, 1.0], dtype=np.float32), size=GRID.shape, p=[0.3, 0.6, 0.1]
    )


PRIORITIES = [_priority(s) for s in range(3)]


def _brute(priority: np.ndarray, point, others) -> float:
    """The VA coverage metric's cells: centres within R of the point, of no other point."""
    east, north = GRID.cell_centre_m(*np.mgrid[: GRID.rows, : GRID.cols])
    mine = (east - point[0]) ** 2 + (north - point[1]) ** 2 <= R * R
    for oe, on in others:
        mine &= (east - oe) ** 2 + (north - on) ** 2 > R * R
    return float(priority[mine].sum(dtype=np.float64))


@settings(max_examples=200, deadline=None)
@given(which=st.integers(0, 2), points=st.lists(POINT, min_size=1, max_size=5),
       others=st.lists(POINT, max_size=4))  # fmt: skip
def test_marginal_shares_are_the_metrics_cells(which, points, others) -> None:
    priority = PRIORITIES[which]
    got = refinement.marginal_shares(priority, GRID.cell_m, points, others, R)
    want = [_brute(priority, p, others) for p in points]
    # exactly: a priority map's values are multiples of 2^-26, so every sum is exact
    assert got.tolist() == want


def test_marginal_shares_match_the_va_coverage_metric() -> None:
    """Alone, a VA's share over the total is the metric's VA coverage of that VA."""
    priority = PRIORITIES[0]
    q = (420.0, 380.0)
    share = refinement.marginal_shares(priority, GRID.cell_m, [q], [], R)[0]
    metric = metrics.va_coverage(GRID, priority, np.array([q]), R)
    assert share / priority.sum(dtype=np.float64) == pytest.approx(metric, rel=1e-9)


def test_a_va_climbs_towards_uncovered_priority_and_away_from_a_neighbour() -> None:
    priority = np.zeros(GRID.shape, dtype=np.float32)
    priority[:, 60:] = 1.0  # everything to cover lies east of x = 600 m
    free = lambda pts: np.zeros(len(pts), dtype=bool)  # noqa: E731 -- no augmentation
    q = (450.0, 450.0)
    moved = refinement.refine(q, priority, GRID.cell_m, [], R, 25.0, free)
    assert moved is not None
    assert moved[0] - q[0] == pytest.approx(25.0)
    # a neighbour already covering the east: the VA gains more by moving away from it
    neighbour = (750.0, 650.0)
    moved = refinement.refine(q, priority, GRID.cell_m, [neighbour], R, 25.0, free)
    assert moved is not None
    assert (moved[0] > q[0], moved[1] < q[1]) == (True, True)
    before = refinement.marginal_shares(priority, GRID.cell_m, [q], [neighbour], R)[0]
    after = refinement.marginal_shares(priority, GRID.cell_m, [moved], [neighbour], R)[0]
    assert after >= before + refinement.MIN_GAIN


@settings(max_examples=100, deadline=None)
@given(which=st.integers(0, 2), q=POINT, others=st.lists(POINT, max_size=3))
def test_a_climb_gains_at_least_min_gain_and_avoids_the_augmentation(which, q, others) -> None:
    priority = PRIORITIES[which]
    banned = lambda pts: pts[:, 0] > q[0] + 5.0  # noqa: E731 -- "fire" east of the VA
    moved = refinement.refine(q, priority, GRID.cell_m, others, R, 25.0, banned)
    if moved is None:
        return  # no candidate gains enough: the forces keep the VA
    assert not banned(np.array([moved]))[0]
    assert np.hypot(moved[0] - q[0], moved[1] - q[1]) <= 25.0 + 1e-9
    shares = refinement.marginal_shares(priority, GRID.cell_m, [q, moved], others, R)
    assert shares[1] - shares[0] >= refinement.MIN_GAIN


FIRES = [(450.0, 450.0, 120.0), (200.0, 650.0, 60.0), (700.0, 150.0, 90.0)]


@settings(max_examples=200, deadline=None)
@given(fires=st.lists(st.sampled_from(FIRES), min_size=1, max_size=3), q=POINT,
       others=st.lists(POINT, max_size=4), reach=st.floats(5.0, 80.0))  # fmt: skip
def test_a_look_on_a_brains_maps_is_the_look_on_its_arrays(fires, q, others, reach) -> None:
    """``refine_windows`` (one compiled call on the maps) chooses as ``refine`` does on the
    whole priority map and the augmentation test: the same point, or both no climb."""
    east, north = GRID.cell_centre_m(*np.mgrid[: GRID.rows, : GRID.cols])
    fire = np.zeros(GRID.shape, dtype=bool)
    for fe, fn, r in fires:
        fire |= (east - fe) ** 2 + (north - fn) ** 2 <= r * r
    maps = FireMaps(GRID, mission.load("small").brain_radii, fire)
    want = refinement.refine(q, maps.priority, GRID.cell_m, others, R, reach,
                             maps.in_augmentation)  # fmt: skip
    got = refinement.refine_windows(q, maps.priority_windows, maps.augmentation, GRID.cell_m,
                                    np.array(others).reshape(-1, 2), R, reach)  # fmt: skip
    assert got == want


def test_nothing_to_gain_means_no_climb() -> None:
    zero = np.zeros(GRID.shape, dtype=np.float32)
    free = lambda pts: np.zeros(len(pts), dtype=bool)  # noqa: E731 -- no augmentation
    assert refinement.refine((450.0, 450.0), zero, GRID.cell_m, [], R, 25.0, free) is None


def _formed(refine: bool, after_s: float) -> tuple[mission.Mission, Brain]:
    """A brain on the small mission's round fire (radius 120 m) whose VA is outside the
    augmentation map (past the fire, r_l and the margin) and inside the VA area."""
    base = mission.load("small")
    m = msgspec.structs.replace(base, formation=msgspec.structs.replace(
        base.formation, refine=refine, refine_after_s=after_s))  # fmt: skip
    fire = disc_fire(m)
    maps = FireMaps(m.grid, m.brain_radii, fire)
    centre = maps.centre_m()
    assert centre is not None
    start = (
        centre[0] + 120.0 + m.uav.loiter_radius_m + m.formation.fire_margin_m + 40.0,
        centre[1],
    )
    assert not maps.augmented_at(*start)
    assert maps.va_reach_at(*start)
    brain = Brain(0, m.brain_config(), fire, Pose(*start, m.uav.alt_m, 0.0, 20.0))
    brain.va = np.array(start)
    return m, brain


def _last_climb(brain: Brain) -> float:
    return brain._climber.climbed_t if brain._climber is not None else -math.inf


@pytest.mark.parametrize("refine", [True, False])
def test_a_brain_climbs_only_after_refine_after_s_in_the_va_area(refine: bool) -> None:
    """A VA held in the VA area: the forces move it first; with refinement on, after
    refine_after_s it climbs (and every climb raised its share); with it off it never does."""
    m, brain = _formed(refine, 20.0)
    climbs, held = 0, 0
    for k in range(80):
        t = float(k) * m.formation.step_s
        before = tuple(brain.va.tolist())
        last_climb = _last_climb(brain)
        brain._place(Observation(t=t, pose=Pose(*brain.va.tolist(), m.uav.alt_m, 0.0, 20.0)))
        after = tuple(brain.va.tolist())
        if _last_climb(brain) == t:
            climbs += 1
            assert t >= 20.0  # never before refine_after_s in the VA area
            gain = refinement.marginal_shares(
                brain.maps.priority, m.area.cell_m, [before, after], [], m.r_cov_m
            )  # fmt: skip
            assert gain[1] - gain[0] >= refinement.MIN_GAIN
        elif t - last_climb < refinement.HOLD_S:
            held += 1
            assert after == before  # no climb found: the VA holds still after a climb
    assert (climbs > 0, held > 0) == (refine, refine)


def test_a_brain_that_refines_refuses_maps_without_priority() -> None:
    m = mission.load("small")
    fire = disc_fire(m)
    pose = Pose(0.0, 0.0, m.uav.alt_m, 0.0, 20.0)
    bare = FireMaps(m.grid, m.brain_radii, fire, priority=False)
    with pytest.raises(ValueError, match="priority"):
        Brain(0, m.brain_config(), bare, pose)
    off = msgspec.structs.replace(m, formation=msgspec.structs.replace(m.formation, refine=False))
    assert not Brain(0, off.brain_config(), bare, pose).maps.has_priority


@pytest.mark.parametrize("lag_r_l", [0.5, 2.0])
def test_a_va_climbs_only_while_its_uav_is_near(lag_r_l: float) -> None:
    """A formed VA whose UAV lags more than UAV_NEAR r_l behind never climbs (a chain of
    climbs must not outrun the camera); with its UAV near, it does."""
    m, brain = _formed(True, 5.0)
    climbs = 0
    for k in range(60):
        t = float(k) * m.formation.step_s
        uav = (brain.va[0], brain.va[1] + lag_r_l * m.uav.loiter_radius_m)
        brain._place(Observation(t=t, pose=Pose(*uav, m.uav.alt_m, 0.0, 20.0)))
        climbs += _last_climb(brain) == t
    assert (climbs > 0) == (lag_r_l < refinement.UAV_NEAR)
