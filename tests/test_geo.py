"""Frames: local metres <-> WGS84 and yaw <-> compass heading."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fmon.core.geo import GeoOrigin, heading_deg_to_yaw, yaw_to_heading_deg
from fmon.core.grid import Grid

ORIGIN = GeoOrigin(38.10, 21.70)


@given(st.floats(-6000, 6000), st.floats(-6000, 6000))
def test_local_geo_round_trip(east: float, north: float) -> None:
    lat, lon = ORIGIN.to_geo(east, north)
    e2, n2 = ORIGIN.to_local(lat, lon)
    assert e2 == pytest.approx(east, abs=1e-6)
    assert n2 == pytest.approx(north, abs=1e-6)


def test_one_km_north_and_east_at_38_degrees() -> None:
    lat, _ = ORIGIN.to_geo(0.0, 1000.0)
    _, lon = ORIGIN.to_geo(1000.0, 0.0)
    # WGS84 at 38.1 deg: 1 deg of latitude ~ 111.0 km, of longitude ~ 87.7 km
    assert (lat - 38.10) * 111_014 == pytest.approx(1000.0, rel=2e-3)
    assert (lon - 21.70) * 87_717 == pytest.approx(1000.0, rel=3e-3)


@pytest.mark.parametrize(
    ("yaw", "heading"), [(0.0, 90.0), (math.pi / 2, 0.0), (math.pi, 270.0), (-math.pi / 2, 180.0)]
)
def test_yaw_heading(yaw: float, heading: float) -> None:
    assert yaw_to_heading_deg(yaw) == pytest.approx(heading)
    back = heading_deg_to_yaw(heading)
    assert math.cos(back) == pytest.approx(math.cos(yaw))
    assert math.sin(back) == pytest.approx(math.sin(yaw))


def test_grid_cells_and_ids() -> None:
    g = Grid(5, 7, 10.0)
    r, c = g.cell_of(15.0, 42.0)
    assert (int(r), int(c)) == (4, 1)
    e, n = g.cell_centre_m(4, 1)
    assert (float(e), float(n)) == (15.0, 45.0)
    assert g.rowcol(g.ids(4, 1)) == (4, 1)
    assert not g.inside(5, 0)
    assert g.inside(4, 6)


def test_grid_disc_holds_the_cells_whose_centres_are_within_the_radius() -> None:
    g = Grid(40, 60, 10.0)
    disc = g.disc(100.0)
    assert disc.shape == (40, 60)
    assert abs(int(disc.sum()) - math.pi * 10**2) < 2 * math.pi * 10  # area, within the rim
    rows, cols = disc.nonzero()
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (10, 29, 20, 39)  # centred
    assert (disc == disc[::-1]).all()
    assert (disc == disc[:, ::-1]).all()
    corner = g.disc(15.0, centre_m=(0.0, 0.0))  # centre 7.1 m off, neighbours 15.8 m
    assert set(zip(*corner.nonzero(), strict=True)) == {(0, 0)}


@given(st.floats(-40_000, 40_000), st.floats(-40_000, 40_000))
def test_the_frame_is_the_ellipsoidal_enu_of_the_areas_centre(de: float, dn: float) -> None:
    """A 10 km area's frame against pymap3d's ENU about its centre, out to 40 km from it
    (the flat radii it replaced were 1.7 m off at 5 km, 110 m at 40 km): under 0.1 m, and
    the round trip exact to a millimetre."""
    import pymap3d

    frame = GeoOrigin(38.10, 21.70, centre_m=(5000.0, 5000.0))
    clat, clon = frame.to_geo(5000.0, 5000.0)
    lat, lon = frame.to_geo(5000.0 + de, 5000.0 + dn)
    e, n, _ = pymap3d.geodetic2enu(lat, lon, 0.0, clat, clon, 0.0)
    assert math.hypot(e - de, n - dn) < 0.1
    back = frame.to_local(lat, lon)
    assert math.hypot(back[0] - 5000.0 - de, back[1] - 5000.0 - dn) < 1e-3
    assert frame.to_local(38.10, 21.70) == pytest.approx((0.0, 0.0), abs=1e-6)  # the corner
