"""The PX4 parameters an emulated plane serves (MAVLink parameter protocol).

PX4 sends INT32 parameters byte-wise in PARAM_VALUE's float field (MAVSDK expects that of a
PX4 autopilot); ``int_bits``/``bits_int`` convert. The table holds what MAVSDK's
``set_takeoff_altitude`` writes and the plane constants an agent may read.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as M

from fmon.core.aircraft import PlaneParams


def int_bits(value: int) -> float:
    """PX4's byte-wise encoding of an INT32 parameter in PARAM_VALUE's float field."""
    return struct.unpack("<f", struct.pack("<i", value))[0]


def bits_int(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", value))[0]


@dataclass(slots=True)
class Param:
    value: float | int
    kind: int  #: MAV_PARAM_TYPE_REAL32 or MAV_PARAM_TYPE_INT32
    low: float = -math.inf
    high: float = math.inf


def defaults(sysid: int, plane: PlaneParams, loiter_radius_m: float) -> dict[str, Param]:
    """PX4's defaults where fmon has none of its own, the plane's constants otherwise."""
    trim_speed = 0.5 * (plane.v_min_m_s + plane.v_max_m_s)
    real, i32 = M.MAV_PARAM_TYPE_REAL32, M.MAV_PARAM_TYPE_INT32
    return {
        "MIS_TAKEOFF_ALT": Param(40.0, real, 5.0, 2000.0),
        "NAV_LOITER_RAD": Param(float(loiter_radius_m), real, 25.0, 5000.0),
        "RTL_RETURN_ALT": Param(60.0, real, 0.0, 2000.0),
        "COM_OF_LOSS_T": Param(1.0, real, 0.1, 60.0),
        # offboard-loss action: 0 Position (PX4's default: straight on), 1 Altitude,
        # 2 Manual (both flown as Position here), 3 Return, 4 Land, 5 Hold
        "COM_OBL_RC_ACT": Param(0, i32, 0, 5),
        "COM_DISARM_LAND": Param(2.0, real, -1.0, 20.0),
        "FW_AIRSPD_STALL": Param(plane.v_stall_m_s, real),
        "FW_AIRSPD_MIN": Param(plane.airframe_min_m_s, real),
        "FW_AIRSPD_MAX": Param(plane.v_max_m_s, real),
        "FW_AIRSPD_TRIM": Param(trim_speed, real),
        "FW_THR_ASPD_MIN": Param(plane.thrust_at_v_min, real),
        "FW_THR_ASPD_MAX": Param(1.0, real),
        "FW_THR_TRIM": Param(float(plane.thrust_for_speed(trim_speed)), real),
        "FW_R_LIM": Param(math.degrees(plane.max_bank_rad), real),
        "FW_P_LIM_MAX": Param(math.degrees(plane.max_pitch_rad), real),
        "FW_T_CLMB_MAX": Param(plane.max_climb_m_s, real),
        "MAV_SYS_ID": Param(sysid, i32),
    }


def value_message(mav: M.MAVLink, params: dict[str, Param], name: str) -> bytes:
    """PARAM_VALUE for ``name`` (count and index as PX4 sends them)."""
    p, names = params[name], list(params)
    value = int_bits(int(p.value)) if p.kind == M.MAV_PARAM_TYPE_INT32 else float(p.value)
    return mav.param_value_encode(name.encode(), value, p.kind, len(names), names.index(name)).pack(
        mav
    )


def on_set(
    mav: M.MAVLink, params: dict[str, Param], msg, warn: Callable[[str, str], None]
) -> list[bytes]:
    """PARAM_SET: the new value when it is known, of its type and in range; PARAM_VALUE
    (the value now held) either way, as PX4 answers."""
    name = msg.param_id.rstrip("\x00")
    param = params.get(name)
    if param is None:
        warn("param", f"PARAM_SET of unknown {name!r} ignored")
        return []
    value = bits_int(msg.param_value) if param.kind == M.MAV_PARAM_TYPE_INT32 else msg.param_value
    if msg.param_type != param.kind or not (param.low <= value <= param.high):
        warn("param", f"PARAM_SET {name} = {value} rejected")
    else:
        param.value = value
    return [value_message(mav, params, name)]


def on_read(mav: M.MAVLink, params: dict[str, Param], msg) -> list[bytes]:
    """PARAM_REQUEST_READ by name, or by index when the index is not -1."""
    names = list(params)
    name = msg.param_id.rstrip("\x00")
    if msg.param_index >= 0:
        name = names[msg.param_index] if msg.param_index < len(names) else ""
    return [value_message(mav, params, name)] if name in params else []


def on_list(mav: M.MAVLink, params: dict[str, Param]) -> list[bytes]:
    """PARAM_REQUEST_LIST: every parameter."""
    return [value_message(mav, params, name) for name in params]
