"""The team as TAK clients see it: Cursor-on-Target events (pytak) for ATAK, WinTAK, iTAK.

Every ``COT_EVERY_S`` the ground base sends, for each UAV heard within ``SILENT_AFTER_S``:

* the UAV as a friendly air track (``UAV_TYPE``, MIL-STD-2525 friendly, air, military,
  fixed wing, UAV): its position, altitude, course and speed (``track``), its mode;
* its VA as a map point (``VA_TYPE``);

and the fire the team knows -- the union of the first fire and every UAV's latest map
snapshot, not a world sim's truth, so it works on a real flight -- as one closed drawn
shape (``FIRE_TYPE``, its vertices as ``link`` points) per part of it, the outer edges of
``cv2.findContours`` on the map. Each event goes stale after ``STALE_EVERY`` periods, so a
UAV gone silent fades from the TAK picture by itself.

Altitudes (``hae``) are the mission origin's AMSL altitude plus the UAV's: fmon knows no
geoid, a few tens of metres at most from the ellipsoid a TAK client assumes.

To a UDP address (``udp://HOST:PORT``: a TAK client's unicast input, or the SA multicast
group 239.2.3.1:6969 ATAK listens on by default), one datagram per event.
"""

from __future__ import annotations

import logging
import socket
import threading
import xml.etree.ElementTree as ET
from collections.abc import Callable
from urllib.parse import urlparse

import cv2
import numpy as np
import numpy.typing as npt
import pytak

from fmon.core.geo import yaw_to_heading_deg
from fmon.core.messages import UavState
from fmon.mission import Mission

log = logging.getLogger("fmon.groundbase")

COT_EVERY_S = 3.0  #: wall seconds between pictures
STALE_EVERY = 4  #: an event is stale after this many periods without a newer one
UAV_TYPE = "a-f-A-M-F-Q"
VA_TYPE = "b-m-p-s-m"
FIRE_TYPE = "u-d-f"
PRECISION = 7  #: decimal places of latitude and longitude (1 cm)
MAX_VERTICES = 500  #: per fire polygon; a longer outline is simplified down to it


class CotUrlError(ValueError):
    """Not a CoT destination fmon can send to; one line for the user."""


def parse_url(url: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` -> (host, port), or ``CotUrlError``."""
    parts = urlparse(url)
    if parts.scheme != "udp" or not parts.hostname or parts.port is None:
        raise CotUrlError(f"--cot {url!r}: expected udp://HOST:PORT (e.g. udp://239.2.3.1:6969)")
    return parts.hostname, parts.port


def _event(
    uid: str, cot_type: str, lat: float, lon: float, stale_s: float, *children: ET.Element,
    hae: float | None = None, callsign: str | None = None, how: str = "m-g",
) -> ET.Element:  # fmt: skip
    point = pytak.cot_point(lat, lon, ce=10.0, hae=hae, le=10.0, precision=PRECISION)
    detail = pytak.cot_detail(*children, flow_tag_host_id="fmon")
    return pytak.cot_event(uid=uid, cot_type=cot_type, stale=max(1, round(stale_s)), how=how,
                           point=point, detail=detail, callsign=callsign)  # fmt: skip


def _remarks(text: str) -> ET.Element:
    remarks = ET.Element("remarks")
    remarks.text = text
    return remarks


def uav_events(m: Mission, mission_id: str, s: UavState, stale_s: float) -> list[ET.Element]:
    """The UAV's track and its VA's point."""
    lat, lon = m.origin.to_geo(s.east_m, s.north_m)
    track = ET.Element("track")
    track.set("course", f"{yaw_to_heading_deg(s.yaw_rad):.1f}")
    track.set("speed", f"{s.speed_m_s:.1f}")  # m/s, as CoT's track wants
    uav = _event(
        f"fmon.{mission_id}.uav-{s.uav}", UAV_TYPE, lat, lon, stale_s, track,
        _remarks(
            f"fmon mission {mission_id}: UAV {s.uav}, mode {s.activity}, thrust {s.thrust:.2f}"
        ),
        hae=m.origin.alt_amsl_m + s.alt_m, callsign=f"UAV {s.uav}",
    )  # fmt: skip
    va_lat, va_lon = m.origin.to_geo(s.va_east_m, s.va_north_m)
    va = _event(
        f"fmon.{mission_id}.va-{s.uav}", VA_TYPE, va_lat, va_lon, stale_s,
        _remarks(f"virtual agent of UAV {s.uav}: the centre of its loiter circle"),
        callsign=f"VA {s.uav}", how="h-e",
    )  # fmt: skip
    return [uav, va]


def fire_outlines(fire: npt.NDArray[np.bool_], cell_m: float) -> list[npt.NDArray[np.float64]]:
    """The outer edge of each part of the fire, local metres (K, 2) per part, closed."""
    contours, _ = cv2.findContours(fire.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_SIMPLE)  # fmt: skip
    outlines = []
    for c in contours:
        if len(c) > MAX_VERTICES:
            c = cv2.approxPolyDP(c, 0.5, True)
            eps = 1.0
            while len(c) > MAX_VERTICES:
                c, eps = cv2.approxPolyDP(c, eps, True), eps * 2
        cells = c.reshape(-1, 2).astype(np.float64)  # (col, row) of edge cells
        pts = (cells + 0.5) * cell_m  # cell centres: east, north
        outlines.append(np.vstack([pts, pts[:1]]))
    return outlines


def fire_events(
    m: Mission, mission_id: str, fire: npt.NDArray[np.bool_], stale_s: float
) -> list[ET.Element]:
    """The known fire's parts as closed drawn shapes, their vertices as ``link`` points."""
    events = []
    for k, outline in enumerate(fire_outlines(fire, m.area.cell_m)):
        links = []
        for e, n in outline:
            lat, lon = m.origin.to_geo(float(e), float(n))
            link = ET.Element("link")
            link.set("point", f"{lat:.{PRECISION}f},{lon:.{PRECISION}f}")
            links.append(link)
        stroke = ET.Element("strokeColor")
        stroke.set("value", str(-65536))  # opaque red, as ARGB in a signed int
        closed = ET.Element("closed")
        closed.set("value", "true")
        c_lat, c_lon = m.origin.to_geo(*map(float, outline[:-1].mean(axis=0)))
        events.append(_event(
            f"fmon.{mission_id}.fire-{k}", FIRE_TYPE, c_lat, c_lon, stale_s, *links, stroke,
            closed, _remarks(f"fire known to the team, part {k + 1}"),
            callsign=f"fire {k + 1}", how="h-e",
        ))  # fmt: skip
    return events


class CotFeed:
    """Sends the picture every ``every_s`` to ``url`` from a thread of its own, until
    ``close``. ``picture()`` gives the states heard lately and the known fire."""

    def __init__(
        self, url: str, m: Mission, mission_id: str,
        picture: Callable[[], tuple[list[UavState], npt.NDArray[np.bool_] | None]],
        every_s: float = COT_EVERY_S,
    ) -> None:  # fmt: skip
        self.dest = parse_url(url)
        self.m, self.mission_id, self.picture, self.every_s = m, mission_id, picture, every_s
        family = socket.AF_INET6 if ":" in self.dest[0] else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        if family == socket.AF_INET:  # a multicast group: this network only
            self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
        self.sent = 0  #: events sent
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cot", daemon=True)
        self._thread.start()

    def events(self) -> list[ET.Element]:
        stale = self.every_s * STALE_EVERY
        states, fire = self.picture()
        out = [e for s in states for e in uav_events(self.m, self.mission_id, s, stale)]
        if fire is not None:
            out += fire_events(self.m, self.mission_id, fire, stale)
        return out

    def send_once(self) -> int:
        events = self.events()
        for event in events:
            try:
                self.sock.sendto(pytak.serialize_cot(event), self.dest)
            except OSError as err:  # nobody listening, network down: the mission goes on
                log.warning("CoT to %s:%d: %s", *self.dest, err)
                break
            self.sent += 1
        return len(events)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.send_once()
            except (ValueError, cv2.error) as err:  # a bad picture must not end the base
                log.warning("CoT picture not sent: %s", err)
            self._stop.wait(self.every_s)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.sock.close()
