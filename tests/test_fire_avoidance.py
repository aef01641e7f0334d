"""Fire avoidance (sec. 5.3.3 and beyond): the heat climb, arcs kept off known fire, and the
way back to the VA for a UAV off station by the fire."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core import guidance
from fmon.core.aircraft import Pose
from fmon.core.avoidance import FireGrid
from fmon.core.grid import Grid

M = mission.load("exp1")
P = M.plane_params


def test_heat_makes_the_uav_climb_then_return() -> None:
    from fmon.core.avoidance import heat_altitude

    target = heat_altitude(120.0, 80.0, 300.0, 300.0, 60.0, 300.0)
    assert target == 360.0  # too hot: climb
    assert heat_altitude(120.0, 80.0, 330.0, 300.0, 60.0, target) == 390.0  # still hot: higher
    assert heat_altitude(75.0, 80.0, 390.0, 300.0, 60.0, 390.0) == 390.0  # hysteresis band
    assert heat_altitude(40.0, 80.0, 390.0, 300.0, 60.0, 390.0) == 300.0  # safe: back down


def test_thermometer_reads_heat_over_burning_cells() -> None:
    from fmon.core.sensing import AMBIENT_C, thermometer

    burning = np.zeros(M.grid.shape, dtype=bool)
    burning[240:260, 240:260] = True
    hot = thermometer(M.grid, burning, 2500.0, 2500.0, 300.0)
    assert hot > M.guidance.heat_limit_c
    assert thermometer(M.grid, burning, 2500.0, 2500.0, 600.0) < M.guidance.heat_limit_c
    assert thermometer(M.grid, burning, 1000.0, 1000.0, 300.0) == AMBIENT_C


def test_fire_safe_turn_keeps_a_clear_arc_and_turns_away_from_fire() -> None:
    from fmon.core.avoidance import fire_safe_turn

    fire = np.zeros((100, 100), dtype=bool)
    fire[:, 60:] = True  # a fire wall east of x = 600 m
    omega_max = 0.3
    # heading west, away from the fire: the desired turn rate stands
    wall = FireGrid(fire, 10.0)
    west = Pose(500.0, 500.0, 300.0, math.pi, 20.0)
    assert fire_safe_turn(west, 0.05, omega_max, wall) == 0.05
    # heading east at it, 110 m short (turn radius 67 m): a hard turn that stays off it
    omega = fire_safe_turn(Pose(490.0, 500.0, 300.0, 0.0, 20.0), 0.0, omega_max, wall)
    assert abs(omega) > 0.5 * omega_max
    for t in (2.0, 4.0, 6.0, 8.0):
        assert 490.0 + 20.0 / omega * math.sin(omega * t) < 600.0


@settings(max_examples=300, deadline=None)
@given(
    east=st.floats(0.0, 400.0), north=st.floats(0.0, 400.0), yaw=st.floats(-4.0, 4.0),
    speed=st.floats(0.0, 25.0), omega=st.one_of(st.just(0.0), st.floats(-0.6, 0.6)),
)  # fmt: skip
def test_scalar_arc_check_matches_the_vector_arcs(east, north, yaw, speed, omega) -> None:
    """The per-step complex-plane walk (``_arc_clear``) sees the same cells as eq. 1."""
    from conftest import eq1_arc

    from fmon.core.avoidance import FIRE_LOOKAHEAD_S, _arc_clear

    rng = np.random.default_rng(int(east * 7 + north * 13) % 1000)
    fire = rng.random((40, 40)) < 0.03
    e, n = eq1_arc(east, north, yaw, speed, omega, FIRE_LOOKAHEAD_S)
    r, c = np.floor(n / 10.0).astype(int), np.floor(e / 10.0).astype(int)
    inside = (r >= 0) & (r < 40) & (c >= 0) & (c < 40)
    near_edge = (np.abs(n / 10.0 - np.round(n / 10.0)) < 1e-6) | (
        np.abs(e / 10.0 - np.round(e / 10.0)) < 1e-6
    )
    assume(not near_edge.any())  # a point on a cell border may round either way
    expected = not fire[r[inside], c[inside]].any()
    assert _arc_clear(east, north, yaw, speed, omega, fire, 10.0) == expected


def test_augmentation_shortcut_at_the_edge_of_its_reach() -> None:
    """Flying at a fire wall from just outside the augmentation map, at every speed: the arc
    meets fire just past the look-ups the shortcut skips, or just short of them."""
    from fmon.core.avoidance import _arc_clear
    from fmon.core.fire_map import FireMaps
    from fmon.core.grid import Grid
    from fmon.core.kernels import MapRadii

    grid = Grid(60, 60, 10.0)
    fire = np.zeros(grid.shape, dtype=bool)
    fire[:, 45:] = True  # a wall east of 450 m; the augmentation map starts at 270 m
    maps = FireMaps(grid, MapRadii.from_metres(grid.cell_m, 150.0, 100.0, 300.0, 20.0), fire)
    answers = set()
    for east in np.arange(240.0, 270.0, 0.7):
        for speed in np.arange(15.0, 26.5, 0.25):
            for yaw, omega in ((0.0, 0.0), (0.02, -0.01)):
                arc = (east, 300.0, yaw, speed, omega, maps.fire, grid.cell_m)
                clear = _arc_clear(*arc)
                assert _arc_clear(*arc, *maps.fire_clearance()) == clear, (east, speed)
                answers.add(clear)
    assert answers == {True, False}  # both sides of the edge were flown


@settings(max_examples=400, deadline=None)
@given(
    east=st.floats(-50.0, 650.0), north=st.floats(-50.0, 650.0), yaw=st.floats(-4.0, 4.0),
    speed=st.floats(0.0, 26.0), omega=st.one_of(st.just(0.0), st.floats(-0.3, 0.3)),
    seed=st.integers(0, 50),
)  # fmt: skip
def test_augmentation_shortcut_gives_the_arcs_answer(east, north, yaw, speed, omega, seed) -> None:
    """Skipping look-ups the augmentation map vouches for never changes the answer."""
    from fmon.core.avoidance import _arc_clear, fire_safe_turn
    from fmon.core.fire_map import FireMaps
    from fmon.core.grid import Grid
    from fmon.core.kernels import MapRadii

    grid = Grid(60, 60, 10.0)
    rng = np.random.default_rng(seed)
    fire = np.zeros(grid.shape, dtype=bool)
    r, c = rng.integers(10, 50, 2)
    fire[r - 5 : r + 5, c - 5 : c + 5] = rng.random((10, 10)) < 0.6
    radii = MapRadii.from_metres(grid.cell_m, 150.0, 100.0, 300.0, 20.0)
    maps = FireMaps(grid, radii, fire)
    args = (Pose(east, north, 300.0, yaw, speed), omega, 0.5, FireGrid(maps.fire, grid.cell_m))
    assert fire_safe_turn(*args, *maps.fire_clearance()) == fire_safe_turn(*args)
    arc = (east, north, yaw, speed, omega, maps.fire, grid.cell_m)
    assert _arc_clear(*arc, *maps.fire_clearance()) == _arc_clear(*arc)


@pytest.mark.parametrize("goal", [True, False])
def test_a_uav_off_station_over_a_bay_in_the_fire_flies_out_to_its_va(goal: bool) -> None:
    """An unburned bay (200 x 600 m) inside a fire 1 km across: nearest-clear turns keep a
    UAV circling in the bay; with its VA as ``goal`` it crosses the fire's least to it."""
    from fmon.core.avoidance import fire_safe_turn

    cell = 10.0
    fire = Grid(200, 200, cell).disc(500.0)
    fire[90:110, 70:130] = False  # the bay
    va = (1000.0, 1000.0 - 500.0 - 200.0)  # 200 m south of the fire
    east, north, yaw, speed = 1000.0, 1000.0, 0.0, 20.0
    omega_max = guidance.max_turn_rate(speed, P.max_bank_rad)
    reached, over_fire_s = math.inf, 0.0
    for k in range(1200):  # 120 s at 10 Hz, a constant-speed unicycle
        bearing = math.atan2(va[1] - north, va[0] - east)
        demand = max(-omega_max, min(omega_max, guidance.wrap(bearing - yaw)))
        omega = fire_safe_turn(
            Pose(east, north, 300.0, yaw, speed), demand, omega_max, FireGrid(fire, cell),
            goal=va if goal else None,
        )  # fmt: skip
        yaw += omega * 0.1
        east, north = east + speed * math.cos(yaw) * 0.1, north + speed * math.sin(yaw) * 0.1
        over_fire_s += 0.1 * bool(fire[math.floor(north / cell), math.floor(east / cell)])
        if math.hypot(east - va[0], north - va[1]) < 150.0:
            reached = min(reached, k * 0.1)
    if goal:
        assert reached < 60.0  # ~800 m to fly
        assert over_fire_s < 25.0  # 400 m of fire lie between the bay and the VA: 20 s
    else:
        assert reached == math.inf  # the failure mode the goal is for
