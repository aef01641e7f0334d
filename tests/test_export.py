"""GIS exports (fmon export, sim/export.py): the fire's perimeter traced from the cells,
and a run as GeoJSON and KML that their own parsers (geojson, fastkml, shapely) read, in
WGS84 that lands back on the run's local metres."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import geojson
import numpy as np
import pytest
import shapely
from fastkml import kml
from shapely.geometry import Polygon, shape

from fmon import mission
from fmon.core.perimeter import perimeter
from tests.conftest import run_fmon

CELL = 10.0


def _area(poly: list) -> float:
    return Polygon(poly[0], poly[1:]).area


def test_a_cell_is_a_square_and_an_island_is_a_hole() -> None:
    fire = np.zeros((10, 10), dtype=bool)
    fire[3, 4] = True  # row 3 (north 30-40 m), col 4 (east 40-50 m)
    (square,) = perimeter(fire, CELL)
    assert Polygon(square[0]).bounds == (40.0, 30.0, 50.0, 40.0)
    fire[:] = False
    fire[2:8, 2:8] = True
    fire[4:6, 4:6] = False  # an unburnt island of 4 cells inside 36
    (ring,) = perimeter(fire, CELL)
    assert len(ring) == 2  # the exterior and one hole
    assert Polygon(ring[0]).area == pytest.approx(36 * CELL**2)
    # the hole's corners are cut by a quarter of a cell's diagonal each (module docstring)
    assert _area(ring) == pytest.approx(32 * CELL**2, abs=4 * CELL**2 / 8)
    assert shapely.is_ccw(Polygon(ring[0]).exterior)  # RFC 7946: exteriors anticlockwise
    assert not shapely.is_ccw(Polygon(ring[1]).exterior)


def test_separate_fires_are_separate_polygons_largest_first_and_all_valid() -> None:
    fire = np.zeros((40, 40), dtype=bool)
    fire[2:6, 2:6] = True
    fire[20:30, 20:30] = True
    polys = perimeter(fire, CELL)
    assert [round(_area(p)) for p in polys] == [100 * CELL**2, 16 * CELL**2]
    rng = np.random.default_rng(3)
    for _ in range(50):  # ragged fires, diagonal neighbours: every polygon valid
        ragged = rng.random((30, 30)) < 0.45
        assert all(Polygon(p[0], p[1:]).is_valid for p in perimeter(ragged, CELL))


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("run")
    r = run_fmon(["sim", "--mission", "small", "--uavs", "3", "--duration", "130", "--lose",
                  "2@90", "--out", str(out), "--json"])  # fmt: skip
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_an_offline_run_as_geojson_lands_on_its_local_metres(run, tmp_path) -> None:
    path = tmp_path / "run.geojson"
    r = run_fmon(["export", "geojson", run["manifest"], "--out", str(path)])
    assert r.returncode == 0, r.stderr
    checked = geojson.loads(path.read_text())  # (it rounds coordinates to 6 digits)
    assert checked.is_valid, checked.errors()
    doc = json.loads(path.read_text())
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    m = mission.load("small")
    # the fire at 0, 60, 120 and the end, its area the cells' (less the holes' cut corners)
    fires = [f for f in doc["features"] if f["properties"]["kind"] == "fire"]
    assert [f["properties"]["t_s"] for f in fires] == [0, 60, 120, 130]
    for f in fires:
        local = shapely.transform(shape(f["geometry"]), lambda p: np.array(
            [m.origin.to_local(lat, lon) for lon, lat in p]))  # fmt: skip
        assert local.is_valid
        cells = f["properties"]["cells"]
        assert local.area == pytest.approx(cells * CELL**2, rel=0.05)
    # tracks: one per UAV and VA, the lost UAV's ending where it left
    assert kinds.count("uav_track") == 3
    assert kinds.count("va_track") == 3
    tracks = {f["properties"]["uav"]: f for f in doc["features"]
              if f["properties"]["kind"] == "uav_track"}  # fmt: skip
    assert tracks[2]["properties"]["t_end_s"] < 92
    assert tracks[0]["properties"]["t_end_s"] == 130
    with Path(run["trajectory"]).open() as f:
        first = next(row for row in csv.DictReader(f) if row["uav"] == "0")
    lon, lat, alt = tracks[0]["geometry"]["coordinates"][0]
    assert (lat, lon) == pytest.approx((float(first["lat_deg"]), float(first["lon_deg"])),
                                       abs=1e-7)  # fmt: skip
    assert alt == pytest.approx(float(first["alt_m"]))
    # at the end, a loiter circle and a coverage disc round each VA still flying
    circles = [f for f in doc["features"] if f["properties"]["kind"] == "loiter_circle"]
    assert sorted(f["properties"]["uav"] for f in circles) == [0, 1]
    c = shapely.transform(shape(circles[0]["geometry"]), lambda p: np.array(
        [m.origin.to_local(lat, lon) for lon, lat in p]))  # fmt: skip
    r_l = m.uav.loiter_radius_m
    assert c.area == pytest.approx(np.pi * r_l**2, rel=0.01)


def test_a_run_as_kml_opens_in_a_kml_parser(tmp_path) -> None:
    """(A mission log's export: tests/test_stack.py, with the log it records.)"""
    out = tmp_path / "o"
    r = run_fmon(["sim", "--mission", "small", "--uavs", "2", "--duration", "60", "--out",
                  str(out), "--json"])  # fmt: skip
    assert r.returncode == 0, r.stderr
    manifest = json.loads(r.stdout)["manifest"]
    path = tmp_path / "run.kml"
    r = run_fmon(["export", "kml", manifest, "--out", str(path)])
    assert r.returncode == 0, r.stderr
    doc = kml.KML.from_string(path.read_bytes()).features[0]
    folders = {f.name: f for f in doc.features}
    assert set(folders) == {"fire", "uav_track", "va_track", "loiter_circle", "coverage_disc"}
    assert len(folders["uav_track"].features) == 2
    assert type(folders["uav_track"].features[0].geometry).__name__ == "LineString"
    assert len(folders["fire"].features) == 2  # at 0 and 60 s
    geojson_path = tmp_path / "run.geojson"
    assert run_fmon(["export", "geojson", manifest, "--out", str(geojson_path)]).returncode == 0
    assert sum(len(f.features) for f in doc.features) == len(
        json.loads(geojson_path.read_text())["features"]
    )


def test_what_cannot_be_exported_is_one_line(run, tmp_path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x05\x00\x00\x00hello")
    for args in (["export", "geojson", str(junk)], ["export", "shp", run["manifest"]],
                 ["export", "kml", str(tmp_path / "none.json")]):  # fmt: skip
        r = run_fmon(args)
        assert r.returncode == 2, args
        assert r.stderr.count("\n") == 1, r.stderr
    changed = tmp_path / "changed_manifest.json"
    manifest = json.loads(Path(run["manifest"]).read_text())
    manifest["mission"]["resolved_sha256"] = "0" * 64
    changed.write_text(json.dumps(manifest))
    r = run_fmon(["export", "geojson", str(changed)])
    assert r.returncode == 2
    assert "has changed since the run" in r.stderr
