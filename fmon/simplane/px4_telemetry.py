"""What an emulated PX4 streams (docs/px4-fixedwing-mavlink.md, "what to send").

``message(plane, msg_id)`` packs one message from the plane's current state, or returns None
for a message it does not produce; each builder computes only what its message carries (they
run ~80 times per plane per second). ``DEFAULT_RATES_HZ`` is the doc's table of rates.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as M

from fmon.core.geo import yaw_to_heading_deg

if TYPE_CHECKING:
    from fmon.simplane.autopilot_emulator import EmulatedPx4

SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
)  # fmt: skip
PREARM = M.MAV_SYS_STATUS_PREARM_CHECK
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
)  # fmt: skip

#: Telemetry streamed by default: message id -> rate (Hz, plane time), as the doc's table.
DEFAULT_RATES_HZ = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 20.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 20.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 20.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_VFR_HUD: 5.0,
}


def quaternion(roll: float, pitch: float, yaw: float) -> list[float]:
    """(w, x, y, z) of a ZYX (yaw, pitch, roll) rotation."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def _ms(p: EmulatedPx4) -> int:
    return int(p.t * 1000) & 0xFFFFFFFF


def _attitude(p: EmulatedPx4) -> tuple[float, float, float, float]:
    """Roll, pitch, NED yaw (rad) and yaw rate."""
    _, _, _, yaw, speed = p._pose()
    roll, pitch = float(p.states.roll_rad[p.index]), float(p.states.pitch_rad[p.index])
    ned_yaw = math.remainder(math.radians(yaw_to_heading_deg(yaw)), 2 * math.pi)
    return roll, pitch, ned_yaw, 9.81 * math.tan(roll) / speed if speed > 1.0 else 0.0


def _global_position(p: EmulatedPx4) -> bytes:
    east, north, alt, yaw, speed = p._pose()
    lat, lon = p.geo.to_geo(east, north)
    amsl = p.geo.alt_amsl_m
    return p.mav.global_position_int_encode(
        _ms(p), int(lat * 1e7), int(lon * 1e7), int((amsl + alt) * 1000), int(alt * 1000),
        int(speed * math.sin(yaw) * 100), int(speed * math.cos(yaw) * 100),
        int(-p.climb_m_s * 100), int(yaw_to_heading_deg(yaw) * 100) % 36000,
    ).pack(p.mav)  # fmt: skip


def _local_position(p: EmulatedPx4) -> bytes:
    east, north, alt, yaw, speed = p._pose()
    return p.mav.local_position_ned_encode(
        _ms(p), north - p.home_m[1], east - p.home_m[0], -alt,
        speed * math.sin(yaw), speed * math.cos(yaw), -p.climb_m_s,
    ).pack(p.mav)  # fmt: skip


def _attitude_euler(p: EmulatedPx4) -> bytes:
    roll, pitch, yaw, rate = _attitude(p)
    return p.mav.attitude_encode(_ms(p), roll, pitch, yaw, 0.0, 0.0, rate).pack(p.mav)


def _attitude_quaternion(p: EmulatedPx4) -> bytes:
    roll, pitch, yaw, rate = _attitude(p)
    w, x, y, z = quaternion(roll, pitch, yaw)
    return p.mav.attitude_quaternion_encode(_ms(p), w, x, y, z, 0.0, 0.0, rate).pack(p.mav)


def _extended_sys_state(p: EmulatedPx4) -> bytes:
    return p.mav.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, p.landed_state).pack(p.mav)


def _sys_status(p: EmulatedPx4) -> bytes:
    health = SENSORS & ~(0 if p.gps_ok else M.MAV_SYS_STATUS_SENSOR_GPS)
    if p.not_armable_because() is None:
        health |= PREARM
    b = p.battery
    return p.mav.sys_status_encode(
        SENSORS | PREARM, SENSORS | PREARM, health, 200, 4 * b.cell_mv,
        int(b.current_a * 100), int(b.remaining * 100), 0, 0, 0, 0, 0, 0,
    ).pack(p.mav)  # fmt: skip


def _battery_status(p: EmulatedPx4) -> bytes:
    b = p.battery
    return p.mav.battery_status_encode(
        0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 32767,
        [b.cell_mv] * 4 + [65535] * 6, int(b.current_a * 100), int(b.used_mah), -1,
        int(b.remaining * 100),
    ).pack(p.mav)  # fmt: skip


def _gps_raw(p: EmulatedPx4) -> bytes:
    east, north, alt, yaw, speed = p._pose()
    lat, lon = p.geo.to_geo(east, north)
    return p.mav.gps_raw_int_encode(
        int(p.t * 1e6), 3 if p.gps_ok else 1, int(lat * 1e7), int(lon * 1e7),
        int((p.geo.alt_amsl_m + alt) * 1000), 80, 120, int(speed * 100),
        int(yaw_to_heading_deg(yaw) * 100) % 36000, 12 if p.gps_ok else 0,
    ).pack(p.mav)  # fmt: skip


def _home_position(p: EmulatedPx4) -> bytes | None:
    if not p.gps_ok:
        return None
    lat, lon = p.geo.to_geo(*p.home_m)
    return p.mav.home_position_encode(
        int(lat * 1e7), int(lon * 1e7), int(p.geo.alt_amsl_m * 1000), 0.0, 0.0, 0.0,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
    ).pack(p.mav)  # fmt: skip


def _vfr_hud(p: EmulatedPx4) -> bytes:
    _, _, alt, yaw, speed = p._pose()
    return p.mav.vfr_hud_encode(
        speed, speed, int(yaw_to_heading_deg(yaw)) % 360, int(p.thrust * 100),
        p.geo.alt_amsl_m + alt, p.climb_m_s,
    ).pack(p.mav)  # fmt: skip


def _autopilot_version(p: EmulatedPx4) -> bytes:
    return p.mav.autopilot_version_encode(
        CAPABILITIES, 0x010F0000, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, p.sysid
    ).pack(p.mav)


_BUILDERS: dict[int, Callable[[EmulatedPx4], bytes | None]] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: lambda p: p._heartbeat(),
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _global_position,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _local_position,
    M.MAVLINK_MSG_ID_ATTITUDE: _attitude_euler,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _attitude_quaternion,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _extended_sys_state,
    M.MAVLINK_MSG_ID_SYS_STATUS: _sys_status,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: _battery_status,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: _gps_raw,
    M.MAVLINK_MSG_ID_HOME_POSITION: _home_position,
    M.MAVLINK_MSG_ID_VFR_HUD: _vfr_hud,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: _autopilot_version,
}


def produces(msg_id: int) -> bool:
    return msg_id in _BUILDERS


def message(p: EmulatedPx4, msg_id: int) -> bytes | None:
    """Message ``msg_id`` packed from the plane's state now (None: not produced now)."""
    build = _BUILDERS.get(msg_id)
    return None if build is None else build(p)
