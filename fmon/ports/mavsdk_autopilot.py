"""The ``Autopilot`` port on MAVSDK: a PX4 fixed-wing autopilot (or ``fmon simplane``).

Uses the native ``mavsdk`` >= 4 binding (``mavsdk.asyncio``), with the facts measured in
docs/px4-fixedwing-mavlink.md: ``udpin://0.0.0.0:<port>`` URLs, ``first_autopilot`` returns
None on time-out, telemetry subscriptions yield only on new messages, getters return NaN
before the first one. MAVSDK's own console log is routed into Python logging
(logger ``mavsdk``) so that a command-line error stays one line.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import AsyncIterator, Callable
from typing import Any

from mavsdk import logging as mavsdk_logging
from mavsdk.asyncio import (
    Autopilot as AutopilotType,
)
from mavsdk.asyncio import (
    ComponentType,
    Configuration,
    ForwardingOption,
    Mavsdk,
    MavsdkConnectionError,
    Vehicle,
)
from mavsdk.asyncio.plugins.action import ActionAsync, ActionError
from mavsdk.asyncio.plugins.offboard import Attitude, OffboardAsync, OffboardError
from mavsdk.asyncio.plugins.param import ParamAsync, ParamError
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync, TelemetryError

from fmon.core.brain import Pose
from fmon.core.geo import GeoOrigin, heading_deg_to_yaw, yaw_to_heading_deg
from fmon.core.guidance import AttitudeCommand
from fmon.ports.preflight import CHECKED_PARAMS, INT_PARAMS, Snapshot
from fmon.ports.protocols import AutopilotError, AutopilotStatus

log = logging.getLogger("fmon.autopilot")
_mavsdk_log = logging.getLogger("mavsdk")
_mavsdk_log.addHandler(logging.NullHandler())  # no "last resort" printing of its errors


class BadUrlError(AutopilotError):
    """The connection URL is not one MAVSDK accepts."""


def route_mavsdk_logs() -> None:
    """Send MAVSDK's C++ log lines to the ``mavsdk`` Python logger instead of the console."""
    levels = {0: logging.DEBUG, 1: logging.DEBUG, 2: logging.WARNING, 3: logging.ERROR}

    def handler(level: mavsdk_logging.LogLevel, message: str, file: str | None, line: int) -> bool:
        _mavsdk_log.log(levels.get(int(level), logging.INFO), "%s", message)
        return True  # suppress MAVSDK's own printing

    mavsdk_logging.log_subscribe(handler)


async def first(
    subscribe: Callable[[], AsyncIterator[Any]], timeout_s: float,
    predicate: Callable[[Any], bool] = lambda _: True, or_last: bool = False,
) -> Any | None:  # fmt: skip
    """The first value a telemetry subscription yields that satisfies ``predicate``; after
    ``timeout_s`` None, or with ``or_last`` the last value seen. Closed either way."""
    gen = subscribe()
    last = None

    async def scan() -> Any:
        nonlocal last
        async for value in gen:
            last = value
            if predicate(value):
                return value
        return None

    try:
        return await asyncio.wait_for(scan(), timeout_s)
    except TimeoutError:
        return last if or_last else None
    finally:
        await gen.aclose()  # type: ignore[attr-defined]


class AutopilotLink:
    """One MAVSDK instance connected to one autopilot: ``async with AutopilotLink(url)``.

    Given the aircraft's ``system_id`` it speaks as the aircraft's companion computer (the
    agent: MAVLink component type, on its vehicle's system id); without, as a ground station
    (``fmon autopilot check``, a tool on the ground). With ``gcs_url`` MAVSDK also opens
    that connection and forwards every message both ways between it and the autopilot: a
    ground station on the far end sees the aircraft and commands it through the link."""

    def __init__(
        self, url: str, connect_timeout_s: float = 10.0, gcs_url: str | None = None,
        system_id: int | None = None,
    ) -> None:  # fmt: skip
        self.url, self.connect_timeout_s, self.gcs_url = url, connect_timeout_s, gcs_url
        self.system_id = system_id
        self._mavsdk: Mavsdk | None = None
        self.system: Any = None
        self.telemetry: Any = None  #: the plugins, once connected
        self.action: Any = None
        self.offboard: Any = None

    async def __aenter__(self) -> AutopilotLink:
        if self.system_id is None:
            cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        else:
            cfg = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
            cfg.system_id = self.system_id
        self._mavsdk = Mavsdk(cfg)
        forward = ForwardingOption.ON if self.gcs_url else ForwardingOption.OFF
        for what, url in (("autopilot", self.url), ("ground-station", self.gcs_url)):
            if url is None:
                continue
            try:
                await self._mavsdk.add_any_connection(url, forward)
            except MavsdkConnectionError as err:
                await self.__aexit__()
                reason = str(err).removeprefix("Connection failed: ")
                if "URL_INVALID" in reason:
                    raise BadUrlError(
                        f"invalid {what} URL {url!r} (e.g. udpin://127.0.0.1:14540)"
                    ) from None
                if "BIND" in reason:
                    raise AutopilotError(f"cannot listen on {url}: port in use") from None
                raise AutopilotError(f"cannot open {url}: {reason}") from None
        self.system = await self._mavsdk.first_autopilot(timeout_s=self.connect_timeout_s)
        if self.system is None:
            await self.__aexit__()
            raise AutopilotError(
                f"no autopilot heard on {self.url} within {self.connect_timeout_s:g} s"
            )
        self.telemetry = TelemetryAsync(self.system)
        self.action = ActionAsync(self.system)
        self.offboard = OffboardAsync(self.system)
        self.param = ParamAsync(self.system)
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None

    # -- flight procedures (the agent's) -----------------------------------------------
    async def trim_telemetry(self) -> None:
        """Ask for less of what the agent does not read (radio bandwidth and CPU on both
        ends): local NED position and attitude quaternion at 1 Hz. The position (and
        velocity) from GLOBAL_POSITION_INT and the airspeed (VFR_HUD) stay at the
        autopilot's rates."""
        for name in ("position_velocity_ned", "attitude_quaternion"):
            try:
                await asyncio.wait_for(getattr(self.telemetry, f"set_rate_{name}")(1.0), 5)
            except (TelemetryError, TimeoutError) as err:  # PX4 may refuse; harmless
                log.info("%s: %s rate unchanged: %s", self.url, name, err)

    async def start_offboard(self) -> None:
        """Offboard with a level setpoint; a few tries with growing waits, then AutopilotError."""
        await self.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.7))
        for attempt in range(5):
            try:
                await self.offboard.start()
                log.info("%s: offboard", self.url)
                return
            except OffboardError as err:
                log.warning("%s: offboard refused (%s), retrying", self.url, err.result.name)
                await asyncio.sleep(0.5 * (attempt + 1))
        raise AutopilotError("the autopilot refuses offboard")

    async def land_safely(self) -> None:
        """Offboard stop, then RTL; never raises (the process is ending)."""
        for step, call in (("offboard stop", self.offboard.stop),
                           ("RTL", self.action.return_to_launch)):  # fmt: skip
            try:
                await asyncio.wait_for(call(), 5)
            except (OffboardError, ActionError, TimeoutError) as err:
                log.warning("%s: %s failed: %s", self.url, step, err)
        log.info("%s: returning to launch", self.url)

    async def resume_offboard(self) -> bool:
        """One more request for offboard; whether the autopilot took it."""
        try:
            await self.offboard.start()
        except OffboardError as err:
            log.warning("%s: offboard refused (%s)", self.url, err.result.name)
            return False
        return True

    async def snapshot(self, timeout_s: float = 3.0) -> Snapshot:
        """Read type, mode, arming, position, health and battery (each waits ``timeout_s``)."""
        system = self.system
        tel = self.telemetry
        mode, armed, in_air, pos, health, battery, fw = await asyncio.gather(
            first(tel.subscribe_flight_mode, timeout_s), first(tel.subscribe_armed, timeout_s),
            first(tel.subscribe_in_air, timeout_s), first(tel.subscribe_position, timeout_s),
            # MAVSDK's health merges SYS_STATUS (1 Hz), HOME_POSITION...: its first report
            # may predate the first SYS_STATUS, so wait for an all-good one or take the last
            first(tel.subscribe_health, timeout_s, lambda h: all(vars(h).values()), or_last=True),
            first(tel.subscribe_battery, timeout_s),
            first(tel.subscribe_fixedwing_metrics, timeout_s),
        )  # fmt: skip
        nan = math.nan
        params = await self.read_params(CHECKED_PARAMS)
        return Snapshot(
            url=self.url,
            system_id=int(await system.get_system_id()),
            vehicle=Vehicle(await system.vehicle_type()).name,
            autopilot=AutopilotType(await system.autopilot_type()).name,
            mode=None if mode is None else mode.name,
            armed=armed, in_air=in_air,
            lat_deg=pos.latitude_deg if pos else nan, lon_deg=pos.longitude_deg if pos else nan,
            rel_alt_m=pos.relative_altitude_m if pos else nan,
            abs_alt_m=pos.absolute_altitude_m if pos else nan,
            heading_deg=fw.heading_deg if fw else nan,
            groundspeed_m_s=fw.groundspeed_m_s if fw else nan,
            health=None if health is None else {k: bool(v) for k, v in vars(health).items()},
            battery_percent=battery.remaining_percent if battery else nan,
            battery_v=battery.voltage_v if battery else nan, params=params,
        )  # fmt: skip

    async def read_params(self, names: tuple[str, ...]) -> dict[str, float | None]:
        """Each parameter's value, None where the autopilot has no such parameter."""
        out: dict[str, float | None] = {}
        for name in names:
            try:
                if name in INT_PARAMS:
                    out[name] = float(await self.param.get_param_int(name))
                else:
                    out[name] = float(await self.param.get_param_float(name))
            except ParamError:
                out[name] = None
        return out


async def check(url: str, connect_timeout_s: float, read_timeout_s: float) -> Snapshot:
    """Connect to the autopilot at ``url`` and read a snapshot (raises AutopilotError)."""
    async with AutopilotLink(url, connect_timeout_s) as link:
        return await link.snapshot(read_timeout_s)


SPEED_FOR_COURSE_M_S = 2.0  #: above this ground speed the course is the yaw (no wind)


def pose_of(
    origin: GeoOrigin, lat_deg: float, lon_deg: float, rel_alt_m: float,
    north_m_s: float, east_m_s: float, heading_deg: float | None,
) -> Pose:  # fmt: skip
    """A position, a velocity and the attitude's heading as the brain's ``Pose``: local
    east/north of ``origin``, yaw anticlockwise from east. In flight the yaw is the course
    from the velocity (no wind: course = heading); slow or on the ground, the heading."""
    east, north = origin.to_local(lat_deg, lon_deg)
    speed = math.hypot(north_m_s, east_m_s)
    if speed > SPEED_FOR_COURSE_M_S or heading_deg is None:
        yaw = math.atan2(north_m_s, east_m_s)
    else:
        yaw = heading_deg_to_yaw(heading_deg)
    return Pose(east, north, rel_alt_m, yaw, speed)


class MavsdkAutopilot:
    """The ``Autopilot`` port over one ``AutopilotLink``: ``async with`` it to run the
    telemetry subscriptions that keep ``status`` current."""

    def __init__(self, link: AutopilotLink, origin: GeoOrigin) -> None:
        self.link, self.origin = link, origin
        self.status = AutopilotStatus()
        self._velocity = (0.0, 0.0)
        self._heading: float | None = None
        self._tasks: list[asyncio.Task] = []

    def wall_time(self) -> float:
        return asyncio.get_running_loop().time()

    async def __aenter__(self) -> MavsdkAutopilot:
        loops = (self._position, self._velocity_ned, self._attitude, self._mode, self._armed,
                 self._in_air, self._health, self._connection, self._airspeed,
                 self._battery)  # fmt: skip
        self._tasks = [asyncio.create_task(f(), name=f"telemetry{f.__name__}") for f in loops]
        return self

    async def __aexit__(self, *exc: object) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)

    # -- telemetry -> status --------------------------------------------------------
    async def _position(self) -> None:
        async for p in self.link.telemetry.subscribe_position():
            n, e = self._velocity
            self.status.pose = pose_of(self.origin, p.latitude_deg, p.longitude_deg,
                                       p.relative_altitude_m, n, e, self._heading)  # fmt: skip
            self.status.pose_wall_s = self.wall_time()

    async def _velocity_ned(self) -> None:
        async for v in self.link.telemetry.subscribe_velocity_ned():
            self._velocity = (v.north_m_s, v.east_m_s)

    async def _attitude(self) -> None:
        async for a in self.link.telemetry.subscribe_attitude_euler():
            self._heading = a.yaw_deg
            if math.hypot(*self._velocity) > SPEED_FOR_COURSE_M_S:
                return  # flying: the course from the velocity is the yaw

    async def _airspeed(self) -> None:
        async for fw in self.link.telemetry.subscribe_fixedwing_metrics():
            if math.isfinite(fw.airspeed_m_s):
                self.status.airspeed_m_s = fw.airspeed_m_s

    async def _battery(self) -> None:
        async for b in self.link.telemetry.subscribe_battery():
            if math.isfinite(b.remaining_percent):
                self.status.battery_pct = b.remaining_percent

    async def _mode(self) -> None:
        async for fm in self.link.telemetry.subscribe_flight_mode():
            self.status.mode = fm.name

    async def _armed(self) -> None:
        async for armed in self.link.telemetry.subscribe_armed():
            self.status.armed = armed

    async def _in_air(self) -> None:
        async for in_air in self.link.telemetry.subscribe_in_air():
            self.status.in_air = in_air

    async def _health(self) -> None:
        async for h in self.link.telemetry.subscribe_health():
            self.status.armable = h.is_armable

    async def _connection(self) -> None:
        async for connected in self.link.system.is_connected_state():
            self.status.connected = connected

    # -- commands ---------------------------------------------------------------------
    async def configure(self, params: dict[str, int | float]) -> None:
        p = self.link.param
        for name, value in params.items():
            try:
                if isinstance(value, int):
                    await p.set_param_int(name, value)
                    now: float = await p.get_param_int(name)
                else:
                    await p.set_param_float(name, float(value))
                    now = await p.get_param_float(name)
            except ParamError as err:
                raise AutopilotError(f"parameter {name} = {value}: {err.result.name}"
                                     ) from None  # fmt: skip
            if not math.isclose(now, value, rel_tol=1e-5, abs_tol=1e-4):
                raise AutopilotError(f"parameter {name} = {value} did not take (it is {now})")

    async def read_params(self, names: tuple[str, ...]) -> dict[str, float | None]:
        return await self.link.read_params(names)

    async def arm(self) -> None:
        try:
            await self.link.action.arm()
        except ActionError as err:
            raise AutopilotError(f"arm: {err.result.name}") from None

    async def takeoff(self, alt_m: float) -> None:
        try:
            await self.link.action.set_takeoff_altitude(alt_m)
            await self.link.action.takeoff()
        except ActionError as err:
            raise AutopilotError(f"takeoff: {err.result.name}") from None

    async def start_offboard(self) -> None:
        await self.link.start_offboard()

    async def resume_offboard(self) -> bool:
        return await self.link.resume_offboard()

    async def set_attitude(self, c: AttitudeCommand) -> None:
        """Radians and the paper's yaw -> MAVSDK's degrees and PX4's heading."""
        await self.link.offboard.set_attitude(Attitude(
            math.degrees(c.roll_rad), math.degrees(c.pitch_rad),
            yaw_to_heading_deg(c.yaw_rad), c.thrust,
        ))  # fmt: skip

    async def trim_telemetry(self) -> None:
        await self.link.trim_telemetry()

    async def land_safely(self) -> None:
        await self.link.land_safely()
