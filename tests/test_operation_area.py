"""An operation area smaller than the grid ([area] operation: GeoJSON polygons): VAs and
their loiter circles stay inside it, and ``outside_area_s`` is measured against it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from conftest import run_fmon

from fmon import mission
from fmon.sim.engine import Engine

BUNDLED = Path(mission.files.bundled_dir())
EXP2_1 = mission.load("exp2_1")
#: the grid with its north-east cut off along x + y = 6000 m: the fire's ring (~470 m round
#: the centre) comes within 430 m of where a VA may be
CUT = [(0.0, 0.0), (5000.0, 0.0), (5000.0, 1000.0), (1000.0, 5000.0), (0.0, 5000.0)]


def _geojson(m: mission.Mission, ring: list[tuple[float, float]]) -> dict:
    pts = [list(reversed(m.origin.to_geo(e, n))) for e, n in ring]
    return {"type": "Polygon", "coordinates": [[*pts, pts[0]]]}


def _mission(tmp_path: Path, ring: list[tuple[float, float]] | None) -> Path:
    """exp2_1 with ``ring`` (local metres) as its operation area."""
    text = (BUNDLED / "exp2_1.toml").read_text()
    text = text.replace('constants = "constants/tuned.toml"', 'constants = "tuned.toml"')
    (tmp_path / "tuned.toml").write_text((BUNDLED / "constants" / "tuned.toml").read_text())
    if ring is not None:
        (tmp_path / "op.geojson").write_text(json.dumps(_geojson(EXP2_1, ring)))
        text = text.replace("[area]\n", '[area]\noperation = "op.geojson"\n', 1)
    path = tmp_path / "m.toml"
    path.write_text(text)
    return path


def test_vas_and_uavs_stay_inside_a_cut_operation_area(tmp_path) -> None:
    m = mission.load(str(_mission(tmp_path, CUT)))
    assert m.area.operation_polygons  # read from the file into the mission
    shape = m.brain_config().formation.inside_shape
    engine = Engine(m, seed=1)
    assert not engine._team_step  # shapely's fence between a brain's compiled steps
    r = engine.run()
    vas = r.tracks["va"][r.tracks["t"] >= 300.0].reshape(-1, 2)
    assert shapely.contains_xy(shape.buffer(1.0), vas[:, 0], vas[:, 1]).all()
    # the UAVs too, from the start line on
    uavs = r.tracks["uav"].reshape(-1, 2)
    assert shapely.contains_xy(m.operation_area, uavs[:, 0], uavs[:, 1]).all()
    assert r.stats["outside_area_s"] == 0.0
    assert r.final["collisions"] == 0.0
    # without it the same team's VAs go where the cut area does not let them
    free = Engine(EXP2_1, seed=1).run()
    beyond = free.tracks["va"][free.tracks["t"] >= 300.0].reshape(-1, 2)
    assert not shapely.contains_xy(shape, beyond[:, 0], beyond[:, 1]).all()


def test_the_geofence_follows_an_operation_area_of_polygons(tmp_path) -> None:
    """A start line 150 m inside the area's south-west edges, 350 m inside the grid's:
    the planes' first turns towards the fire would cross the area's edge (16-18 s outside
    with only the grid fenced); the polygon fence keeps them in."""
    ring = [(200.0, 200.0), (5000.0, 200.0), (5000.0, 5000.0), (200.0, 5000.0)]
    path = _mission(tmp_path, ring)
    text = path.read_text()
    for key in ("base_east_m", "base_north_m"):
        text = text.replace(f"{key} = 400.0", f"{key} = 600.0")
    path.write_text(text)
    m = mission.load(str(path))
    fence = m.brain_config().formation.inside_fence
    assert fence.outside(np.array([150.0, 2500.0]), np.array([2500.0, 2500.0])).tolist() == [
        True, False,
    ]  # fmt: skip
    r = Engine(m, seed=0, duration_s=120.0).run()
    assert r.stats["outside_area_s"] == 0.0
    uavs = r.tracks["uav"].reshape(-1, 2)
    assert shapely.contains_xy(m.operation_area, uavs[:, 0], uavs[:, 1]).all()


@pytest.mark.parametrize(
    ("ring", "said"),
    [
        (
            [(0.0, 0.0), (6000.0, 0.0), (6000.0, 5000.0), (0.0, 5000.0)],
            "area.operation lies (partly) outside the area's grid",
        ),
        (
            [(1500.0, 1500.0), (3500.0, 1500.0), (3500.0, 3500.0), (1500.0, 3500.0)],
            "start points lie outside area.operation",
        ),
        ([(0.0, 0.0), (5000.0, 0.0), (0.0, 5000.0), (5000.0, 5000.0)], "not valid"),
    ],
    ids=["beyond the grid", "base outside", "self-intersecting"],
)
def test_a_bad_operation_area_is_one_line_and_exit_2(tmp_path, ring, said) -> None:
    path = _mission(tmp_path, ring)
    r = run_fmon(["sim", "--mission", str(path), "--duration", "5", "--out", str(tmp_path)])
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert said in lines[0]


def test_the_operation_area_travels_inside_the_mission(tmp_path) -> None:
    m = mission.load(str(_mission(tmp_path, CUT)))
    ring = np.array(m.operation_area.geoms[0].exterior.coords)
    assert np.abs(ring[:-1] - np.array(CUT)).max() < 0.1  # the same ground, to 0.1 m
    assert m.operation_area.area == pytest.approx(5000.0**2 - 0.5 * 4000.0**2, rel=1e-4)


def test_the_geofence_turns_a_plane_back_before_the_edge() -> None:
    from fmon.core import airspace, avoidance
    from fmon.core.aircraft import Pose

    box = airspace.BoxFence((30.0, 30.0, 4970.0, 4970.0))
    omega_max = 0.3
    middle = Pose(2500.0, 2500.0, 300.0, 0.0, 20.0)
    assert airspace.fenced_turn(middle, 0.0, omega_max, box) is None  # not looked at
    heading_out = Pose(4900.0, 2500.0, 300.0, 0.0, 20.0)  # 70 m from the east edge, east
    turn = airspace.fenced_turn(heading_out, 0.0, omega_max, box)
    assert turn is not None
    assert abs(turn) >= 0.5 * omega_max  # a hard turn, either way
    along = Pose(4900.0, 2500.0, 300.0, 0.5 * np.pi, 20.0)  # along the edge, north
    assert airspace.fenced_turn(along, 0.0, omega_max, box) is None
    # with fire on the left (north-west of it) the fence turns it right, away from both
    fire = np.zeros((500, 500), dtype=bool)
    fire[255:300, 440:490] = True
    grid = avoidance.FireGrid(fire, 10.0)
    right = airspace.fenced_turn(heading_out, 0.0, omega_max, box, grid)
    assert right is not None
    assert right < 0  # clockwise, south: off the fire
