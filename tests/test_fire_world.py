"""The true fire: cellular-automaton rules (sec. 3.3), spread laws and table 2 growth."""

from __future__ import annotations

import numpy as np
import pytest

from fmon import mission
from fmon.core import fire_spread
from fmon.core.fire_spread import (
    NEIGHBOURS,
    CellState,
    FireWorld,
    Terrain,
    Wind,
    alexandridis_probabilities,
    uniform_probabilities,
)
from fmon.core.grid import Grid

GRID = Grid(41, 41, 10.0)


def _world(p: float = 0.5, burn: int = 3, seed: int = 0, diag: float = 1.0) -> FireWorld:
    return FireWorld(GRID, uniform_probabilities(p, diag), burn, np.random.default_rng(seed))


def test_burning_cells_burn_for_burn_steps_then_stay_burned() -> None:
    w = _world(p=0.0, burn=3)
    w.ignite(20, 20)
    for _ in range(2):
        w.step()
        assert w.state[20, 20] == CellState.BURNING
    w.step()
    assert w.state[20, 20] == CellState.BURNED
    for _ in range(5):
        w.step()
    assert w.state[20, 20] == CellState.BURNED
    assert w.fire_cells == 1
    assert w.burning_cells == 0


def test_front_burns_keeps_a_cell_burning_while_fuel_lies_beside_it() -> None:
    w = FireWorld(GRID, uniform_probabilities(0.0, 1.0), 3, np.random.default_rng(0),
                  front_burns=True)  # fmt: skip
    w.ignite(20, 20)
    for _ in range(10):  # p 0: its neighbours stay burnable
        w.step()
    assert w.state[20, 20] == CellState.BURNING


def test_front_burns_cell_goes_out_burn_steps_after_nothing_beside_it_can_burn() -> None:
    state = np.full(GRID.shape, CellState.NON_BURNABLE, dtype=np.uint8)
    state[19:22, 19:22] = CellState.BURNABLE
    w = FireWorld(GRID, uniform_probabilities(1.0, 1.0), 3, np.random.default_rng(0), state,
                  front_burns=True)  # fmt: skip
    w.ignite(20, 20)
    w.step()  # its eight neighbours catch fire: nothing burnable is left
    assert w.fire_cells == 9
    w.step()
    assert w.state[20, 20] == CellState.BURNING
    w.step()  # burned 3 updates: out; the ring has burned 2
    assert w.state[20, 20] == CellState.BURNED
    assert w.burning_cells == 8
    w.step()
    assert w.burning_cells == 0


def test_front_burns_leaves_no_unburned_pocket() -> None:
    """A burnable cell ringed by fire: a ring burning one update leaves it unburned about
    two times in three (0.95^8); a front that burns while fuel lies beside it never does."""

    def pocket_burns(front_burns: bool, seed: int) -> bool:
        state = np.full(GRID.shape, CellState.NON_BURNABLE, dtype=np.uint8)
        state[19:22, 19:22] = CellState.BURNING
        state[20, 20] = CellState.BURNABLE
        w = FireWorld(GRID, uniform_probabilities(0.05, 1.0), 1, np.random.default_rng(seed),
                      state, front_burns=front_burns)  # fmt: skip
        for _ in range(300):
            w.step()
        return bool(w.on_fire[20, 20])

    assert all(pocket_burns(True, seed) for seed in range(20))
    assert sum(not pocket_burns(False, seed) for seed in range(20)) >= 6  # expected 13


def test_masks_follow_the_state_and_old_ones_stay_as_they_were() -> None:
    """``on_fire`` and ``burning`` are refreshed in the changed box only: they must equal
    the state's own, step after step, and an array read before a step must not change."""
    w = _world(p=0.2, burn=4, seed=3, diag=0.5)
    w.ignite(20, 20)
    for _ in range(25):
        before, state_before = w.on_fire, w.state.copy()
        w.step()
        assert np.array_equal(w.on_fire, w.state >= CellState.BURNING)
        assert np.array_equal(w.burning, w.state == CellState.BURNING)
        assert np.array_equal(before, state_before >= CellState.BURNING)
    assert 50 < w.fire_cells < GRID.size  # the fire did spread: the test saw changes


def test_non_burnable_cells_never_ignite() -> None:
    state = np.full(GRID.shape, CellState.NON_BURNABLE, dtype=np.uint8)
    state[20, 20] = CellState.BURNABLE
    w = FireWorld(GRID, uniform_probabilities(1.0, 1.0), 5, np.random.default_rng(0), state)
    w.ignite(20, 20)
    for _ in range(10):
        w.step()
    assert w.fire_cells == 1


def test_certain_spread_grows_one_ring_per_step() -> None:
    w = _world(p=1.0, burn=100)
    w.ignite(20, 20)
    for k in range(1, 6):
        w.step()
        assert w.fire_cells == (2 * k + 1) ** 2  # Moore neighbourhood: a growing square


def test_diagonal_factor_zero_is_von_neumann() -> None:
    w = _world(p=1.0, burn=100, diag=0.0)
    w.ignite(20, 20)
    for k in range(1, 5):
        w.step()
        assert w.fire_cells == 2 * k * (k + 1) + 1  # a growing diamond


def test_uniform_spread_probability_per_neighbour() -> None:
    """One burning cell for one step: each neighbour ignites with p (binomial check)."""
    p, trials, ignited = 0.3, 400, 0
    rng = np.random.default_rng(7)
    for _ in range(trials):
        w = FireWorld(GRID, uniform_probabilities(p, 1.0), 10, rng)
        w.ignite(20, 20)
        ignited += w.step().size
    n = trials * 8
    assert abs(ignited / n - p) < 4 * np.sqrt(p * (1 - p) / n)


def test_step_returns_the_new_fire_cells() -> None:
    w = _world(p=0.4, burn=4, seed=3)
    w.ignite(20, 20)
    before = w.on_fire.copy()
    new = w.step()
    after = w.on_fire
    assert set(new.tolist()) == set(np.flatnonzero(after & ~before).tolist())


def test_same_seed_same_fire_different_seed_different_fire() -> None:
    def run(seed: int) -> np.ndarray:
        w = _world(p=0.2, burn=5, seed=seed)
        w.ignite(20, 20)
        for _ in range(15):
            w.step()
        return w.state.copy()

    assert np.array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


def test_fire_at_the_border_does_not_wrap() -> None:
    w = _world(p=1.0, burn=100)
    w.ignite(0, 0)
    w.step()
    assert w.fire_cells == 4
    assert not w.on_fire[-1, -1]
    assert not w.on_fire[0, -1]


def _flat_terrain(slope_east: float = 0.0) -> Terrain:
    east = np.arange(GRID.cols)[None, :] * GRID.cell_m * np.ones((GRID.rows, 1))
    return Terrain(
        elevation_m=slope_east * east,
        p_veg=np.zeros(GRID.shape),
        p_den=np.zeros(GRID.shape),
    )


def _direction(dr: int, dc: int) -> int:
    """Index of the source offset whose spread goes in direction (north dr, east dc)."""
    return NEIGHBOURS.index((-dr, -dc))


def test_alexandridis_calm_flat_is_p_h() -> None:
    p = alexandridis_probabilities(GRID, _flat_terrain(), Wind(0.0, 1.0, 0.0))
    inner = p[:, 1:-1, 1:-1]
    assert np.allclose(inner, fire_spread.P_H)


def test_alexandridis_wind_pushes_fire_downwind() -> None:
    v = 8.0
    p = alexandridis_probabilities(GRID, _flat_terrain(), Wind(v, 1.0, 0.0))  # blows to east
    east, west, north = (p[_direction(*d), 20, 20] for d in ((0, 1), (0, -1), (1, 0)))
    assert east == pytest.approx(min(1.0, fire_spread.P_H * np.exp(fire_spread.WIND_C1 * v)))
    expected_west = fire_spread.P_H * np.exp(fire_spread.WIND_C1 * v - 2 * fire_spread.WIND_C2 * v)
    assert west == pytest.approx(expected_west, rel=1e-5)
    assert west < north < east


def test_alexandridis_uphill_faster_and_diagonal_uses_longer_distance() -> None:
    rise = 0.1  # 1 m per 10 m cell eastward
    p = alexandridis_probabilities(GRID, _flat_terrain(rise), Wind(0.0, 1.0, 0.0))
    up, down = p[_direction(0, 1), 20, 20], p[_direction(0, -1), 20, 20]
    diag = p[_direction(1, 1), 20, 20]
    slope = np.degrees(np.arctan(rise * 10.0 / 10.0))
    slope_diag = np.degrees(np.arctan(rise * 10.0 / (10.0 * np.sqrt(2))))
    assert up == pytest.approx(fire_spread.P_H * np.exp(fire_spread.SLOPE_A * slope), rel=1e-5)
    assert down == pytest.approx(fire_spread.P_H * np.exp(-fire_spread.SLOPE_A * slope), rel=1e-5)
    assert diag == pytest.approx(
        min(1.0, fire_spread.P_H * np.exp(fire_spread.SLOPE_A * slope_diag)), rel=1e-5
    )
    assert (p <= 1.0).all()
    assert (p >= 0.0).all()


def test_alexandridis_mission_spreads_downwind_and_uphill(tmp_path) -> None:
    """Wind to the east and a slope rising to the north shift the fire north-east."""
    text = (mission.bundled_dir() / "small.toml").read_text()
    text = text.replace(
        "p_spread = 0.025",
        'p_spread = 0.025\nlaw = "alexandridis"\nwind_speed_m_s = 6.0\n'
        "wind_toward_deg = 90.0\nslope_deg = 20.0\nuphill_toward_deg = 0.0",
    )
    text = text.replace(
        "front_burns = true\nburn_steps = 65", "front_burns = false\nburn_steps = 1"
    )
    assert "front_burns = false" in text  # the edits above took
    assert 'law = "alexandridis"' in text
    m = mission.parse(text, str(tmp_path / "windy.toml"))
    row0, col0 = (int(v) for v in m.grid.cell_of(*m.ignition_m))
    shifts = []
    for seed in range(3):
        w = fire_spread.initial_fire(m.grid, m.fire_start, np.random.default_rng(seed))
        for _ in range(8):
            w.step()
        rows, cols = np.nonzero(w.on_fire)
        shifts.append((rows.mean() - row0, cols.mean() - col0))
    north, east = np.mean(shifts, axis=0)
    assert east > 2.0
    assert north > 1.0


@pytest.mark.parametrize(("name", "final"), [("exp1", 800), ("exp2", 3400), ("exp3", 3050)])
def test_table_2_fire_sizes_mean_of_3_seeds(name: str, final: int) -> None:
    m = mission.load(name)
    initial, finals = [], []
    for seed in range(3):
        w = fire_spread.initial_fire(m.grid, m.fire_start, np.random.default_rng(seed))
        initial.append(w.fire_cells)
        for _ in range(m.mission.fire_updates):
            w.step()
        finals.append(w.fire_cells)
    assert np.mean(initial) == pytest.approx(m.fire.initial_cells, rel=0.02)
    assert np.mean(finals) == pytest.approx(final, rel=0.15)
