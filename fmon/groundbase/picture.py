"""The live operations picture as data (``fmon dashboard``'s JSON), from what the team knows.

Everything is in WGS84 (latitude, longitude in degrees) for a map. The fire and its
augmentation map are the team's (the first fire and every UAV's latest snapshot, united:
``Watch.known_fire``), so the picture works on a real flight; the true fire's figures come
only from a world sim, and ``needs_world`` names what is missing without one.
"""

from __future__ import annotations

import collections
import threading
import time

import numpy as np

from fmon.core import metrics, sensing
from fmon.core.fire_map import FireMaps
from fmon.core.geo import yaw_to_heading_deg
from fmon.groundbase.base import SILENT_AFTER_S, Watch
from fmon.groundbase.cot import fire_outlines
from fmon.mission import Mission

TRAIL_POINTS = 120  #: positions kept per UAV, one per ``History.sample`` (a second)
SERIES_POINTS = 3600  #: samples of the team's figures kept
#: what a picture cannot show without a world sim's truth
NEEDS_WORLD = ("true fire", "true VA coverage")


class History:
    """Each UAV's trail and the team's figures over time, sampled about once a second.

    The edge-information age is measured on the fire the team knows, its cells seen by the
    camera footprint (``core.sensing``) of each UAV's reported pose at each sample: no
    camera frames need reach the ground."""

    def __init__(self) -> None:
        self.trails: dict[int, collections.deque] = {}
        self._seen: metrics.SeenWindow | None = None  #: when each cell was last seen
        self._edge: tuple[int, np.ndarray] | None = None  #: (maps version, edge cell ids)
        self.series: collections.deque = collections.deque(maxlen=SERIES_POINTS)
        self.lock = threading.Lock()
        #: (snapshots seen, fire outlines, augmentation outlines): redrawn on a new map
        self.outlines: tuple[int, list, list] | None = None

    def sample(self, m: Mission, watch: Watch, t: float) -> None:
        known = watch.known(m)
        truth = watch.va_coverage(m)
        states = watch.recent_states()
        edge = self._edge_age(m, watch, t, states)
        with self.lock:
            for s in states:
                trail = self.trails.setdefault(s.uav, collections.deque(maxlen=TRAIL_POINTS))
                trail.append(m.origin.to_geo(s.east_m, s.north_m))
            self.series.append({
                "t": round(t, 1),
                "known_fire_cells": None if known is None else known[0],
                "known_va_coverage": None if known is None else known[1],
                "true_va_coverage": truth,
                "edge_age_mean_s": None if edge is None else edge[0],
                "edge_age_max_s": None if edge is None else edge[1],
            })  # fmt: skip

    def _edge_age(
        self, m: Mission, watch: Watch, t: float, states: list
    ) -> tuple[float, float] | None:
        """Mean and largest age (s) of the known fire's edge, after marking what the UAVs'
        cameras see now; None without the first fire. Never seen counts from the start."""
        if watch.first is None:
            return None
        if self._seen is None:
            self._seen = metrics.SeenWindow(m.grid, window_s=0.0)
        for s in states:
            width = sensing.footprint_width_m(s.alt_m, m.uav.camera_hfov_rad)
            self._seen.saw(t, sensing.footprint_cells(m.grid, s.east_m, s.north_m, s.yaw_rad,
                                                      width))  # fmt: skip
        version = watch.maps_seen
        if self._edge is None or self._edge[0] != version:
            self._edge = (version, np.flatnonzero(metrics.edge_cells(watch.known_fire())))
        ids = self._edge[1]
        if ids.size == 0:
            return None
        # as metrics.EdgeAge: never seen counts from the start (the first map is the base's)
        age = t - np.maximum(self._seen.last_seen(ids), 0.0)
        return round(float(age.mean()), 1), round(float(age.max()), 1)


def _outlines(m: Mission, mask: np.ndarray) -> list[list[list[float]]]:
    return [
        [list(m.origin.to_geo(float(e), float(n))) for e, n in outline]
        for outline in fire_outlines(mask, m.area.cell_m)
    ]


def picture(
    m: Mission, mission_id: str, watch: Watch, history: History, t: float
) -> dict[str, object]:
    """The picture at mission time ``t``: the area, the known fire and its augmentation
    map, every UAV heard (with its VA, trail and the age of its last report), the team's
    figures now and over time."""
    now = time.monotonic()
    with watch.lock:
        heard = {uav: now - seen for uav, (seen, _) in watch.states.items()}
    sw = m.origin.to_geo(0.0, 0.0)
    ne = m.origin.to_geo(m.grid.width_m, m.grid.height_m)
    version = watch.maps_seen
    if watch.first is not None and (history.outlines is None or history.outlines[0] != version):
        fire = watch.known_fire()
        aug = FireMaps(m.grid, m.map_radii, fire).augmentation
        history.outlines = (version, _outlines(m, fire), _outlines(m, aug))
    fire_lines, aug_lines = ([], []) if history.outlines is None else history.outlines[1:]
    uavs = []
    with history.lock:
        trails = {k: list(v) for k, v in history.trails.items()}
        series = list(history.series)
    for s in watch.recent_states():
        lat, lon = m.origin.to_geo(s.east_m, s.north_m)
        uavs.append({
            "uav": s.uav, "mode": s.activity, "lat": lat, "lon": lon, "alt_m": round(s.alt_m, 1),
            "heading_deg": round(yaw_to_heading_deg(s.yaw_rad), 1),
            "speed_m_s": round(s.speed_m_s, 1), "thrust": round(s.thrust, 2),
            "airspeed_m_s": None if s.airspeed_m_s is None else round(s.airspeed_m_s, 1),
            "battery_pct": None if s.battery_pct is None else round(s.battery_pct),
            "age_s": round(heard.get(s.uav, 0.0) * watch.time_scale, 1),
            "va": list(m.origin.to_geo(s.va_east_m, s.va_north_m)),
            "trail": [list(p) for p in trails.get(s.uav, [])],
        })  # fmt: skip
    known = watch.known(m)
    out: dict[str, object] = {
        "mission": {
            "id": mission_id,
            "name": m.name,
            "t": round(t, 1),
            "duration_s": m.mission.duration_s,
            "sw": list(sw),
            "ne": list(ne),
            "r_cov_m": m.r_cov_m,
            "silent_after_s": SILENT_AFTER_S,
        },
        "uavs": uavs,
        "fire": fire_lines,
        "augmentation": aug_lines,
        "known_fire_cells": None if known is None else known[0],
        "known_va_coverage": None if known is None else known[1],
        "true_fire_cells": watch.fire_cells(m),
        "true_va_coverage": watch.va_coverage(m),
        "series": series,
        "needs_world": [] if watch.truth is not None else list(NEEDS_WORLD),
        "messages": watch.messages,
        "rejected": watch.rejected,
    }
    return out
