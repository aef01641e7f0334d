"""A run for GIS tools: GeoJSON (RFC 7946) and KML 2.2 of the fire, the tracks and the
formation, in WGS84.

What is exported (``features``), each with a ``kind`` property:

* ``fire``: the fire's perimeter (``core.perimeter``: cells on fire, islands as holes) at
  every kept frame of the run (``RunResult.fire_frames``: each minute and the end), ``t_s``;
* ``uav_track`` / ``va_track``: each UAV's and each VA's path, one point a second
  ([lon, lat, alt above the area's origin] for the UAV), ``uav``, ``t_start_s``,
  ``t_end_s``; a UAV that left or fell silent has its track end there (a gap splits it);
* ``loiter_circle`` / ``coverage_disc``: each UAV's circle of r_l round its last VA, and
  the VA's disc of r_cov, at the end.

A run is its mission log (``.mcap``: the ground base's, ``fmon sim --full``'s),
replayed, or the manifest of an offline run (``*_manifest.json``), flown again: the
offline engine is deterministic, and the manifest names the mission file (whose hash must
still match), team, seed, duration and losses.
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from fmon import mission as mission_mod
from fmon.core import perimeter
from fmon.core.run_result import RunResult
from fmon.mission import Mission
from fmon.sim.engine import Engine

CIRCLE_POINTS = 64  #: vertices of an exported circle


class ExportError(ValueError):
    """A source that cannot be exported; one line."""


def load_run(source: Path) -> tuple[Mission, RunResult]:
    """The mission and result of a mission log or an offline run's manifest (module
    docstring)."""
    if source.suffix == ".json":
        return _refly(source)
    from fmon.groundbase.replay import ReplayError, replay_mission

    try:
        return replay_mission(source)
    except ReplayError as err:
        raise ExportError(str(err)) from None


def _refly(path: Path) -> tuple[Mission, RunResult]:
    try:
        manifest = json.loads(path.read_text())
        engine, spec = manifest["engine"], manifest["mission"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ExportError(f"{path}: not a run manifest: {err}") from None
    if engine != "offline":
        raise ExportError(f"{path}: a {engine} run: export its mission log (.mcap)")
    try:
        m = mission_mod.load(spec["file"])
    except (mission_mod.MissionError, KeyError) as err:
        raise ExportError(f"{path}: its mission: {err}") from None
    if spec.get("profile") == "paper":
        m = mission_mod.paper_profile(m)
    if mission_mod.digest(m) != spec.get("resolved_sha256"):
        raise ExportError(f"{path}: the mission {spec['file']} has changed since the run")
    lost = {int(k): float(v) for k, v in manifest.get("lost", {}).items()}
    e = Engine(m, uavs=manifest["uavs"], seed=manifest["seed"],
               duration_s=manifest.get("duration_s"), lost=lost,
               lost_plane=manifest.get("lost_plane") or "vanish")  # fmt: skip
    return m, e.run()


def _circle(m: Mission, centre: np.ndarray, radius: float) -> list[list[list[float]]]:
    a = np.linspace(0.0, 2.0 * math.pi, CIRCLE_POINTS + 1)
    a[-1] = 0.0  # closed exactly
    return [m.origin.lonlat(centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a))]


def _runs(valid: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of every run of True in ``valid`` at least two long."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], valid.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= 2]


def _feature(geometry: dict, **props: object) -> dict:
    return {"type": "Feature", "geometry": geometry, "properties": props}


def features(m: Mission, result: RunResult) -> list[dict]:
    """The run as GeoJSON features (module docstring)."""
    out = []
    for t, fire in sorted(result.fire_frames.items()):
        geometry = perimeter.geojson_multipolygon(fire, m.grid.cell_m, m.origin)
        if geometry is not None:
            out.append(_feature(geometry, kind="fire", t_s=t, cells=int(fire.sum())))
    tr = result.tracks
    t = tr["t"]
    for kind, key in (("uav_track", "uav"), ("va_track", "va")):
        pts = tr[key]
        for k in range(pts.shape[1]):
            valid = np.isfinite(pts[:, k]).all(axis=1)
            if key == "uav":
                valid &= np.isfinite(tr["alt"][:, k])
            for a, b in _runs(valid):
                alt = tr["alt"][a:b, k] if key == "uav" else None
                coords = m.origin.lonlat(pts[a:b, k, 0], pts[a:b, k, 1], alt)
                line = {"type": "LineString", "coordinates": coords}
                out.append(_feature(line, kind=kind, uav=k, t_start_s=float(t[a]),
                                    t_end_s=float(t[b - 1])))  # fmt: skip
    if len(t):
        for k in range(tr["va"].shape[1]):
            va = tr["va"][-1, k]
            if not np.isfinite(va).all():
                continue
            for kind, radius in (("loiter_circle", m.uav.loiter_radius_m),
                                 ("coverage_disc", m.r_cov_m)):  # fmt: skip
                ring = {"type": "Polygon", "coordinates": _circle(m, va, radius)}
                out.append(_feature(ring, kind=kind, uav=k, t_s=float(t[-1]), radius_m=radius))
    return out


def geojson(m: Mission, result: RunResult) -> str:
    """The run as one GeoJSON FeatureCollection."""
    doc = {"type": "FeatureCollection", "name": f"{m.name} ({result.uavs} UAVs, seed "
           f"{result.seed})", "features": features(m, result)}  # fmt: skip
    return json.dumps(doc)


KML_NS = "http://www.opengis.net/kml/2.2"
_STYLES = {  # kind -> (line colour, fill colour), KML's aabbggrr
    "fire": ("ff0000ff", "660000ff"), "uav_track": ("ffff7f00", "00000000"),
    "va_track": ("ff00aa00", "00000000"), "loiter_circle": ("ffffaa55", "00000000"),
    "coverage_disc": ("8800ffff", "2200ffff"),
}  # fmt: skip


def _coords(points: list[list[float]]) -> str:
    return " ".join(",".join(f"{v:.8f}" if i < 2 else f"{v:.2f}" for i, v in enumerate(p))
                    for p in points)  # fmt: skip


def _kml_ring(parent: ET.Element, tag: str, ring: list[list[float]]) -> None:
    boundary = ET.SubElement(parent, tag)
    linear = ET.SubElement(boundary, "LinearRing")
    ET.SubElement(linear, "coordinates").text = _coords(ring)


def _kml_geometry(parent: ET.Element, geometry: dict) -> None:
    kind = geometry["type"]
    if kind == "LineString":
        line = ET.SubElement(parent, "LineString")
        ET.SubElement(line, "altitudeMode").text = "relativeToGround"
        ET.SubElement(line, "coordinates").text = _coords(geometry["coordinates"])
        return
    polygons = geometry["coordinates"] if kind == "MultiPolygon" else [geometry["coordinates"]]
    multi = ET.SubElement(parent, "MultiGeometry") if len(polygons) > 1 else parent
    for rings in polygons:
        poly = ET.SubElement(multi, "Polygon")
        _kml_ring(poly, "outerBoundaryIs", rings[0])
        for hole in rings[1:]:
            _kml_ring(poly, "innerBoundaryIs", hole)


def kml(m: Mission, result: RunResult) -> str:
    """The run as one KML 2.2 document: a folder per kind, a placemark per feature."""
    root = ET.Element("kml", xmlns=KML_NS)
    doc = ET.SubElement(root, "Document")
    ET.SubElement(doc, "name").text = f"{m.name} ({result.uavs} UAVs, seed {result.seed})"
    for kind, (line, fill) in _STYLES.items():
        style = ET.SubElement(doc, "Style", id=kind)
        ET.SubElement(ET.SubElement(style, "LineStyle"), "color").text = line
        ET.SubElement(ET.SubElement(style, "PolyStyle"), "color").text = fill
    folders: dict[str, ET.Element] = {}
    for f in features(m, result):
        props = f["properties"]
        kind = props["kind"]
        if kind not in folders:
            folders[kind] = ET.SubElement(doc, "Folder")
            ET.SubElement(folders[kind], "name").text = kind
        mark = ET.SubElement(folders[kind], "Placemark")
        label = f"UAV {props['uav']}" if "uav" in props else f"t = {props['t_s']} s"
        ET.SubElement(mark, "name").text = f"{kind} {label}"
        ET.SubElement(mark, "styleUrl").text = f"#{kind}"
        data = ET.SubElement(mark, "ExtendedData")
        for key, value in props.items():
            ET.SubElement(ET.SubElement(data, "Data", name=key), "value").text = str(value)
        _kml_geometry(mark, f["geometry"])
    return ET.tostring(root, encoding="unicode", xml_declaration=True)
