"""The mission log's channels for Foxglove's map (``log.MissionLog``'s ``derive``).

Each admitted state gives ``/uav/<k>/location``, a ``foxglove.LocationFix`` (WGS84, the
altitude above the area's origin added to its height); each world-sim truth whose fire
changed gives ``/fire/truth`` and each map snapshot ``/fire/known`` (the announced first
fire and every UAV's latest snapshot, united: what a real flight knows), a
``foxglove.GeoJSON`` of the fire's perimeter. Schemas: Foxglove's own, as JSON schemas.
"""

from __future__ import annotations

import json

import numpy as np
import numpy.typing as npt

from fmon.core import messages, perimeter
from fmon.mission import Mission
from fmon.ports.zenoh_mesh import kind_of

_TIME = {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0},
                                           "nsec": {"type": "integer", "minimum": 0}}}  # fmt: skip
LOCATION_FIX = {
    "title": "foxglove.LocationFix", "type": "object",
    "properties": {
        "timestamp": _TIME, "frame_id": {"type": "string"},
        "latitude": {"type": "number"}, "longitude": {"type": "number"},
        "altitude": {"type": "number"},
        "position_covariance": {"type": "array", "items": {"type": "number"},
                                "minItems": 9, "maxItems": 9},
        "position_covariance_type": {"type": "integer"},
    },
}  # fmt: skip
GEOJSON = {"title": "foxglove.GeoJSON", "type": "object",
           "properties": {"geojson": {"type": "string"}}}  # fmt: skip


def _stamp(t_unix: float) -> dict[str, int]:
    sec = int(t_unix)
    return {"sec": sec, "nsec": round((t_unix - sec) * 1e9) % 1_000_000_000}


def derive_for(m: Mission, first: npt.NDArray[np.bool_], start_unix_s: float, time_scale: float):
    """The ``derive`` hook for a mission: its origin, first fire and clock."""
    known: dict[int, bytes] = {}
    last_truth: list[bytes] = [b""]

    def fire_view(topic: str, fire: npt.NDArray[np.bool_], t_unix: float):
        geometry = perimeter.geojson_multipolygon(fire, m.grid.cell_m, m.origin)
        doc = {"type": "FeatureCollection", "features": [] if geometry is None else [
            {"type": "Feature", "geometry": geometry, "properties": {"cells": int(fire.sum())}}
        ]}  # fmt: skip
        return [(topic, "foxglove.GeoJSON", GEOJSON, {"geojson": json.dumps(doc)})]

    def derive(key: str, payload: bytes) -> list[tuple[str, str, dict, dict]]:
        kind = kind_of(key)
        try:
            if kind == "state":
                s = messages.decode(payload, messages.UavState)
                lat, lon = m.origin.to_geo(s.east_m, s.north_m)
                fix = {"timestamp": _stamp(start_unix_s + s.t / time_scale),
                       "frame_id": f"uav-{s.uav}", "latitude": lat, "longitude": lon,
                       "altitude": m.origin.alt_amsl_m + s.alt_m,
                       "position_covariance": [0.0] * 9, "position_covariance_type": 0}  # fmt: skip
                return [(f"/uav/{s.uav}/location", "foxglove.LocationFix", LOCATION_FIX, fix)]
            if kind == "truth":
                msg = messages.decode(payload, messages.Truth)
                if msg.bits == last_truth[0]:
                    return []
                last_truth[0] = msg.bits
                fire = messages.unpack_map(msg.bits, m.grid.shape)
                return fire_view("/fire/truth", fire, start_unix_s + msg.t / time_scale)
            if kind == "map":
                msg = messages.decode(payload, messages.MapSnapshot)
                known[msg.uav] = msg.bits
                fire = first.copy()
                for bits in known.values():
                    fire |= messages.unpack_map(bits, m.grid.shape)
                return fire_view("/fire/known", fire, start_unix_s + msg.t / time_scale)
        except messages.MessageError:
            return []
        return []

    return derive
