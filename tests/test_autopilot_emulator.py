"""The emulated PX4 (fmon/simplane/autopilot_emulator.py) driven in-process, no sockets.

Messages are packed with pymavlink as a ground station would and fed to the plane; the
plane's answers are parsed back. The live MAVSDK tests are in test_simplane_mavsdk.py.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from fmon import mission
from fmon.core.aircraft import PlaneStates
from fmon.simplane import server
from fmon.simplane.autopilot_emulator import EmulatedPx4, Mode, roll_pitch

SMALL = mission.load("small")
GCS = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
PARSER = mavlink.MAVLink(None)


def make_plane(**kw) -> EmulatedPx4:
    states = PlaneStates(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
    return EmulatedPx4(1, 0, states, (0.0, 0.0), SMALL.origin,
                       SMALL.plane_params, 60.0, **kw)  # fmt: skip


def send(plane: EmulatedPx4, msg) -> list:
    out = []
    for data in plane.receive(msg.pack(GCS)):
        out += PARSER.parse_buffer(data) or []
    return out


def ack(replies: list) -> int:
    (a,) = [m for m in replies if m.get_type() == "COMMAND_ACK"]
    return a.result


def command(plane: EmulatedPx4, cmd: int, *params: float) -> int:
    p = list(params) + [0.0] * (7 - len(params))
    return ack(send(plane, GCS.command_long_encode(1, 1, cmd, 0, *p)))


def fly(plane: EmulatedPx4, seconds: float, dt: float = 0.02) -> None:
    """Step a lone plane as the server does."""
    from fmon.core import aircraft

    for _ in range(round(seconds / dt)):
        roll, pitch, thrust = plane.command()
        before = float(plane.states.alt_m[0])
        aircraft.step(plane.states, np.array([roll]), np.array([pitch]), np.array([thrust]),
                        plane.plane, dt)  # fmt: skip
        plane.after_step(plane.t + dt, dt, before, thrust)


def test_unknown_commands_are_unsupported_and_nan_params_do_not_crash():
    plane = make_plane()
    assert command(plane, 31000) == mavlink.MAV_RESULT_UNSUPPORTED
    nan = math.nan
    # NaN (unset) param1 reads as 0, a disarm: accepted, nothing to do on the ground
    assert command(plane, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, nan, nan) == 0
    assert not plane.armed
    assert command(plane, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_DENIED
    fly(plane, 2.5)  # GPS fix after 2 s
    assert (
        command(plane, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, nan) == mavlink.MAV_RESULT_ACCEPTED
    )
    assert command(plane, mavlink.MAV_CMD_DO_SET_MODE, 1, 1, 0) == mavlink.MAV_RESULT_UNSUPPORTED


def test_parameters_round_trip_in_px4_encoding_and_reject_bad_sets():
    plane = make_plane()
    (v,) = send(plane, GCS.param_request_read_encode(1, 1, b"MAV_SYS_ID", -1))
    assert v.param_type == mavlink.MAV_PARAM_TYPE_INT32
    assert np.float32(v.param_value).view(np.int32) == 1  # byte-wise, as PX4
    (v,) = send(plane, GCS.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", 55.0,
                                            mavlink.MAV_PARAM_TYPE_REAL32))  # fmt: skip
    assert v.param_value == 55.0
    assert plane.params["MIS_TAKEOFF_ALT"].value == 55.0
    (v,) = send(plane, GCS.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", -5.0,
                                            mavlink.MAV_PARAM_TYPE_REAL32))  # fmt: skip
    assert v.param_value == 55.0  # out of range: the old value is echoed
    assert send(plane, GCS.param_set_encode(1, 1, b"NO_SUCH", 1.0, 9)) == []
    listed = send(plane, GCS.param_request_list_encode(1, 1))
    assert {m.param_id for m in listed} == set(plane.params)
    assert {m.param_count for m in listed} == {len(plane.params)}


def test_message_interval_changes_the_stream_rate():
    plane = make_plane()

    def count(msg_id: int, seconds: float) -> int:
        n = 0
        for _ in range(round(seconds / 0.02)):
            plane.t += 0.02
            n += sum(1 for d in plane.telemetry() if PARSER.parse_buffer(d)[0].id == msg_id)
        return n

    gpi = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    assert count(gpi, 10.0) == pytest.approx(100, abs=2)  # 10 Hz default
    assert command(plane, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 500_000) == 0
    assert count(gpi, 10.0) == pytest.approx(20, abs=2)
    assert command(plane, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, -1) == 0
    assert count(gpi, 2.0) == 0


def test_takeoff_circles_at_the_takeoff_altitude_and_land_disarms_on_the_ground():
    plane = make_plane(gps_fix_after_s=0.0)
    assert command(plane, mavlink.MAV_CMD_NAV_TAKEOFF) == mavlink.MAV_RESULT_DENIED  # disarmed
    command(plane, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert command(plane, mavlink.MAV_CMD_NAV_TAKEOFF) == mavlink.MAV_RESULT_ACCEPTED
    yaw = float(plane.states.yaw_rad[0])
    for _ in range(600):  # on its course until near the takeoff altitude, as PX4 climbs
        fly(plane, 0.1)
        if plane.states.alt_m[0] >= 34.0:
            break
    assert plane.states.alt_m[0] >= 34.0
    assert float(plane.states.yaw_rad[0]) == pytest.approx(yaw, abs=1e-9)
    assert float(plane.states.north_m[0]) == pytest.approx(0.0, abs=1e-6)
    fly(plane, 60.0)
    assert plane.mode is Mode.TAKEOFF
    assert plane.in_air
    assert plane.states.alt_m[0] == pytest.approx(40.0, abs=1.0)  # MIS_TAKEOFF_ALT default
    r = math.hypot(plane.states.east_m[0], plane.states.north_m[0])
    assert r == pytest.approx(60.0, abs=6.0)  # on the loiter circle round the launch point
    assert command(plane, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0) == mavlink.MAV_RESULT_DENIED
    assert command(plane, mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_ACCEPTED
    fly(plane, 40.0)
    assert not plane.in_air
    assert not plane.armed
    assert plane.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND


def test_battery_drains_with_time_and_faster_with_thrust():
    idle, cruise, full = make_plane(), make_plane(), make_plane()
    for plane, thrust, armed in ((idle, 0.0, False), (cruise, 0.6, True), (full, 1.0, True)):
        plane.armed = armed
        for _ in range(600):
            plane.battery.drain(1.0, thrust, armed)
    assert 1.0 > idle.battery.remaining > cruise.battery.remaining > full.battery.remaining


def test_critical_battery_in_the_air_returns_home():
    plane = make_plane(gps_fix_after_s=0.0, battery_mah=60.0)
    command(plane, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    command(plane, mavlink.MAV_CMD_NAV_TAKEOFF)
    fly(plane, 10.0)
    assert plane.mode is Mode.RTL


def test_quaternion_reading_rejects_non_unit_quaternions():
    assert roll_pitch([1.0, 0.0, 0.0, 0.0]) == (0.0, 0.0)
    r, p = roll_pitch([math.cos(0.1), math.sin(0.1), 0.0, 0.0])
    assert (r, p) == (pytest.approx(0.2), pytest.approx(0.0))
    assert roll_pitch([math.nan, 0.0, 0.0, 0.0]) is None
    assert roll_pitch([2.0, 0.0, 0.0, 0.0]) is None


def test_speed_factor_runs_plane_time_faster_than_the_wall_clock():
    with server.Simplane(SMALL, 2, base_port=9, speed=10.0) as planes:  # discard port
        wall = time.monotonic()
        planes.run(threading.Event(), duration_s=10.0)
        wall = time.monotonic() - wall
    assert planes.t == pytest.approx(10.0, abs=0.05)
    assert 0.8 < wall < 1.6  # 10 s of plane time at 10x


def test_catching_up_after_a_stall_stops_at_the_duration(monkeypatch):
    """A stalled machine makes the loop catch up many physics steps at once; plane time
    still ends exactly at ``duration_s``, not up to MAX_CATCH_UP steps past it."""
    clock = [1000.0]
    monkeypatch.setattr(server.time, "monotonic", lambda: clock[0])

    with server.Simplane(SMALL, 1, base_port=9, speed=10.0) as planes:  # discard port

        def receive(timeout_s: float) -> None:
            clock[0] += 0.5  # every wait lasts half a wall second: 5 s of plane time

        monkeypatch.setattr(planes, "_receive", receive)
        planes.run(threading.Event(), duration_s=1.37)
    assert planes.t == pytest.approx(1.36, abs=1e-6)  # the last whole physics step


def test_only_trusted_systems_are_obeyed_and_only_a_ground_station_forces_a_disarm_aloft():
    """A COMMAND_LONG from a stranger's system id is ignored (no ACK, no effect); a forced
    disarm in the air is refused from the agent's MAVSDK and obeyed from a ground station."""
    plane = make_plane(gps_fix_after_s=0.0)
    command(plane, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    command(plane, mavlink.MAV_CMD_NAV_TAKEOFF)
    fly(plane, 30.0)
    assert plane.in_air
    stranger = mavlink.MAVLink(None, srcSystem=99, srcComponent=1)
    disarm = stranger.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                          0, 21196, 0, 0, 0, 0, 0)  # fmt: skip
    assert plane.receive(disarm.pack(stranger)) == []  # not even an answer
    assert plane.armed
    assert command(plane, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == (
        mavlink.MAV_RESULT_DENIED
    )  # the agent (system 245) may not force it
    assert plane.armed
    qgc = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    replies = PARSER.parse_buffer(b"".join(plane.receive(disarm.pack(qgc)))) or []
    assert ack(replies) == mavlink.MAV_RESULT_ACCEPTED
    assert not plane.armed


def _signed(key: bytes, sysid: int = 245) -> mavlink.MAVLink:
    """A ground station's MAVLink that signs with ``key`` (as QGroundControl would)."""
    from fmon.simplane.mavlink_signing import signing_timestamp

    gcs = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=190)
    gcs.signing.secret_key, gcs.signing.sign_outgoing = key, True
    gcs.signing.timestamp = signing_timestamp(time.time())
    return gcs


def test_a_signing_plane_obeys_only_signed_messages_and_signs_its_own():
    key = bytes(range(32))
    plane = make_plane(gps_fix_after_s=0.0, signing_key=key)
    arm = GCS.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                  1, 0, 0, 0, 0, 0, 0)  # fmt: skip
    assert plane.receive(arm.pack(GCS)) == []  # unsigned: dropped, no answer
    assert plane.receive(arm.pack(_signed(bytes(32)))) == []  # signed with another key
    assert not plane.armed
    assert plane.unsigned == 2
    gcs = _signed(key)
    packet = arm.pack(gcs)
    verifier = mavlink.MAVLink(None)  # checks what the plane sends against the key
    verifier.signing.secret_key = key
    replies = verifier.parse_buffer(b"".join(plane.receive(packet))) or []
    assert ack(replies) == mavlink.MAV_RESULT_ACCEPTED
    assert plane.armed
    assert verifier.signing.goodsig_count >= 1  # the ACK came signed with the key
    assert verifier.signing.badsig_count == 0
    disarm = GCS.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                     0, 0, 0, 0, 0, 0, 0)  # fmt: skip
    recorded = disarm.pack(gcs)
    assert ack(verifier.parse_buffer(b"".join(plane.receive(recorded))) or []) == (
        mavlink.MAV_RESULT_ACCEPTED
    )
    command_arm_again = arm.pack(gcs)
    verifier.parse_buffer(b"".join(plane.receive(command_arm_again)))
    assert plane.armed
    assert plane.receive(recorded) == []  # a recorded signed packet replayed: refused
    assert plane.armed
    assert plane.unsigned == 3
    radio = GCS.radio_status_encode(200, 190, 80, 50, 40, 0, 0)
    plane.receive(radio.pack(GCS))  # radios cannot sign: PX4 takes RADIO_STATUS unsigned
    assert plane.unsigned == 3


def test_a_signing_key_file_is_checked(tmp_path):
    from fmon.ports.credentials import CredentialError, make_team, read_mavlink_key

    make_team(tmp_path / "t", 1, days=1.0)
    assert len(read_mavlink_key(tmp_path / "t" / "mavlink.key")) == 32
    assert (tmp_path / "t" / "mavlink.key").stat().st_mode & 0o077 == 0
    (tmp_path / "bad.key").write_text("not hex")
    with pytest.raises(CredentialError, match="64 hex digits"):
        read_mavlink_key(tmp_path / "bad.key")
    with pytest.raises(ValueError, match="32 bytes"):
        make_plane(signing_key=b"short")


def _offboard_then_silence(plane: EmulatedPx4, seconds: float) -> tuple[float, float, float]:
    """Fly offboard level for a while, then send nothing: (east, north, alt) at the loss."""
    command(plane, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    command(plane, mavlink.MAV_CMD_NAV_TAKEOFF)
    fly(plane, 40.0)
    level = GCS.set_attitude_target_encode(0, 1, 1, 0b111, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.7)
    send(plane, level)
    assert command(plane, mavlink.MAV_CMD_DO_SET_MODE, 1, 6) == mavlink.MAV_RESULT_ACCEPTED
    for _ in range(10):
        send(plane, level)
        fly(plane, 0.1)
    s = plane.states
    lost_at = (float(s.east_m[0]), float(s.north_m[0]), float(s.alt_m[0]))
    fly(plane, seconds)
    return lost_at


def test_offboard_loss_flies_the_mode_com_obl_rc_act_names():
    """PX4's default (0) is Position: straight on; 3 is Return at RTL_RETURN_ALT; 5 Hold."""
    plane = make_plane(gps_fix_after_s=0.0)
    e0, n0, _ = _offboard_then_silence(plane, 30.0)
    assert plane.mode is Mode.POSITION
    s = plane.states
    assert math.hypot(s.east_m[0] - e0, s.north_m[0] - n0) > 0.8 * 30.0 * SMALL.plane.v_min_m_s

    plane = make_plane(gps_fix_after_s=0.0)
    plane.params["COM_OBL_RC_ACT"].value = 3
    plane.params["RTL_RETURN_ALT"].value = 180.0
    _offboard_then_silence(plane, 90.0)
    assert plane.mode is Mode.RTL
    assert plane.states.alt_m[0] == pytest.approx(180.0, abs=5.0)  # climbed out to its layer
    assert math.hypot(plane.states.east_m[0], plane.states.north_m[0]) < 1.3 * 60.0  # home

    plane = make_plane(gps_fix_after_s=0.0)
    plane.params["COM_OBL_RC_ACT"].value = 5
    e0, n0, _ = _offboard_then_silence(plane, 30.0)
    assert plane.mode is Mode.HOLD
    assert math.hypot(plane.states.east_m[0] - e0, plane.states.north_m[0] - n0) < 2.5 * 60.0


def test_the_autopilots_own_climbs_keep_the_airframes_minimum_airspeed():
    """Takeoff, then RTL climbing to a return altitude far above: the emulator's energy
    control (``guidance.attitude_command``, as PX4's) pays for the climbs, and its report
    names the lowest airspeed of each phase, none below ``FW_AIRSPD_MIN``."""
    plane = make_plane(gps_fix_after_s=0.0)
    plane.params["RTL_RETURN_ALT"].value = 240.0
    command(plane, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    command(plane, mavlink.MAV_CMD_NAV_TAKEOFF)
    fly(plane, 40.0)
    command(plane, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    fly(plane, 120.0)
    assert plane.states.alt_m[0] > 200.0
    floor = float(plane.params["FW_AIRSPD_MIN"].value)
    assert floor == SMALL.plane_params.airframe_min_m_s
    assert {"takeoff_climb", "rtl_climb", "rtl"} <= set(plane.min_airspeed)
    assert min(plane.min_airspeed.values()) >= floor, plane.min_airspeed
