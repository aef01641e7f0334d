"""Frames: local east/north metres <-> WGS84, and the paper's yaw <-> PX4 heading.

The local frame has its origin at the mission area's south-west corner
(docs/architecture.md): a local tangent plane on the WGS84 ellipsoid with the meridional and
prime-vertical radii of curvature at the origin's latitude. Its error grows with the
distance from the origin (metres at several kilometres), so large areas need a proper ENU.
PX4/MAVSDK NED is north-east-down from each vehicle's home; the conversion lives here only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

WGS84_A = 6_378_137.0  #: semi-major axis, m
WGS84_E2 = 6.694_379_990_14e-3  #: first eccentricity squared


@dataclass(frozen=True, slots=True)
class GeoOrigin:
    """WGS84 position of the local frame's origin."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float = 0.0

    @property
    def _radii(self) -> tuple[float, float]:
        """(meridional, prime-vertical * cos(lat)) radii: metres per radian of lat / lon."""
        phi = math.radians(self.lat_deg)
        s2 = math.sin(phi) ** 2
        m = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5
        n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s2)
        return m, n * math.cos(phi)

    def to_geo(self, east_m: float, north_m: float) -> tuple[float, float]:
        """(lat_deg, lon_deg) of a local point."""
        m, n = self._radii
        return (
            self.lat_deg + math.degrees(north_m / m),
            self.lon_deg + math.degrees(east_m / n),
        )

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(east_m, north_m) of a WGS84 point."""
        m, n = self._radii
        return (
            math.radians(lon_deg - self.lon_deg) * n,
            math.radians(lat_deg - self.lat_deg) * m,
        )


def yaw_to_heading_deg(yaw_rad: float) -> float:
    """Paper yaw (counter-clockwise from east) -> compass heading (clockwise from north)."""
    return (90.0 - math.degrees(yaw_rad)) % 360.0


def heading_deg_to_yaw(heading_deg: float) -> float:
    """Compass heading (clockwise from north) -> paper yaw in (-pi, pi]."""
    yaw = math.radians(90.0 - heading_deg)
    return math.atan2(math.sin(yaw), math.cos(yaw))
