"""Ground a mission names by shape: GeoJSON polygons (WGS84, holes allowed) read, checked
and laid on the mission grid with ``shapely`` (the fire's perimeter, unburnable ground).

A mission keeps the polygons themselves (``[fire] perimeter_polygons``: [lon, lat] rings,
filled from the file ``[fire] perimeter`` names when it is read), so the mission the ground
base announces is whole: an agent or a world sim on another machine needs no file. A cell
is inside when its centre is (``shapely.contains_xy`` in the mission's local frame).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import MultiPolygon, Polygon

from fmon.core.geo import GeoOrigin
from fmon.core.grid import Grid

MAX_GEOJSON_BYTES = 16 << 20  #: a perimeter file larger than this is not one
MAX_POLYGONS = 1000
MAX_POINTS = 200_000  #: in all the rings of a file

Ring = list[tuple[float, float]]  #: [lon, lat] points, first = last
Polygons = list[list[Ring]]  #: polygons, each a shell and its holes


class GeometryError(ValueError):
    """Polygons that cannot be used; one line for the user."""


def read_polygons(path: Path) -> Polygons:
    """The polygons of a GeoJSON file (a FeatureCollection, a Feature or a bare Polygon or
    MultiPolygon; other geometries are refused): [lon, lat] rings, WGS84 as RFC 7946 says."""
    if not path.is_file():
        raise GeometryError(f"{path}: not a file")
    if path.stat().st_size > MAX_GEOJSON_BYTES:
        raise GeometryError(f"{path}: larger than {MAX_GEOJSON_BYTES >> 20} MB")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as err:
        raise GeometryError(f"{path}: not GeoJSON: {str(err).splitlines()[0]}") from None
    out: Polygons = []
    for geometry in _geometries(doc, path):
        kind, coords = geometry.get("type"), geometry.get("coordinates")
        polygons = [coords] if kind == "Polygon" else coords if kind == "MultiPolygon" else None
        if polygons is None or not isinstance(polygons, list):
            raise GeometryError(f"{path}: a {kind} where polygons were expected")
        out.extend(_polygon(p, path) for p in polygons)
    if not out:
        raise GeometryError(f"{path}: no polygon")
    if len(out) > MAX_POLYGONS or sum(len(r) for p in out for r in p) > MAX_POINTS:
        raise GeometryError(f"{path}: more than {MAX_POLYGONS} polygons or {MAX_POINTS} points")
    return out


def _geometries(doc: object, path: Path) -> list[dict]:
    if not isinstance(doc, dict):
        raise GeometryError(f"{path}: not a GeoJSON object")
    kind = doc.get("type")
    if kind == "FeatureCollection":
        features = doc.get("features")
        if not isinstance(features, list):
            raise GeometryError(f"{path}: a FeatureCollection without features")
        return [g for f in features for g in _geometries(f, path)]
    if kind == "Feature":
        geometry = doc.get("geometry")
        return [] if geometry is None else _geometries(geometry, path)
    if kind == "GeometryCollection":
        return [g for x in doc.get("geometries") or [] for g in _geometries(x, path)]
    return [doc]


def _polygon(rings: object, path: Path) -> list[Ring]:
    if not isinstance(rings, list) or not rings:
        raise GeometryError(f"{path}: an empty polygon")
    out = []
    for ring in rings:
        try:
            points = [(float(p[0]), float(p[1])) for p in ring]
        except (TypeError, ValueError, IndexError):
            raise GeometryError(f"{path}: a ring that is not a list of [lon, lat]") from None
        if len(points) < 4 or points[0] != points[-1]:
            raise GeometryError(f"{path}: a ring of fewer than 4 points or not closed")
        if not all(-180 <= lon <= 180 and -90 <= lat <= 90 for lon, lat in points):
            raise GeometryError(f"{path}: coordinates outside [-180, 180] x [-90, 90]")
        out.append(points)
    return out


#: the last few ``to_local`` results, by the polygons object itself: a mission's frozen
#: polygons are converted once, not on every read of its fire (rules, start line, fire)
_LOCAL: dict[tuple[int, GeoOrigin], tuple[Polygons, MultiPolygon]] = {}


def to_local(polygons: Polygons, origin: GeoOrigin) -> MultiPolygon:
    """The polygons in the mission's local metres; ``GeometryError`` when one is empty or
    invalid (a self-intersecting ring, a hole outside its shell: ``shapely.is_valid``)."""
    key = (id(polygons), origin)
    hit = _LOCAL.get(key)
    if hit is not None and hit[0] is polygons:
        return hit[1]
    shape = _to_local(polygons, origin)
    if len(_LOCAL) >= 16:
        _LOCAL.clear()
    _LOCAL[key] = (polygons, shape)  # holding the polygons: their id is not reused
    return shape


def _to_local(polygons: Polygons, origin: GeoOrigin) -> MultiPolygon:
    shapes = []
    for k, rings in enumerate(polygons):
        local = [[origin.to_local(lat, lon) for lon, lat in ring] for ring in rings]
        shape = Polygon(local[0], local[1:])
        if shape.is_empty or shape.area <= 0.0:
            raise GeometryError(f"polygon {k + 1} is empty")
        if not shape.is_valid:
            why = shapely.is_valid_reason(shape)
            raise GeometryError(f"polygon {k + 1} is not valid: {why}")
        shapes.append(shape)
    return MultiPolygon(shapes)


def cells_inside(shape: MultiPolygon, grid: Grid) -> npt.NDArray[np.bool_]:
    """(rows, cols): the cells whose centres lie in ``shape``."""
    east = (np.arange(grid.cols) + 0.5) * grid.cell_m
    north = (np.arange(grid.rows) + 0.5) * grid.cell_m
    ee, nn = np.meshgrid(east, north)
    shapely.prepare(shape)
    return np.asarray(shapely.contains_xy(shape, ee, nn), dtype=bool)


def area_polygon(grid: Grid) -> Polygon:
    """The operation area (the grid) in local metres."""
    return shapely.box(0.0, 0.0, grid.width_m, grid.height_m)
