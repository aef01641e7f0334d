"""The fire's perimeter as polygons: a fire map's cells -> rings in local metres.

``perimeter`` traces the outer boundary of every connected part of the fire (8-adjacent
cells are one part) and the boundary of every unburning island inside it
(``cv2.findContours`` with the two-level hierarchy), along the cells' outer edges: a
single cell is a square of one cell's side. Rings are closed (first point repeated),
exteriors anticlockwise and holes clockwise, as GeoJSON (RFC 7946) wants them. Pure:
numpy and OpenCV.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

Ring = list[tuple[float, float]]  #: closed, east/north metres
Polygon = list[Ring]  #: exterior, then holes


def _area(ring: Ring) -> float:
    """Signed area (anticlockwise positive), shoelace."""
    x = np.array([p[0] for p in ring])
    y = np.array([p[1] for p in ring])
    return 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1]))


def _oriented(ring: Ring, anticlockwise: bool) -> Ring:
    return ring if (_area(ring) > 0) == anticlockwise else ring[::-1]


def _ring(contour: npt.NDArray[np.int32], cell_m: float) -> Ring:
    """A contour on the corner lattice (``perimeter``) -> a closed ring in metres."""
    ring = [(float(x) * cell_m / 2.0, float(y) * cell_m / 2.0) for x, y in contour.reshape(-1, 2)]
    return [*ring, ring[0]]


def perimeter(fire: npt.NDArray[np.bool_], cell_m: float) -> list[Polygon]:
    """The polygons of the fire (module docstring), largest first."""
    if not fire.any():
        return []
    # trace the cell corners: each cell becomes the 3x3 block of corners-and-edges it spans
    # in a (2r+1, 2c+1) lattice, so the contour's points are the cells' corners
    rows, cols = fire.shape
    lattice = np.zeros((2 * rows + 1, 2 * cols + 1), dtype=np.uint8)
    r, c = np.nonzero(fire)
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            lattice[2 * r + dr, 2 * c + dc] = 1
    contours, hierarchy = cv2.findContours(lattice, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hierarchy is None:
        return []
    links = hierarchy[0]
    out: list[Polygon] = []
    for k, contour in enumerate(contours):
        if links[k][3] != -1 or len(contour) < 3:
            continue  # a hole: taken with its exterior below
        exterior = _oriented(_ring(contour, cell_m), anticlockwise=True)
        holes = []
        child = links[k][2]
        while child != -1:
            if len(contours[child]) >= 3:
                holes.append(_oriented(_ring(contours[child], cell_m), anticlockwise=False))
            child = links[child][0]
        out.append([exterior, *holes])
    return sorted(out, key=lambda poly: -abs(_area(poly[0])))


def geojson_multipolygon(fire: npt.NDArray[np.bool_], cell_m: float, origin) -> dict | None:
    """The fire's perimeter as a GeoJSON MultiPolygon geometry in WGS84 ([lon, lat] to 1e-8
    degrees, about a millimetre) about ``origin`` (a ``geo.GeoOrigin``); None without fire."""
    polygons = []
    for poly in perimeter(fire, cell_m):
        polygons.append([origin.lonlat(*np.array(ring).T) for ring in poly])
    return {"type": "MultiPolygon", "coordinates": polygons} if polygons else None
