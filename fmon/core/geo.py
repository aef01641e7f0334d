"""Frames: local east/north metres <-> WGS84, and the paper's yaw <-> PX4 heading.

The local frame has its origin at the mission area's south-west corner (the grid's frame,
docs/architecture.md) and its axes east and north of a tangent point, the area's centre
for a mission's frame (``Mission.origin``): local = ENU about the tangent point (on the
WGS84 ellipsoid, ``pymap3d``), shifted so that the corner is (0, 0). Positions are
projected onto the tangent plane (the up component dropped), and a local point goes back
to the WGS84 point at the origin's height whose ENU east/north it is: the round trip is
exact to a millimetre anywhere, and the frame is the ellipsoidal ENU of the area's centre,
not an approximation of it (the flat meridional/prime-vertical radii it replaces were up
to 1.7 m off at 5 km, 110 m at 40 km, against pymap3d's ENU of their origin).
PX4/MAVSDK NED is north-east-down from each vehicle's home; the conversion lives here only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pymap3d

WGS84_A = 6_378_137.0  #: semi-major axis, m
WGS84_E2 = 6.694_379_990_14e-3  #: first eccentricity squared


def _flat_offset(lat_deg: float, lon_deg: float, east_m: float, north_m: float):
    """A point ``east_m``/``north_m`` from (lat, lon) on the radii of curvature there: a
    first guess for the tangent point (any point near the area's centre serves)."""
    phi = math.radians(lat_deg)
    s2 = math.sin(phi) ** 2
    m = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s2) * math.cos(phi)
    return lat_deg + math.degrees(north_m / m), lon_deg + math.degrees(east_m / n)


def _flat_offset_arrays(lat_deg, lon_deg, east_m, north_m):
    """``_flat_offset`` of numpy arrays."""
    phi = np.radians(lat_deg)
    s2 = np.sin(phi) ** 2
    m = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * s2) * np.cos(phi)
    return lat_deg + np.degrees(north_m / m), lon_deg + np.degrees(east_m / n)


@dataclass(frozen=True, slots=True)
class GeoOrigin:
    """The local frame: WGS84 position of its origin (the area's south-west corner) and the
    local metres of its tangent point (``centre_m``: the area's centre; (0, 0): the
    corner itself)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float = 0.0
    centre_m: tuple[float, float] = (0.0, 0.0)
    _tangent: tuple[float, float] = field(init=False, repr=False, compare=False)
    _corner: tuple[float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        tangent = _flat_offset(self.lat_deg, self.lon_deg, *self.centre_m)
        e, n, _ = pymap3d.geodetic2enu(self.lat_deg, self.lon_deg, self.alt_amsl_m,
                                       *tangent, self.alt_amsl_m)  # fmt: skip
        object.__setattr__(self, "_tangent", tangent)
        object.__setattr__(self, "_corner", (float(e), float(n)))  # the origin, in ENU

    def to_geo(self, east_m: float, north_m: float) -> tuple[float, float]:
        """(lat_deg, lon_deg) of a local point: the WGS84 point whose ``to_local`` it is,
        by Newton steps on ``to_local`` from the flat guess (each step corrects by the
        radii of curvature there; three reach a micrometre at 40 km)."""
        lat, lon = _flat_offset(*self._tangent, east_m + self._corner[0],
                                north_m + self._corner[1])  # fmt: skip
        for _ in range(3):
            e, n = self.to_local(lat, lon)
            if abs(e - east_m) < 1e-6 and abs(n - north_m) < 1e-6:
                break
            lat, lon = _flat_offset(lat, lon, east_m - e, north_m - n)
        return lat, lon

    def to_geo_points(
        self, east_m: npt.ArrayLike, north_m: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """``to_geo`` of arrays of points at once (NaN in, NaN out): tracks, exports."""
        east, north = np.asarray(east_m, dtype=np.float64), np.asarray(north_m, dtype=np.float64)
        lat0, lon0 = self._tangent
        lat, lon = _flat_offset_arrays(lat0, lon0, east + self._corner[0],
                                       north + self._corner[1])  # fmt: skip
        for _ in range(3):
            e, n, _ = pymap3d.geodetic2enu(lat, lon, self.alt_amsl_m, lat0, lon0,
                                           self.alt_amsl_m)  # fmt: skip
            lat, lon = _flat_offset_arrays(lat, lon, east - (e - self._corner[0]),
                                           north - (n - self._corner[1]))  # fmt: skip
        return lat, lon

    def lonlat(self, east_m, north_m, alt_m=None) -> list[list[float]]:
        """GeoJSON positions of local points: [lon, lat] to 1e-8 degrees (about a
        millimetre), with ``alt_m`` [lon, lat, alt] to the centimetre."""
        lat, lon = self.to_geo_points(east_m, north_m)
        if alt_m is None:
            return [[round(float(a), 8), round(float(b), 8)] for a, b in zip(lon, lat, strict=True)]
        return [[round(float(a), 8), round(float(b), 8), round(float(h), 2)]
                for a, b, h in zip(lon, lat, alt_m, strict=True)]  # fmt: skip

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(east_m, north_m) of a WGS84 point (at the origin's height)."""
        lat0, lon0 = self._tangent
        e, n, _ = pymap3d.geodetic2enu(lat_deg, lon_deg, self.alt_amsl_m, lat0, lon0,
                                       self.alt_amsl_m)  # fmt: skip
        return float(e) - self._corner[0], float(n) - self._corner[1]


def yaw_to_heading_deg(yaw_rad: float) -> float:
    """Paper yaw (counter-clockwise from east) -> compass heading (clockwise from north)."""
    return (90.0 - math.degrees(yaw_rad)) % 360.0


def heading_deg_to_yaw(heading_deg: float) -> float:
    """Compass heading (clockwise from north) -> paper yaw in (-pi, pi]."""
    yaw = math.radians(90.0 - heading_deg)
    return math.atan2(math.sin(yaw), math.cos(yaw))
