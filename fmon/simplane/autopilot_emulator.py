"""One emulated PX4 fixed-wing autopilot, as MAVSDK sees it over MAVLink 2.

Follows docs/px4-fixedwing-mavlink.md (measured on MAVSDK 4.1.0 and a real PX4 SITL):
HEARTBEAT as PX4 (type fixed wing, autopilot PX4, custom mode ``main << 16 | sub << 24``),
the telemetry MAVSDK reads at PX4-like rates, the commands MAVSDK sends (arm, takeoff,
land, DO_SET_MODE for Hold / RTL / offboard, message intervals and requests), the
parameter protocol (PX4's byte-wise int encoding), and offboard ``SET_ATTITUDE_TARGET``.

PX4 behaviour kept:
- arming is refused while not armable (no GPS fix yet, battery low) and disarming in the
  air unless forced (param2 21196, which MAVSDK 4.1's ``arm_force`` sends: the plane goes
  down, as a forced disarm would take it);
- ``takeoff`` climbs on its course to ``MIS_TAKEOFF_ALT`` and STAYS in TAKEOFF circling
  the launch point there (as real PX4 does; the doc measured it), Hold loiters where it
  was engaged, RTL flies home and loiters at ``max(alt, RTL_RETURN_ALT)``, land circles
  down and disarms on the ground after ``COM_DISARM_LAND`` s;
- OFFBOARD is refused (TEMPORARILY_REJECTED) unless a setpoint arrived in the last 0.5 s,
  and left once setpoints stop for ``COM_OF_LOSS_T`` (1 s) for the mode ``COM_OBL_RC_ACT``
  names, as PX4 does: 0 (PX4's default) Position, which on a fixed-wing with centred sticks
  flies straight on at its altitude; 3 Return; 4 Land; 5 Hold. In offboard roll, pitch and
  thrust drive ``kinematics.py`` and the setpoint's yaw is ignored;
- every other command is ACKed UNSUPPORTED; malformed messages and messages for another
  system are dropped with a (rate-limited) log line;
- beyond PX4's defaults (docs/security.md): only trusted system ids are obeyed (the agent's
  MAVSDK, a ground station, the plane's own companion computer; ``trusted_sysids``), and a
  forced disarm in the air only from a ground station (``gcs_sysids``);
- MAVLink 2 message signing, as PX4 has it (``signing_key``, 32 bytes): everything it sends
  is signed, and it takes only messages signed with the key, newer than the last from the
  same link and sender (pymavlink's timestamp check: a recorded packet cannot be replayed),
  except an unsigned RADIO_STATUS as PX4 allows; the rest is dropped and counted;
- the battery drains with time and thrust, and a critical battery in the air triggers RTL.

Time is the plane's own clock ``t`` (seconds since boot, what ``time_boot_ms`` carries). The
server (``server.py``) advances it, possibly faster than real time.
"""

from __future__ import annotations

import logging
import math

from pymavlink.dialects.v20 import common as mavlink

from fmon.core import navigator
from fmon.core.aircraft import PlaneParams, PlaneStates, Pose
from fmon.core.geo import GeoOrigin
from fmon.simplane import mavlink_signing, px4_params, px4_telemetry
from fmon.simplane.battery import Battery
from fmon.simplane.px4_modes import OFFBOARD_LOSS_MODES, Mode, roll_pitch
from fmon.simplane.throttled_log import ThrottledLog

log = logging.getLogger("fmon.simplane")

M = mavlink
FORCE_MAGIC = 21196  #: MAV_CMD_COMPONENT_ARM_DISARM param2 that forces it
MAVSDK_GCS_SYSID = 245  #: the system id MAVSDK takes as a ground station (autopilot check)
GCS_SYSID = 255  #: QGroundControl's system id
TRUSTED_SYSIDS = frozenset({MAVSDK_GCS_SYSID, GCS_SYSID})  #: obeyed by default (+ its own)
SETPOINT_FRESH_S = 0.5  #: OFFBOARD needs a setpoint this recent
CLIMBING_M_S = 0.5  #: a climb rate above this counts as a climb in the airspeed report
#: TAKEOFF climbs on its course until this far below ``MIS_TAKEOFF_ALT``, then circles the
#: launch point there: real PX4 climbs to its takeoff altitude and circles at it
#: (docs/px4-fixedwing-mavlink.md). Planes launched side by side then climb parallel, and
#: an agent switching to offboard late (a loaded machine) still finds its plane on course
TAKEOFF_CIRCLE_BELOW_M = 5.0


def _finite(value: float) -> float:
    """A command parameter, NaN (MAVLink's "unset") read as 0."""
    return value if math.isfinite(value) else 0.0


class EmulatedPx4:
    """The PX4 side of one plane; ``states[index]`` is its kinematic state."""

    def __init__(
        self, sysid: int, index: int, states: PlaneStates, home_m: tuple[float, float],
        geo: GeoOrigin, plane: PlaneParams, loiter_radius_m: float, *,
        gps_fix_after_s: float = 2.0, battery_mah: float = 16000.0,
        trusted_sysids: frozenset[int] = TRUSTED_SYSIDS,
        gcs_sysids: frozenset[int] = frozenset({GCS_SYSID}),
        signing_key: bytes | None = None,
    ) -> None:  # fmt: skip
        self.sysid, self.index, self.states = sysid, index, states
        #: system ids whose messages it obeys: the given ones and its own (a companion
        #: computer on board speaks as the vehicle)
        self.trusted = trusted_sysids | {sysid}
        self.gcs = gcs_sysids  #: system ids that may force a disarm in the air
        self.home_m, self.geo, self.plane = home_m, geo, plane
        self.gps_fix_after_s = gps_fix_after_s
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.mav.robust_parsing = True
        if signing_key is not None:
            mavlink_signing.enable(self.mav, signing_key)
        self.unsigned = 0  #: messages dropped for a missing or bad signature
        self.log = ThrottledLog(f"plane {sysid}:")
        self.t = 0.0
        self.armed = False
        self.in_air = False
        self.mode = Mode.HOLD
        self.landed_state = M.MAV_LANDED_STATE_ON_GROUND
        self.circle = navigator.Circle(*home_m, loiter_radius_m, 0.0)
        self.course = (0.0, 0.0)  #: (yaw, altitude) Position mode holds
        self.setpoint: tuple[float, float, float] | None = None
        self.setpoint_t = -math.inf
        self.thrust = 0.0
        self.climb_m_s = 0.0
        self.landed_t = 0.0
        self.battery = Battery(capacity_mah=battery_mah)
        #: the lowest airspeed flown in each phase: the mode, "_climb" while climbing
        self.min_airspeed: dict[str, float] = {}
        self.params = px4_params.defaults(sysid, plane, loiter_radius_m)
        self.trim_thrust = float(self.params["FW_THR_TRIM"].value)
        self.intervals = {k: 1.0 / hz for k, hz in px4_telemetry.DEFAULT_RATES_HZ.items()}
        # stagger the streams of different planes so they do not all send at once
        self.next_due = {k: (sysid * 0.013) % v for k, v in self.intervals.items()}

    # -- state ------------------------------------------------------------------------
    @property
    def gps_ok(self) -> bool:
        return self.t >= self.gps_fix_after_s

    def not_armable_because(self) -> str | None:
        if not self.gps_ok:
            return "GPS has no fix"
        if self.battery.remaining < 0.15:
            return f"battery low ({self.battery.remaining:.0%})"
        return None

    def _param(self, name: str) -> float:
        return float(self.params[name].value)

    def _pose(self) -> tuple[float, float, float, float, float]:
        s, i = self.states, self.index
        return (float(s.east_m[i]), float(s.north_m[i]), float(s.alt_m[i]),
                float(s.yaw_rad[i]), float(s.speed_m_s[i]) if self.in_air else 0.0)  # fmt: skip

    def _set_mode(self, mode: Mode, why: str) -> list[bytes]:
        east, north, alt, _, _ = self._pose()
        radius = self._param("NAV_LOITER_RAD")
        if mode is Mode.HOLD:
            self.circle = navigator.Circle(east, north, radius, max(alt, 10.0))
        elif mode is Mode.POSITION:
            self.course = (self._pose()[3], max(alt, 10.0))
        elif mode is Mode.RTL:
            self.circle = navigator.Circle(*self.home_m, radius,
                                           max(alt, self._param("RTL_RETURN_ALT")))  # fmt: skip
        elif mode is Mode.LAND:
            self.circle = navigator.Circle(east, north, radius, 0.0)
            self.landed_state = M.MAV_LANDED_STATE_LANDING
        elif mode is Mode.TAKEOFF:
            self.circle = navigator.Circle(east, north, radius, self._param("MIS_TAKEOFF_ALT"))
        if mode is not self.mode:
            log.info("plane %d: %s -> %s (%s)", self.sysid, self.mode.name, mode.name, why)
        self.mode = mode
        return [self._heartbeat()]  # show the new mode at once

    # -- flying -----------------------------------------------------------------------
    def command(self) -> tuple[float, float, float]:
        """(roll, pitch, thrust) for the next physics step, from the mode."""
        if not self.in_air:
            return 0.0, 0.0, 0.0
        pose = Pose(*self._pose())
        if self.mode is Mode.OFFBOARD and self.setpoint is not None:
            return self.setpoint
        if self.mode is Mode.POSITION:
            return navigator.course_command(pose, *self.course, self.trim_thrust, self.plane)
        if self.mode is Mode.TAKEOFF and pose.alt_m < self.circle.alt_m - TAKEOFF_CIRCLE_BELOW_M:
            return navigator.climb_out_command(pose.alt_m, self.circle.alt_m, self.plane)
        return navigator.loiter_command(pose, self.circle, self.trim_thrust, self.plane)

    def after_step(self, t: float, dt: float, alt_before: float, thrust: float) -> list[bytes]:
        """Bookkeeping after the fleet moved: ground contact, battery, failsafes."""
        self.t = t
        out: list[bytes] = []
        s, i = self.states, self.index
        if not self.in_air:
            s.east_m[i], s.north_m[i] = self.circle.east_m, self.circle.north_m
            s.alt_m[i], s.speed_m_s[i], s.roll_rad[i], s.pitch_rad[i] = 0.0, 0.0, 0.0, 0.0
            delay = self._param("COM_DISARM_LAND")
            if self.armed and self.landed_t and delay >= 0 and t - self.landed_t > delay:
                self.armed = False
                log.info("plane %d: landed, disarmed", self.sysid)
                out.append(self._heartbeat())
        else:
            self.climb_m_s = (float(s.alt_m[i]) - alt_before) / dt
            phase = self.mode.name.lower() + ("_climb" if self.climb_m_s > CLIMBING_M_S else "")
            v = float(s.speed_m_s[i])
            if v < self.min_airspeed.get(phase, math.inf):
                self.min_airspeed[phase] = v
            climbing = self.landed_state == M.MAV_LANDED_STATE_TAKEOFF
            if climbing and s.alt_m[i] >= 0.95 * self.circle.alt_m:
                self.landed_state = M.MAV_LANDED_STATE_IN_AIR
            if self.mode is Mode.LAND and s.alt_m[i] <= 0.3:
                self._touch_down(t)
            timeout = self._param("COM_OF_LOSS_T")
            if self.mode is Mode.OFFBOARD and t - self.setpoint_t > timeout:
                action = OFFBOARD_LOSS_MODES[int(self.params["COM_OBL_RC_ACT"].value)]
                out += self._set_mode(action, f"no offboard setpoint for {timeout:g} s")
            if self.battery.remaining < 0.10 and self.mode not in (Mode.RTL, Mode.LAND):
                out += self._set_mode(Mode.RTL, "battery critical")
                out.append(self._status_text(M.MAV_SEVERITY_CRITICAL, "Battery critical: RTL"))
        self.thrust = thrust if self.armed else 0.0
        self.battery.drain(dt, self.thrust, self.armed)
        return out

    def _touch_down(self, t: float) -> None:
        self.in_air = False
        self.landed_state = M.MAV_LANDED_STATE_ON_GROUND
        self.landed_t = t
        e, n, _, _, _ = self._pose()
        self.circle = navigator.Circle(e, n, self.circle.radius_m, 0.0)

    # -- incoming ---------------------------------------------------------------------
    def receive(self, data: bytes) -> list[bytes]:
        """Parse a datagram; answer what needs answering."""
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception as err:  # pymavlink raises bare MAVError and struct errors
            self.log.warning("malformed", f"malformed MAVLink dropped: {err}")
            return []
        out: list[bytes] = []
        for msg in msgs:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                if "signature" in str(msg.reason):
                    self.unsigned += 1
                    self.log.warning("unsigned", "unsigned or badly signed MAVLink dropped "
                                     f"({self.unsigned} so far)")  # fmt: skip
                else:
                    self.log.warning("malformed", f"malformed MAVLink dropped: {msg.reason}")
                continue
            target = getattr(msg, "target_system", 0)
            if target not in (0, self.sysid):
                self.log.warning("foreign", f"{kind} for system {target} ignored")
                continue
            handler = _HANDLERS.get(kind)
            if handler is None:
                continue
            if msg.get_srcSystem() not in self.trusted:
                self.log.warning("untrusted", f"{kind} from untrusted system "
                                 f"{msg.get_srcSystem()} ignored")  # fmt: skip
                continue
            try:
                out += handler(self, msg)
            except (ValueError, TypeError, OverflowError, IndexError, KeyError) as err:
                # A well-formed message with values no PX4 accepts: drop it, keep flying.
                self.log.warning("rejected", f"{kind} rejected: {err}")
        return out

    def _ack(self, msg, result: int) -> bytes:
        return self.mav.command_ack_encode(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        ).pack(self.mav)

    def _status_text(self, severity: int, text: str) -> bytes:
        return self.mav.statustext_encode(severity, text.encode()[:50]).pack(self.mav)

    def _deny(self, msg, result: int, why: str) -> list[bytes]:
        log.info("plane %d: command %d refused: %s", self.sysid, msg.command, why)
        return [self._status_text(M.MAV_SEVERITY_WARNING, why), self._ack(msg, result)]

    def _on_command(self, msg) -> list[bytes]:
        p = [_finite(msg.param1), _finite(msg.param2), _finite(msg.param3), _finite(msg.param4)]
        cmd = msg.command
        if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(msg, p[0] > 0.5, int(p[1]) == FORCE_MAGIC)
        if cmd == M.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(msg)
        if cmd == M.MAV_CMD_NAV_LAND:
            return self._mode_command(msg, Mode.LAND)
        if cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._mode_command(msg, Mode.RTL)
        if cmd == M.MAV_CMD_DO_SET_MODE:
            mode = Mode.from_px4(int(p[1]), int(p[2])) if int(p[0]) & 1 else None
            if mode is None:
                return self._deny(
                    msg, M.MAV_RESULT_UNSUPPORTED, f"mode {p[1]:g}/{p[2]:g} unsupported"
                )
            return self._mode_command(msg, mode)
        if cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(msg, int(p[0]), p[1])
        if cmd in (M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            wanted = (
                M.MAVLINK_MSG_ID_AUTOPILOT_VERSION
                if cmd != M.MAV_CMD_REQUEST_MESSAGE
                else int(p[0])
            )
            reply = px4_telemetry.message(self, wanted)
            if reply is None:
                return [self._ack(msg, M.MAV_RESULT_UNSUPPORTED)]
            return [self._ack(msg, M.MAV_RESULT_ACCEPTED), reply]
        return [self._ack(msg, M.MAV_RESULT_UNSUPPORTED)]

    def _arm_disarm(self, msg, arm: bool, force: bool) -> list[bytes]:
        if arm:
            why = None if self.armed else self.not_armable_because()
            if why is not None:
                return self._deny(msg, M.MAV_RESULT_DENIED, f"Arming denied: {why}")
            self.armed = True
            self.landed_t = 0.0
            log.info("plane %d: armed", self.sysid)
            return [self._ack(msg, M.MAV_RESULT_ACCEPTED), self._heartbeat()]
        if self.in_air and not (force and msg.get_srcSystem() in self.gcs):
            return self._deny(msg, M.MAV_RESULT_DENIED, "Disarming denied: in air")
        if self.in_air:
            log.warning("plane %d: forced disarm in the air: the plane goes down", self.sysid)
            self._touch_down(self.t)
        self.armed = False
        return [self._ack(msg, M.MAV_RESULT_ACCEPTED), self._heartbeat()]

    def _takeoff(self, msg) -> list[bytes]:
        if not self.armed:
            return self._deny(msg, M.MAV_RESULT_DENIED, "Takeoff denied: disarmed")
        if math.isfinite(msg.param7) and msg.param7 > 0:
            self.params["MIS_TAKEOFF_ALT"].value = float(msg.param7)
        if not self.in_air:
            self.in_air = True
            self.landed_state = M.MAV_LANDED_STATE_TAKEOFF
            self.states.speed_m_s[self.index] = self.plane.v_min_m_s  # launched
        return [self._ack(msg, M.MAV_RESULT_ACCEPTED), *self._set_mode(Mode.TAKEOFF, "takeoff")]

    def _mode_command(self, msg, mode: Mode) -> list[bytes]:
        if mode is Mode.OFFBOARD and self.t - self.setpoint_t > SETPOINT_FRESH_S:
            return self._deny(msg, M.MAV_RESULT_TEMPORARILY_REJECTED,
                              "Offboard denied: no setpoint stream")  # fmt: skip
        if mode in (Mode.RTL, Mode.LAND) and not self.in_air:
            return self._deny(msg, M.MAV_RESULT_DENIED, f"{mode.name} denied: landed")
        if mode is Mode.TAKEOFF:
            return self._takeoff(msg)
        return [self._ack(msg, M.MAV_RESULT_ACCEPTED), *self._set_mode(mode, "commanded")]

    def _set_interval(self, msg, msg_id: int, interval_us: float) -> list[bytes]:
        if msg_id not in self.intervals and not px4_telemetry.produces(msg_id):
            return [self._ack(msg, M.MAV_RESULT_UNSUPPORTED)]
        if interval_us < 0:
            self.intervals.pop(msg_id, None)
        elif interval_us == 0:
            self.intervals[msg_id] = 1.0 / px4_telemetry.DEFAULT_RATES_HZ.get(msg_id, 1.0)
        else:
            self.intervals[msg_id] = max(interval_us * 1e-6, 0.001)
        self.next_due[msg_id] = self.t
        return [self._ack(msg, M.MAV_RESULT_ACCEPTED)]

    def _on_attitude_target(self, msg) -> list[bytes]:
        attitude = None if msg.type_mask & 128 else roll_pitch(list(msg.q))
        thrust = msg.thrust
        if attitude is None or not math.isfinite(thrust):
            self.log.warning("setpoint", "SET_ATTITUDE_TARGET without a usable attitude ignored")
            return []
        self.setpoint = (attitude[0], attitude[1], max(0.0, min(1.0, thrust)))
        self.setpoint_t = self.t
        return []

    def _on_ping(self, msg) -> list[bytes]:
        if msg.target_system != 0:
            return []  # a reply to our own ping
        return [self.mav.ping_encode(msg.time_usec, msg.seq, msg.get_srcSystem(),
                                     msg.get_srcComponent()).pack(self.mav)]  # fmt: skip

    # -- telemetry --------------------------------------------------------------------
    def telemetry(self) -> list[bytes]:
        """The streamed messages due at the plane's time ``self.t``."""
        out = []
        for msg_id, interval in self.intervals.items():
            if self.t >= self.next_due[msg_id]:
                self.next_due[msg_id] = max(self.next_due[msg_id] + interval, self.t)
                packed = px4_telemetry.message(self, msg_id)
                if packed is not None:
                    out.append(packed)
        return out

    def _heartbeat(self) -> bytes:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            M.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
        )
        status = M.MAV_STATE_ACTIVE if self.armed else M.MAV_STATE_STANDBY
        return self.mav.heartbeat_encode(
            M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_PX4, base, self.mode.custom_mode, status
        ).pack(self.mav)


def _on_command_int(plane: EmulatedPx4, msg) -> list[bytes]:
    msg.param5, msg.param6, msg.param7 = msg.x, msg.y, msg.z  # same layout as COMMAND_LONG
    return plane._on_command(msg)


_HANDLERS = {
    "COMMAND_LONG": EmulatedPx4._on_command,
    "COMMAND_INT": _on_command_int,
    "SET_ATTITUDE_TARGET": EmulatedPx4._on_attitude_target,
    "PARAM_SET": lambda p, msg: px4_params.on_set(p.mav, p.params, msg, p.log.warning),
    "PARAM_REQUEST_READ": lambda p, msg: px4_params.on_read(p.mav, p.params, msg),
    "PARAM_REQUEST_LIST": lambda p, msg: px4_params.on_list(p.mav, p.params),
    "PING": EmulatedPx4._on_ping,
}
