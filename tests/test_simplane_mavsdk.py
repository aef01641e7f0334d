"""``fmon simplane`` flown by the REAL MAVSDK client (native mavsdk >= 4) on loopback.

No mocks: each test starts ``fmon simplane`` as a child process on free 127.0.0.1 ports (the
``simplane`` fixture stops it, whatever happens) and talks to it with MAVSDK exactly as an
agent talks to PX4 SITL. Plane time runs at 2x real time; rates are measured with the
autopilot's own timestamps (``time_boot_ms``), which carry plane time.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import math
import socket
import time

import pytest
from mavsdk.asyncio.plugins.action import ActionAsync, ActionError
from mavsdk.asyncio.plugins.offboard import Attitude, OffboardAsync, OffboardError
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync
from pymavlink.dialects.v20 import common as mavlink

from fmon import mission
from fmon.agent.flight import LINK_TIMEOUT_S, LinkWatch
from fmon.core.aircraft import G
from fmon.ports.mavsdk_autopilot import AutopilotLink, MavsdkAutopilot, route_mavsdk_logs

route_mavsdk_logs()
SMALL = mission.load("small")
TAKEOFF_ALT = 30.0


def run(coro, timeout_s: float = 60.0):
    """Run a test coroutine with a hard time limit."""

    async def bounded():
        async with asyncio.timeout(timeout_s):
            return await coro

    return asyncio.run(bounded())


async def wait_for(predicate, subscribe, timeout_s: float):
    """The first value of a telemetry subscription that satisfies ``predicate``."""
    async with asyncio.timeout(timeout_s):
        async for value in subscribe():
            if predicate(value):
                return value
    raise AssertionError("unreachable")


def home_of(k: int, planes: int = 1) -> tuple[float, float]:
    e, n, _ = SMALL.start_line(planes)[k]
    return SMALL.origin.to_geo(e, n)


def metres_between(a: tuple[float, float], b: tuple[float, float]) -> float:
    ea, na = SMALL.origin.to_local(*a)
    eb, nb = SMALL.origin.to_local(*b)
    return math.hypot(ea - eb, na - nb)


async def airborne(link: AutopilotLink) -> tuple[TelemetryAsync, ActionAsync]:
    """Wait for armable, arm, take off to TAKEOFF_ALT and return once there."""
    tel, act = TelemetryAsync(link.system), ActionAsync(link.system)
    await wait_for(lambda h: h.is_armable, tel.subscribe_health, 15)
    await act.set_takeoff_altitude(TAKEOFF_ALT)
    await act.arm()
    await act.takeoff()
    await wait_for(lambda p: p.relative_altitude_m > TAKEOFF_ALT - 2, tel.subscribe_position, 30)
    return tel, act


async def turn_rate(tel: TelemetryAsync, samples: int = 40) -> float:
    """Heading rate (rad/s of plane time, + = clockwise) from timestamped attitude."""
    got = []
    async with asyncio.timeout(20):
        async for e in tel.subscribe_attitude_euler():
            got.append((e.timestamp_us * 1e-6, math.radians(e.yaw_deg)))
            if len(got) >= samples:
                break
    turned = sum(math.remainder(b[1] - a[1], 2 * math.pi) for a, b in itertools.pairwise(got))
    return turned / (got[-1][0] - got[0][0])


def test_one_plane_is_a_px4_fixed_wing_on_its_port(simplane):
    sp = simplane(1)

    async def body():
        async with AutopilotLink(sp.url(0), 10) as link:
            snap = await link.snapshot(5)
            return snap, await ParamAsync(link.system).get_param_float("NAV_LOITER_RAD")

    snap, loiter = run(body())
    assert (snap.system_id, snap.vehicle, snap.autopilot) == (1, "FIXED_WING", "PX4")
    assert snap.mode == "HOLD"
    assert snap.armed is False
    assert snap.in_air is False
    assert metres_between((snap.lat_deg, snap.lon_deg), home_of(0)) < 1.0
    assert snap.rel_alt_m == pytest.approx(0.0, abs=0.01)
    assert 95.0 <= snap.battery_percent <= 100.0
    assert 15.0 < snap.battery_v < 17.0
    assert snap.health is not None
    assert all(snap.health.values()), snap.health
    assert snap.problems() == []
    assert loiter == pytest.approx(SMALL.uav.loiter_radius_m)


def test_four_planes_each_on_its_own_port_with_its_own_home(simplane):
    sp = simplane(4)

    async def body():
        snaps = []
        for k in range(4):
            async with AutopilotLink(sp.url(k), 10) as link:
                snaps.append(await link.snapshot(5))
        return snaps

    snaps = run(body(), 90)
    assert [s.system_id for s in snaps] == [1, 2, 3, 4]
    for k, s in enumerate(snaps):
        assert metres_between((s.lat_deg, s.lon_deg), home_of(k, 4)) < 1.0
    spacing = metres_between((snaps[0].lat_deg, snaps[0].lon_deg),
                             (snaps[1].lat_deg, snaps[1].lon_deg))  # fmt: skip
    assert spacing == pytest.approx(SMALL.team.spacing_m, abs=1.0)


def test_takeoff_hold_offboard_turn_thrust_stop_and_rtl(simplane):
    sp = simplane(1)
    p = SMALL.plane

    async def body():
        out = {}
        async with AutopilotLink(sp.url(0), 10) as link:
            tel, act = await airborne(link)
            out["after_takeoff"] = await tel.flight_mode()  # PX4 stays in TAKEOFF, circling
            await act.hold()
            out["hold"] = (await wait_for(lambda m: m == FlightMode.HOLD,
                                          tel.subscribe_flight_mode, 5))  # fmt: skip
            off = OffboardAsync(link.system)
            await off.set_attitude(Attitude(20.0, 0.0, 0.0, 0.7))
            await off.start()
            out["offboard"] = await wait_for(lambda m: m == FlightMode.OFFBOARD,
                                             tel.subscribe_flight_mode, 5)  # fmt: skip
            await asyncio.sleep(1.5)  # roll settles (plane time 3 s)
            out["roll"] = (await tel.attitude_euler()).roll_deg
            out["rate"] = await turn_rate(tel)
            out["speed_in_turn"] = (await tel.fixedwing_metrics()).groundspeed_m_s
            await off.set_attitude(Attitude(0.0, 0.0, 0.0, 1.0))
            await asyncio.sleep(6.0)  # 12 s of plane time: four speed time constants
            out["fast"] = (await tel.fixedwing_metrics()).groundspeed_m_s
            await off.set_attitude(Attitude(0.0, 0.0, 0.0, p.thrust_at_v_min))
            await asyncio.sleep(6.0)
            out["slow"] = (await tel.fixedwing_metrics()).groundspeed_m_s
            await off.stop()
            out["stopped"] = await wait_for(lambda m: m == FlightMode.HOLD,
                                            tel.subscribe_flight_mode, 5)  # fmt: skip
            await act.return_to_launch()
            out["rtl"] = await wait_for(lambda m: m == FlightMode.RETURN_TO_LAUNCH,
                                        tel.subscribe_flight_mode, 5)  # fmt: skip
            far = await tel.position()
            out["far_m"] = metres_between((far.latitude_deg, far.longitude_deg), home_of(0))
            near = await wait_for(
                lambda q: metres_between((q.latitude_deg, q.longitude_deg), home_of(0))
                < SMALL.uav.loiter_radius_m + 15.0,
                tel.subscribe_position, 60,
            )  # fmt: skip
            out["home_m"] = metres_between((near.latitude_deg, near.longitude_deg), home_of(0))
            await asyncio.sleep(5.0)  # loiters there, clockwise, at the loiter radius
            q = await tel.position()
            out["loiter_m"] = metres_between((q.latitude_deg, q.longitude_deg), home_of(0))
        return out

    out = run(body(), 150)
    assert out["after_takeoff"] == FlightMode.TAKEOFF
    assert out["roll"] == pytest.approx(20.0, abs=0.5)
    v = out["speed_in_turn"]
    assert out["rate"] == pytest.approx(G * math.tan(math.radians(20.0)) / v, rel=0.05)
    assert out["fast"] == pytest.approx(p.v_max_m_s, abs=0.5)
    assert out["slow"] == pytest.approx(p.v_min_m_s, abs=0.5)
    assert out["stopped"] == FlightMode.HOLD
    assert out["rtl"] == FlightMode.RETURN_TO_LAUNCH
    assert out["loiter_m"] == pytest.approx(SMALL.uav.loiter_radius_m, abs=15.0)


def _raw_link(port: int) -> tuple[socket.socket, mavlink.MAVLink]:
    """A second, raw MAVLink peer (pymavlink) to send what MAVSDK would not."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    return sock, mavlink.MAVLink(None, srcSystem=255, srcComponent=190)  # as QGroundControl


def _ack_for(sock: socket.socket, mav: mavlink.MAVLink, command: int, timeout_s: float = 3.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            data = sock.recv(65535)
        except TimeoutError:
            continue
        for msg in mav.parse_buffer(data) or []:
            if msg.get_type() == "COMMAND_ACK" and msg.command == command:
                return msg.result
    raise AssertionError(f"no COMMAND_ACK for {command}")


def _plane_address(sp) -> tuple[str, int]:
    """Where plane 0 listens: the source of its telemetry."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind(("127.0.0.1", sp.base_port))
        probe.settimeout(5)
        _, addr = probe.recvfrom(65535)
        return addr
    finally:
        probe.close()


def test_offboard_without_setpoints_is_refused_and_setpoint_loss_falls_back_to_hold(simplane):
    sp = simplane(1)
    plane = _plane_address(sp)
    sock, mav = _raw_link(0)

    async def fly_then_lose_link():
        async with AutopilotLink(sp.url(0), 10) as link:
            tel, _ = await airborne(link)
            # a raw DO_SET_MODE offboard with no setpoint stream: PX4 refuses it
            cmd = mav.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
            sock.sendto(cmd.pack(mav), plane)
            refused = await asyncio.to_thread(_ack_for, sock, mav, mavlink.MAV_CMD_DO_SET_MODE)
            mode_after_refusal = await tel.flight_mode()
            off = OffboardAsync(link.system)
            try:
                await off.start()  # MAVSDK itself refuses to start with no setpoint set
                client_side = None
            except OffboardError as err:
                client_side = err.result.name
            await off.set_attitude(Attitude(-15.0, 0.0, 0.0, 0.7))
            await off.start()
            await wait_for(lambda m: m == FlightMode.OFFBOARD, tel.subscribe_flight_mode, 5)
        # the MAVSDK instance is gone: its setpoint stream stops with it
        await asyncio.sleep(2.0)  # 4 s of plane time > COM_OF_LOSS_T
        async with AutopilotLink(sp.url(0), 10) as again:
            mode = await wait_for(
                lambda m: True, TelemetryAsync(again.system).subscribe_flight_mode, 5
            )
        return refused, mode_after_refusal, client_side, mode

    try:
        refused, mode_after_refusal, client_side, mode = run(fly_then_lose_link(), 90)
    finally:
        sock.close()
    assert refused == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert mode_after_refusal == FlightMode.TAKEOFF
    assert client_side == "NO_SETPOINT_SET"
    assert mode == FlightMode.POSCTL  # PX4's default offboard-loss action: Position
    assert "no offboard setpoint" in sp.stop()


def test_arming_is_denied_while_not_armable(simplane):
    sp = simplane(1, 2.0, "--gps-fix-after", "3600")

    async def body():
        async with AutopilotLink(sp.url(0), 10) as link:
            tel, act = TelemetryAsync(link.system), ActionAsync(link.system)
            health = await wait_for(
                lambda h: h.is_home_position_ok is False, tel.subscribe_health, 5
            )
            try:
                await act.arm()
                result = "SUCCESS"
            except ActionError as err:
                result = err.result.name
            return health, result, await tel.armed()

    health, result, armed = run(body())
    assert health.is_armable is False
    assert result == "COMMAND_DENIED"
    assert armed is False
    assert "Arming denied: GPS has no fix" in sp.stop()


def test_hostile_traffic_is_logged_and_dropped_while_the_plane_flies_on(simplane):
    sp = simplane(1)
    plane = _plane_address(sp)
    sock, mav = _raw_link(0)
    try:
        sock.sendto(b"\xfd\x09garbage that is not MAVLink at all" * 3, plane)
        foreign = mav.command_long_encode(99, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                          1, 0, 0, 0, 0, 0, 0)  # fmt: skip
        sock.sendto(foreign.pack(mav), plane)
        bogus_q = mav.set_attitude_target_encode(0, 1, 1, 0, [math.nan, 0, 0, 0], 0, 0, 0, 0.5)
        sock.sendto(bogus_q.pack(mav), plane)
        unknown = mav.command_long_encode(1, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0)
        sock.sendto(unknown.pack(mav), plane)
        assert _ack_for(sock, mav, 31000) == mavlink.MAV_RESULT_UNSUPPORTED

        async def still_there():
            async with AutopilotLink(sp.url(0), 10) as link:
                return await link.snapshot(5)

        snap = run(still_there())
    finally:
        sock.close()
    assert snap.armed is False
    assert snap.mode == "HOLD"
    log = sp.stop()
    assert "malformed MAVLink dropped" in log
    assert "COMMAND_LONG for system 99 ignored" in log
    assert "SET_ATTITUDE_TARGET without a usable attitude ignored" in log


def test_the_agents_failsafe_goes_onto_the_autopilot_over_mavsdk(simplane):
    """``MavsdkAutopilot.configure`` (the agent's port) sets fmon's failsafe through MAVSDK's
    param plugin and reads it back; a parameter the autopilot does not have is one line."""
    from fmon.core.failsafe import RETURN, failsafe_of
    from fmon.ports.mavsdk_autopilot import MavsdkAutopilot
    from fmon.ports.protocols import AutopilotError

    sp = simplane(1, 2.0)
    fs = failsafe_of(0, SMALL.failsafe_rules(1))

    async def body():
        async with AutopilotLink(sp.url(0), 10) as link:
            ap = MavsdkAutopilot(link, SMALL.origin)
            await ap.configure(fs.params())
            p = ParamAsync(link.system)
            got = (await p.get_param_int("COM_OBL_RC_ACT"),
                   await p.get_param_float("RTL_RETURN_ALT"))  # fmt: skip
            try:
                await ap.configure({"NO_SUCH_PARAM": 1})
                refused = ""
            except AutopilotError as err:
                refused = str(err)
            return got, refused

    (action, alt), refused = run(body(), 60)
    assert action == RETURN
    assert alt == pytest.approx(fs.return_alt_m)
    assert refused.startswith("parameter NO_SUCH_PARAM = 1:")
    assert "\n" not in refused


def test_a_lossy_radio_is_not_a_lost_link(simplane):
    """Half of all MAVLink datagrams lost each way (``--drop 0.5``): MAVSDK's 1 Hz heartbeat
    judgement drops the link now and then, the 10 Hz positions never stop for long, and the
    agent's ``LinkWatch`` (telemetry age) never pauses the brain."""
    sp = simplane(1, 2.0, "--drop", "0.5")

    async def body():
        async with contextlib.AsyncExitStack() as stack:
            link = await stack.enter_async_context(AutopilotLink(sp.url(0), 10))
            ap = await stack.enter_async_context(MavsdkAutopilot(link, SMALL.origin))
            watch, gaps = LinkWatch(ap), []
            async with asyncio.timeout(10):
                while ap.status.pose is None:
                    await asyncio.sleep(0.05)
            t_end = time.monotonic() + 15.0
            while time.monotonic() < t_end:
                watch.ok()
                gaps.append(ap.wall_time() - ap.status.pose_wall_s)
                await asyncio.sleep(0.02)
            return watch.losses, max(gaps), ap.status.airspeed_m_s

    losses, worst_gap, airspeed = run(body())
    assert airspeed == 0.0  # VFR_HUD's airspeed streams too (on the ground: 0)
    assert worst_gap > 0.15  # positions were lost (20 Hz of wall time at speed 2)
    assert worst_gap < LINK_TIMEOUT_S
    assert losses == 0
