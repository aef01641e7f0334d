"""The ground base's Cursor-on-Target feed (``fmon groundbase start --cot``), received on a
loopback UDP port and parsed by the TAK protocol's own library (takproto)."""

from __future__ import annotations

import math
import socket
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import shapely
import takproto
from conftest import disc_fire, free_udp_base, run_fmon

from fmon import mission
from fmon.core.geo import yaw_to_heading_deg
from fmon.core.messages import UavState
from fmon.groundbase import cot

SMALL = mission.load("small")


def _state(uav: int, east: float, north: float, yaw: float) -> UavState:
    return UavState(
        uav=uav, seq=1, t=1.0, east_m=east, north_m=north, alt_m=120.0 + uav, yaw_rad=yaw,
        speed_m_s=15.0 + uav, vel_east_m_s=0.0, vel_north_m_s=0.0, va_east_m=east + 60.0,
        va_north_m=north, phase_rad=0.0,
    )  # fmt: skip


def _receive(sock: socket.socket, seconds: float) -> list[bytes]:
    got, deadline = [], time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            got.append(sock.recv(65535))
        except TimeoutError:
            continue
    return got


def test_every_uav_its_va_and_the_known_fire_reach_a_tak_client() -> None:
    states = [_state(0, 200.0, 300.0, 0.0), _state(1, 700.0, 650.0, math.pi / 2)]
    fire = disc_fire(SMALL, 8.0)  # 80 m
    fire[10:14, 10:14] = True  # a second, small part in the south-west corner
    port = free_udp_base(1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(0.1)
    feed = cot.CotFeed(f"udp://127.0.0.1:{port}", SMALL, "m1", lambda: (states, fire),
                       every_s=0.5)  # fmt: skip
    try:
        datagrams = _receive(sock, 1.2)  # two or three pictures
    finally:
        feed.close()
        sock.close()
    events = {}
    for data in datagrams:
        xml = data.decode()
        ET.fromstring(xml.split("?>", 1)[1])  # well-formed XML
        msg = takproto.parse_proto(takproto.xml2proto(xml))  # and a TAK message
        events[msg.cotEvent.uid] = (msg.cotEvent, xml)
    assert len(datagrams) >= 2 * len(events)  # refreshed, not sent once
    for s in states:
        ev, _ = events[f"fmon.m1.uav-{s.uav}"]
        assert ev.type == "a-f-A-M-F-Q"  # a friendly UAV, fixed wing
        lat, lon = SMALL.origin.to_geo(s.east_m, s.north_m)
        assert (ev.lat, ev.lon) == pytest.approx((lat, lon), abs=1e-7)
        assert ev.hae == pytest.approx(SMALL.origin.alt_amsl_m + s.alt_m)
        assert ev.detail.track.course == pytest.approx(yaw_to_heading_deg(s.yaw_rad), abs=0.1)
        assert ev.detail.track.speed == pytest.approx(s.speed_m_s)
        assert ev.detail.contact.callsign == f"UAV {s.uav}"
        assert ev.staleTime - ev.sendTime == pytest.approx(4 * 0.5 * 1e3, abs=1e3)
        va, _ = events[f"fmon.m1.va-{s.uav}"]
        assert (va.lat, va.lon) == pytest.approx(SMALL.origin.to_geo(s.va_east_m, s.va_north_m),
                                                 abs=1e-7)  # fmt: skip
    fires = sorted(uid for uid in events if ".fire-" in uid)
    assert len(fires) == 2  # one shape per part of the fire
    big = None
    for uid in fires:
        ev, xml = events[uid]
        assert ev.type == "u-d-f"
        root = ET.fromstring(xml.split("?>", 1)[1])
        pts = [tuple(map(float, link.get("point").split(","))) for link in root.iter("link")]
        assert pts[0] == pts[-1]  # closed
        local = np.array([SMALL.origin.to_local(lat, lon) for lat, lon in pts])
        ring = shapely.Polygon(local)
        if ring.area > 1e4:
            big = ring
    assert big is not None
    c = SMALL.grid.width_m / 2
    # the outline of the 80 m disc: its cell centres' edge, within a cell of the radius
    assert big.area == pytest.approx(math.pi * 75.0**2, rel=0.15)
    assert big.contains(shapely.Point(c, c))


def test_a_bad_cot_url_is_one_line_and_exit_2(tmp_path) -> None:
    r = run_fmon(["groundbase", "start", "--mission", "small", "--insecure", "--cot",
                  "tcp://somewhere", "--log", str(tmp_path / "x.mcap"), "--quiet"])  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "expected udp://HOST:PORT" in lines[0]
    assert not (tmp_path / "x.mcap").exists()  # refused before any work


def test_the_ground_base_feeds_tak_from_its_start(tmp_path) -> None:
    from fmon.groundbase.base import GroundBase
    from fmon.sim.full import free_tcp_port

    port = free_udp_base(1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(0.1)
    try:
        zenoh, url = f"tcp/127.0.0.1:{free_tcp_port()}", f"udp://127.0.0.1:{port}"
        with GroundBase(SMALL, "tak", 1, 2, zenoh, tmp_path / "tak.mcap", cot_url=url) as base:
            assert base.cot is not None
            datagrams = _receive(sock, 1.0)
    finally:
        sock.close()
    uids = {takproto.parse_proto(takproto.xml2proto(d.decode())).cotEvent.uid for d in datagrams}
    assert "fmon.tak.fire-0" in uids  # the first fire, before any UAV is heard
    assert base.cot._thread.is_alive() is False  # closed with the ground base
