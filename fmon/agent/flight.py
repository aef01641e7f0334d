"""The flight procedures of an agent, written against the ``Autopilot`` and ``Clock`` ports
(docs/architecture.md): the takeoff sequence and its time-outs, the watch on the autopilot
link, and offboard re-entry. In-process tests drive them with ``fmon.ports.fakes``.

Takeoff (measured on PX4 SITL, docs/px4-fixedwing-mavlink.md): PX4's own takeoff to
``TAKEOFF_ALT_M``, then offboard from ``OFFBOARD_FROM_M``: safely airborne and still in the
wings-level climb-out, BEFORE PX4's takeoff loiter. Planes launched side by side from one
base would otherwise circle their own launch points with overlapping loiter circles and no
avoidance; in offboard the brain's avoidance has them. The brain then climbs to the mission
altitude under its own pitch command.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

from fmon.core.aircraft import PlaneParams
from fmon.core.failsafe import Failsafe
from fmon.ports.preflight import far
from fmon.ports.protocols import OFFBOARD, Autopilot, AutopilotError, Clock

log = logging.getLogger("fmon.agent")

TAKEOFF_ALT_M = 40.0  #: PX4's default takeoff altitude
OFFBOARD_FROM_M = 10.0  #: offboard from this height of the climb-out
OFFBOARD_RETRY_S = 2.0  #: mission seconds out of offboard before asking again
#: No position from the autopilot for this long (wall s): the link is lost. The brain then
#: pauses (no setpoints: PX4 falls into its offboard-loss action by itself); when it is
#: back, offboard re-entry resumes control. Judged by the telemetry's age, not by MAVSDK's
#: heartbeat judgement: the heartbeat comes once a second, the position ten times, so on
#: a lossy radio a few missed heartbeats call a link lost whose positions never stopped.
LINK_TIMEOUT_S = 1.5
POLL_S = 0.05  #: wall seconds between looks at the telemetry while waiting
GROUNDED_S = 2.0  #: mission seconds a plane reports "on the ground" before a relaunch
RELAUNCH_LIMIT = 3  #: relaunches per mission; then the plane stays on the ground


class FlightError(RuntimeError):
    """The aircraft cannot fly the mission; one line for the user."""


class FlightStopped(Exception):
    """The agent was told to stop while waiting."""


@dataclass(frozen=True, slots=True)
class TakeoffTimeouts:
    """How long each stage of the takeoff may take, mission seconds."""

    position_s: float = 30.0  #: a first position from the autopilot
    in_air_s: float = 5.0  #: a first in-air report (is it flying already?)
    armable_s: float = 60.0  #: pre-arm checks passing (GPS fix, battery...)
    climb_out_s: float = 120.0  #: from takeoff to OFFBOARD_FROM_M

    @classmethod
    def at_scale(cls, time_scale: float) -> TakeoffTimeouts:
        """The link-bound waits (a position, the pre-arm checks) take wall time however
        fast the mission clock runs; the flight-bound ones run with it."""
        return cls(position_s=30.0 * time_scale, armable_s=60.0 * time_scale)


async def wait_until(
    what: str, ok: Callable[[], bool], timeout_s: float, clock: Clock,
    stopping: Callable[[], bool],
) -> None:  # fmt: skip
    """Poll ``ok`` until it holds: ``FlightError`` after ``timeout_s`` mission seconds,
    ``FlightStopped`` as soon as ``stopping()``."""
    deadline = clock.now() + timeout_s
    while not ok():
        if stopping():
            raise FlightStopped
        if clock.now() > deadline:
            raise FlightError(f"{what} not reached within {timeout_s:g} s")
        await clock.sleep(POLL_S * clock.time_scale)


async def set_failsafe(ap: Autopilot, failsafe: Failsafe | None) -> None:
    """Put the UAV's failsafe on its autopilot (``core.failsafe``) and check it took:
    ``FlightError`` with one line if it did not. Before arming, and before taking over a
    plane already flying: an orphan must leave the formation's layer either way."""
    if failsafe is None:
        return
    try:
        await ap.configure(failsafe.params())
    except AutopilotError as err:
        raise FlightError(f"the autopilot did not take fmon's failsafe ({failsafe.describe()}): "
                          f"{err}") from None  # fmt: skip
    log.info("failsafe set: %s", failsafe.describe())


@dataclass(frozen=True, slots=True)
class StartPoint:
    """Where the mission expects a UAV on the ground (its place on the start line)."""

    east_m: float
    north_m: float
    tolerance_m: float
    label: str  #: "UAV 2 of exp2_1"

    def check(self, pose) -> None:
        """``FlightError`` naming the distance when ``pose`` is farther than the tolerance:
        an autopilot whose home is not where the mission thinks would fly the formation
        somewhere else entirely."""
        d = math.hypot(pose.east_m - self.east_m, pose.north_m - self.north_m)
        if d > self.tolerance_m:
            raise FlightError(f"the autopilot is {far(d)} from the start point of {self.label} "
                              f"(tolerance {self.tolerance_m:.0f} m): set its home there (PX4 "
                              "SITL: PX4_HOME_LAT, PX4_HOME_LON) or move the plane")  # fmt: skip


async def take_off(
    ap: Autopilot, clock: Clock, mission_alt_m: float, stopping: Callable[[], bool],
    timeouts: TakeoffTimeouts | None = None, failsafe: Failsafe | None = None,
    start: StartPoint | None = None,
) -> bool:  # fmt: skip
    """Arm and take off, or take over a plane already flying; returns whether this agent
    armed it (then it must bring it home). Back once the plane is past ``OFFBOARD_FROM_M``.
    ``failsafe`` is set on the autopilot first (``set_failsafe``); a plane on the ground
    must be at its ``start`` point (``StartPoint.check``)."""
    timeouts = timeouts or TakeoffTimeouts()
    st = ap.status
    await wait_until("position", lambda: st.pose is not None, timeouts.position_s, clock, stopping)
    with contextlib.suppress(FlightError):  # no report: on the ground; arming will tell
        await wait_until("in-air report", lambda: st.in_air is not None, timeouts.in_air_s,
                         clock, stopping)  # fmt: skip
    if start is not None and not st.in_air and st.pose is not None:
        start.check(st.pose)
    await set_failsafe(ap, failsafe)
    if st.in_air:
        # an agent (re)started while its plane flies: take over, no arming or takeoff
        log.warning("the plane is already in the air: taking over")
        await ap.trim_telemetry()
        return True
    await wait_until("armable", lambda: bool(st.armable), timeouts.armable_s, clock, stopping)
    await ap.trim_telemetry()
    takeoff_alt = min(TAKEOFF_ALT_M, mission_alt_m)
    try:
        await ap.arm()
        await ap.takeoff(takeoff_alt)
    except AutopilotError as err:
        raise FlightError(f"takeoff refused: {err}") from None
    log.info("taking off to %.0f m", takeoff_alt)
    climbed = min(OFFBOARD_FROM_M, takeoff_alt - 3)
    await wait_until(
        "climb-out", lambda: ap.status.pose is not None and ap.status.pose.alt_m > climbed,
        timeouts.climb_out_s, clock, stopping,
    )  # fmt: skip
    return True


AIRFRAME_PARAMS = ("FW_AIRSPD_STALL", "FW_AIRSPD_MIN", "FW_AIRSPD_TRIM", "FW_AIRSPD_MAX",
                   "FW_THR_TRIM")  # fmt: skip


async def airframe_limits(ap: Autopilot, limits: PlaneParams) -> PlaneParams:
    """The mission's plane limits with the autopilot's airspeeds (``PlaneParams.
    with_airframe``; a parameter it lacks keeps the mission's value): the formation flies
    the airframe's speeds, not the mission file's. ``FlightError`` with one line when they
    are inconsistent."""
    params = await ap.read_params(AIRFRAME_PARAMS)
    try:
        out = limits.with_airframe(params)
    except ValueError as err:
        raise FlightError(f"the autopilot's {err}") from None
    missing = [k for k, v in params.items() if v is None]
    log.info("airframe: stall %.1f, min %.1f, max %.1f m/s (formation from %.1f, thrust %.2f "
             "there)%s", out.v_stall_m_s, out.airframe_min_m_s, out.v_max_m_s, out.v_min_m_s,
             out.thrust_at_v_min,
             f"; the mission's value for {', '.join(missing)}" if missing else "")  # fmt: skip
    return out


class LinkWatch:
    """Whether the autopilot link is up: a position younger than ``LINK_TIMEOUT_S``.
    Logs each loss and each return once."""

    def __init__(self, ap: Autopilot, timeout_s: float = LINK_TIMEOUT_S) -> None:
        self.ap, self.timeout_s = ap, timeout_s
        self.lost_at: float | None = None  #: wall time the link was lost, while it is
        self.losses = 0

    def ok(self) -> bool:
        now = self.ap.wall_time()
        st = self.ap.status
        up = now - st.pose_wall_s < self.timeout_s
        if not up and self.lost_at is None:
            self.lost_at = now
            self.losses += 1
            log.warning("autopilot link lost: brain paused (the autopilot's failsafe flies)")
        elif up and self.lost_at is not None:
            log.warning("autopilot link back after %.1f s: resuming, offboard again",
                        now - self.lost_at)  # fmt: skip
            self.lost_at = None
        return up


class OffboardKeeper:
    """Asks for offboard again when the plane has been out of it ``OFFBOARD_RETRY_S``
    (setpoint loss, a link drop); each request is logged."""

    def __init__(self, ap: Autopilot, clock: Clock, retry_s: float = OFFBOARD_RETRY_S) -> None:
        self.ap, self.clock, self.retry_s = ap, clock, retry_s
        self._left_at: float | None = None
        self.requests = 0

    @property
    def in_offboard(self) -> bool:
        return self.ap.status.mode == OFFBOARD

    async def keep(self) -> None:
        mode = self.ap.status.mode
        if mode is None or mode == OFFBOARD:
            self._left_at = None
            return
        now = self.clock.now()
        if self._left_at is None:
            self._left_at = now
        if now - self._left_at > self.retry_s:
            log.warning("autopilot left offboard (%s), asking again", mode)
            self._left_at = now
            self.requests += 1
            await self.ap.resume_offboard()


class Takeover:
    """Whether someone else has the plane: it left offboard while the agent's setpoints
    were flowing, so not for their loss -- a ground station's command (RTL, Hold, Land), an
    RC pilot, or the autopilot's own failsafe (battery, geofence). Those take precedence
    over the formation: the agent stops commanding the plane, asks for offboard no more and
    relaunches nothing, and its states say mode "operator" (its peers re-spread without it
    and still avoid it) until the plane is put back in offboard. A plane that left offboard
    because the setpoints stopped (the agent stalled, the link dropped) is the autopilot's
    offboard-loss action, which ``OffboardKeeper`` undoes; one found disarmed on the ground
    rebooted (``Relaunch``).

    "Flowing": the agent has flown in offboard, and over the last ``loss_s`` + 1 wall
    seconds neither its setpoints nor the autopilot's positions paused for half of
    ``loss_s`` (the autopilot's ``COM_OF_LOSS_T`` in wall seconds): a link that dropped
    for a second, too briefly for ``LinkWatch``, may have let the autopilot act on its own.
    """

    def __init__(self, ap: Autopilot, loss_s: float) -> None:
        self.ap, self.gap_s, self.doubt_s = ap, 0.5 * loss_s, loss_s + 1.0
        self.active = False
        self.by: str | None = None  #: the mode the plane was taken into
        self.takeovers = 0
        self._setpoint_wall: float | None = None
        self._doubt_until = -math.inf

    def setpoint_sent(self) -> None:
        self._setpoint_wall = self.ap.wall_time()

    def _flowing(self) -> bool:
        if self._setpoint_wall is None:
            return False
        now = self.ap.wall_time()
        pause = max(now - self._setpoint_wall, now - self.ap.status.pose_wall_s)
        if pause > self.gap_s:
            self._doubt_until = now + self.doubt_s
        return now >= self._doubt_until

    def taken(self) -> bool:
        """Whether the agent must leave the plane alone now (checked every control step)."""
        mode = self.ap.status.mode
        if self.active:
            if mode == OFFBOARD:
                log.warning("the plane is back in offboard: rejoining the formation")
                self.active, self.by, self._setpoint_wall = False, None, None
            return self.active
        flowing = self._flowing()
        st = self.ap.status
        flying = st.in_air is not False and st.armed is not False  # not a rebooted autopilot
        if mode is not None and mode != OFFBOARD and flowing and flying:
            self.active, self.by = True, mode
            self.takeovers += 1
            log.warning("the plane was put in %s while fmon's setpoints flowed (a ground "
                        "station, a pilot or the autopilot's own failsafe): fmon stops "
                        "commanding it, out of the formation", mode)  # fmt: skip
        return self.active


class Relaunch:
    """Takes off again a plane found on the ground mid-mission: its autopilot rebooted (a
    power cycle, an emulator restart) or it landed (a battery RTL, a pilot). ``watch``, every
    control step, says whether the brain must wait: from the first "on the ground" report
    until the relaunch is through ``launch`` (the takeoff sequence again: failsafe, arming,
    climb-out, offboard). A relaunch that fails (not armable: a flat battery) is logged and
    tried again, at most ``RELAUNCH_LIMIT`` times; then the plane stays on the ground. While
    it waits, ``mode`` is what the UAV's states say: "ground", then "takeoff"."""

    def __init__(
        self, ap: Autopilot, clock: Clock, launch: Callable[[], Awaitable[None]],
        limit: int = RELAUNCH_LIMIT,
    ) -> None:  # fmt: skip
        self.ap, self.clock, self.launch, self.limit = ap, clock, launch, limit
        self.task: asyncio.Task | None = None
        self.attempts = 0
        self.done = 0  #: relaunches that took the plane back into offboard
        self._ground_since: float | None = None

    @property
    def mode(self) -> str:
        return "ground" if self.ap.status.in_air is False else "takeoff"

    def watch(self) -> bool:
        """Whether the plane is on the ground or being relaunched (the brain waits)."""
        if self.task is not None:
            if not self.task.done():
                return True
            self._finished(self.task)
            self.task = None
        if self.ap.status.in_air is not False:
            self._ground_since = None
            return False
        now = self.clock.now()
        if self._ground_since is None:
            self._ground_since = now
            log.warning("the plane is on the ground (its autopilot rebooted or it landed): "
                        "formation paused")  # fmt: skip
        if now - self._ground_since >= GROUNDED_S and self.attempts < self.limit:
            self.attempts += 1
            log.warning("relaunching (%d of %d)", self.attempts, self.limit)
            self.task = asyncio.create_task(self.launch(), name="relaunch")
        return True

    def _finished(self, task: asyncio.Task) -> None:
        err = None if task.cancelled() else task.exception()
        self._ground_since = None
        if err is None:
            self.done += 1
            log.warning("relaunched: back in the formation")
        elif isinstance(err, FlightStopped):
            pass
        elif isinstance(err, (FlightError, AutopilotError)):
            left = self.limit - self.attempts
            then = f"{left} more tries" if left else "the plane stays on the ground"
            log.warning("relaunch failed: %s (%s)", err, then)
        else:
            raise err

    async def close(self) -> None:
        if self.task is not None:
            self.task.cancel()
            with contextlib.suppress(asyncio.CancelledError, FlightStopped, FlightError,
                                     AutopilotError):  # fmt: skip
                await self.task
            self.task = None
