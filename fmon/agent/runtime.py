"""``fmon agent``: the asyncio process beside one aircraft (DESIGN.md, runtime rules).

One ``asyncio.TaskGroup`` of named loops around the SAME ``Brain`` the offline engine runs:

- ``telemetry``: MAVSDK position / velocity / flight mode -> the latest ``Pose``;
- ``mesh``: Zenoh samples (handed over by ``call_soon_threadsafe``) -> decoded, validated
  peer fire deltas, neighbour states and this UAV's camera frames; bad payloads are logged
  rejections;
- ``brain``: takeoff, then every control period: ``Brain.step`` -> ``offboard.set_attitude``
  (roll, pitch, thrust), fire deltas on change, state at ``state_hz``, a map snapshot
  every ``MAP_PERIOD_S``. If the autopilot drops out of offboard (setpoint loss, a pilot),
  the loop logs it and asks for offboard again.

Mission time is ``(unix time - start_unix_s) * time_scale`` from the ground base's
announcement, so an agent flying a ``--speed K`` simplane runs its loops K times faster.
The mission's end, Ctrl-C or SIGTERM: offboard stop, RTL, exit 0. Every wait on the network
has a time-out that ends in one clear line (``AgentError``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import os
import resource
import signal
import sys
import time
from dataclasses import dataclass

import msgspec
import numpy as np
from mavsdk.asyncio.plugins.action import ActionError
from mavsdk.asyncio.plugins.offboard import Attitude, OffboardError
from mavsdk.asyncio.plugins.telemetry import FlightMode

from fmon.agent.loop_stats import GcWatch, PeriodStats, settle_memory
from fmon.core import messages
from fmon.core.brain import MAP_PERIOD_S, Brain, Observation, Pose
from fmon.core.geo import heading_deg_to_yaw, yaw_to_heading_deg
from fmon.mission import Mission
from fmon.ports.mavsdk_autopilot import AutopilotError, AutopilotLink, first
from fmon.ports.zenoh_mesh import Mesh, MeshError, kind_of, wait_for_mission

log = logging.getLogger("fmon.agent")

TAKEOFF_ALT_M = 40.0  #: PX4's default; the brain climbs on to the mission altitude
#: Offboard from here: safely airborne and still in the wings-level climb-out, BEFORE PX4's
#: takeoff loiter. Planes launched side by side from one base would otherwise circle their
#: own launch points with overlapping loiter circles and no avoidance (a collision at 3.7 m,
#: mission t 14 s, was seen in fmon sim --full); in offboard the brain's avoidance has them.
OFFBOARD_FROM_M = 10.0
OFFBOARD_RETRY_S = 2.0
#: No position from the autopilot for this long (wall s) or MAVSDK's heartbeat loss: the
#: link is lost. The brain then pauses (no setpoints: PX4 falls back to Hold by itself) and
#: the agent waits for the link; when it is back the offboard re-entry below resumes control.
LINK_TIMEOUT_S = 1.5


class AgentError(RuntimeError):
    """The agent cannot fly; one line for the user."""


@dataclass(frozen=True, slots=True)
class AgentOptions:
    uav: int
    mission_id: str
    autopilot_url: str
    zenoh_connect: tuple[str, ...] = ()
    zenoh_listen: tuple[str, ...] = ()
    mission_timeout_s: float = 30.0
    autopilot_timeout_s: float = 20.0
    stats_path: str | None = None


async def fetch_mission(
    mesh: Mesh, timeout_s: float, stop: asyncio.Event
) -> tuple[messages.MissionAnnounce, Mission]:
    """The ground base's announcement (``wait_for_mission`` off the event loop)."""
    try:
        return await asyncio.to_thread(wait_for_mission, mesh, timeout_s, stop.is_set)
    except MeshError as err:
        raise AgentError(str(err)) from None


class Agent:
    """One aircraft's process state: brain, autopilot plugins, mesh, latest inputs."""

    def __init__(
        self, opts: AgentOptions, announce: messages.MissionAnnounce, m: Mission, mesh: Mesh,
        link: AutopilotLink, stop: asyncio.Event,
    ) -> None:  # fmt: skip
        self.stop = stop
        self.opts, self.announce, self.m, self.mesh = opts, announce, m, mesh
        self.uav = opts.uav
        self.link = link
        self.connected = True
        self.pose_at = -math.inf  #: monotonic time of the latest position
        self.link_lost_at: float | None = None
        self.tel, self.act, self.off = link.telemetry, link.action, link.offboard
        self.cfg = m.brain_config(announce.uavs)
        self.fire0 = messages.unpack_map(announce.fire_bits, m.grid.shape)
        self.brain: Brain | None = None
        self.pose: Pose | None = None
        self.mode: FlightMode | None = None
        self.inbox: asyncio.Queue[tuple[str, bytes]] = asyncio.Queue()
        self.fire_deltas: list[messages.FireDelta] = []
        self.states: list[messages.UavState] = []
        self.snapshots: list[messages.MapSnapshot] = []
        self.sense: messages.Sense | None = None
        self.heat_c = 20.0
        self.stats = PeriodStats()
        self.gc = GcWatch()
        self.rejected = 0
        self.armed = False  #: armed by this agent: land safely on the way out

    def mission_time(self) -> float:
        return (time.time() - self.announce.start_unix_s) * self.announce.time_scale

    # -- loops ------------------------------------------------------------------------
    async def telemetry_loop(self) -> None:
        origin = self.m.origin
        speed, course = 0.0, 0.0
        heading: float | None = None

        async def velocity() -> None:
            nonlocal speed, course
            async for v in self.tel.subscribe_velocity_ned():
                speed = math.hypot(v.north_m_s, v.east_m_s)
                if speed > 2.0:
                    course = math.atan2(v.north_m_s, v.east_m_s)

        async def attitude() -> None:
            nonlocal heading
            async for a in self.tel.subscribe_attitude_euler():
                heading = heading_deg_to_yaw(a.yaw_deg)
                if speed > 2.0:
                    return  # flying: the course from the velocity is the yaw (no wind)

        async def mode() -> None:
            async for fm in self.tel.subscribe_flight_mode():
                self.mode = fm

        async def position() -> None:
            async for p in self.tel.subscribe_position():
                east, north = origin.to_local(p.latitude_deg, p.longitude_deg)
                yaw = course if speed > 2.0 or heading is None else heading
                self.pose = Pose(east, north, p.relative_altitude_m, yaw, speed)
                self.pose_at = time.monotonic()

        async def connection() -> None:
            async for connected in self.link.system.is_connected_state():
                self.connected = connected

        async with asyncio.TaskGroup() as tg:
            for loop in (velocity, attitude, mode, position, connection):
                tg.create_task(loop(), name=f"telemetry-{loop.__name__}")

    async def mesh_loop(self) -> None:
        own_sense = f"/sense/{self.uav}"
        while True:
            k, payload = await self.inbox.get()
            kind = kind_of(k)
            try:
                if kind == "fire":
                    delta = messages.decode(payload, messages.FireDelta)
                    if delta.uav != self.uav:
                        self.fire_deltas.append(delta)
                elif kind == "state":
                    state = messages.decode(payload, messages.UavState)
                    if state.uav != self.uav:
                        self.states.append(state)
                elif kind == "map":
                    snap = messages.decode(payload, messages.MapSnapshot)
                    if snap.uav != self.uav:
                        self.snapshots.append(snap)
                elif kind == "sense" and k.endswith(own_sense):
                    self.sense = messages.decode(payload, messages.Sense)
                    self.heat_c = self.sense.heat_c
            except messages.MessageError as err:
                self.rejected += 1
                if self.rejected <= 10 or self.rejected % 100 == 0:
                    log.warning("uav %d: rejected %s (%d so far): %s", self.uav, k,
                                self.rejected, err)  # fmt: skip

    async def _wait(self, what: str, timeout_s: float, predicate) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if self.stop.is_set():
                raise asyncio.CancelledError
            if time.monotonic() > deadline:
                raise AgentError(f"uav {self.uav}: {what} not reached within {timeout_s:g} s")
            await asyncio.sleep(0.05)

    async def take_off(self) -> None:
        scale = self.announce.time_scale
        await self._wait("position", 30, lambda: self.pose is not None)
        if await first(self.tel.subscribe_in_air, 5.0 / scale):
            # an agent (re)started while its plane flies: take over, no arming or takeoff
            log.warning("uav %d: the plane is already in the air: taking over", self.uav)
            self.armed = True
            await self.link.trim_telemetry()
            return
        health = await first(self.tel.subscribe_health, 60, lambda h: h.is_armable)
        if health is None:
            raise AgentError(f"uav {self.uav}: autopilot not armable within 60 s")
        await self.link.trim_telemetry()
        takeoff_alt = min(TAKEOFF_ALT_M, self.m.uav.alt_m)
        try:
            await self.act.set_takeoff_altitude(takeoff_alt)
            await self.act.arm()
            self.armed = True
            await self.act.takeoff()
        except ActionError as err:
            raise AgentError(f"uav {self.uav}: takeoff refused: {err.result.name}") from None
        log.info("uav %d: taking off to %.0f m", self.uav, takeoff_alt)
        climbed = min(OFFBOARD_FROM_M, takeoff_alt - 3)
        await self._wait(
            "climb-out", 120 / scale,
            lambda: self.pose is not None and self.pose.alt_m > climbed,
        )  # fmt: skip

    async def brain_loop(self) -> None:
        m, g = self.m, self.m.guidance
        scale = self.announce.time_scale
        await self.take_off()
        assert self.pose is not None
        self.brain = Brain(self.uav, self.cfg, self.fire0, self.pose)
        settle_memory()
        self.gc.pauses.clear()  # report the collections of the flight, not of start-up
        await self.link.start_offboard()
        period = 1.0 / (g.control_hz * scale)
        state_every = max(1, round(g.control_hz / g.state_hz))
        next_map_t = self.mission_time() + MAP_PERIOD_S
        loop = asyncio.get_running_loop()
        wake = loop.time()
        left_offboard_at: float | None = None
        k = 0
        while not self.stop.is_set():
            started = loop.time()
            self.stats.tick(started, wake)
            t = self.mission_time()
            if t >= m.mission.duration_s:
                log.info("uav %d: mission over (t = %.0f s)", self.uav, t)
                break
            if not self._link_ok():
                wake = loop.time() + period
                await asyncio.sleep(period)
                continue
            await self._control_step(t, k, state_every)
            if t >= next_map_t:
                next_map_t = t + MAP_PERIOD_S
                self._publish_map(t)
            if self.mode is not None and self.mode != FlightMode.OFFBOARD:
                now = time.monotonic()
                left_offboard_at = left_offboard_at or now
                if now - left_offboard_at > OFFBOARD_RETRY_S / scale:
                    log.warning("uav %d: autopilot left offboard (%s), asking again",
                                self.uav, self.mode.name)  # fmt: skip
                    left_offboard_at = now
                    with contextlib.suppress(OffboardError):
                        await self.off.start()
            else:
                left_offboard_at = None
            k += 1
            wake += period
            now = loop.time()
            self.stats.work.append(now - started)
            if wake < now:  # overran: start the next period from now
                self.stats.overruns += 1
                wake = now
            await asyncio.sleep(wake - now)

    def _link_ok(self) -> bool:
        """Whether the autopilot link is up; logs each loss and each return."""
        now = time.monotonic()
        ok = self.connected and now - self.pose_at < LINK_TIMEOUT_S
        if not ok and self.link_lost_at is None:
            self.link_lost_at = now
            log.warning("uav %d: autopilot link lost: brain paused (PX4 holds by itself)",
                        self.uav)  # fmt: skip
        elif ok and self.link_lost_at is not None:
            log.warning("uav %d: autopilot link back after %.1f s: resuming, offboard again",
                        self.uav, now - self.link_lost_at)  # fmt: skip
            self.link_lost_at = None
        return ok

    async def _control_step(self, t: float, k: int, state_every: int) -> None:
        assert self.brain is not None
        assert self.pose is not None
        pose = self.pose
        obs = Observation(t=t, pose=pose, heat_c=self.heat_c)
        obs.fire_deltas, self.fire_deltas = self.fire_deltas, []
        obs.states, self.states = self.states, []
        obs.snapshots, self.snapshots = self.snapshots, []
        if self.sense is not None:
            obs.seen_ids = np.asarray(self.sense.ids, dtype=np.int64)
            obs.seen_on_fire = np.isin(obs.seen_ids, np.asarray(self.sense.fire, dtype=np.int64))
            self.sense = None
        out = self.brain.step(obs)
        c = out.command
        await self.off.set_attitude(Attitude(
            math.degrees(c.roll_rad), math.degrees(c.pitch_rad),
            yaw_to_heading_deg(c.yaw_rad), c.thrust,
        ))  # fmt: skip
        if out.fire_delta is not None:
            self.mesh.put(messages.encode(out.fire_delta), "fire", self.uav)
        if k % state_every == 0:
            state = msgspec.structs.replace(
                self.brain.state(t, pose), thrust=c.thrust, conflicts=list(out.conflicts),
                mode="formation" if self.mode == FlightMode.OFFBOARD else "autopilot",
            )  # fmt: skip
            self.mesh.put(messages.encode(state), "state", self.uav)

    def _publish_map(self, t: float) -> None:
        assert self.brain is not None
        self.mesh.put(messages.encode(self.brain.snapshot(t)), "map", self.uav)

    def report(self) -> dict[str, object]:
        usage = resource.getrusage(resource.RUSAGE_SELF)
        nominal = 1.0 / (self.m.guidance.control_hz * self.announce.time_scale)
        return {
            "uav": self.uav, "control": self.stats.summary(nominal), "gc": self.gc.summary(),
            "cpu_s": round(usage.ru_utime + usage.ru_stime, 3), "rejected": self.rejected,
        }  # fmt: skip


def _first_error(group: BaseExceptionGroup, uav: int) -> AgentError | None:
    """The first AgentError (or AutopilotError, as one) among a TaskGroup's failures."""
    found = group.subgroup((AgentError, AutopilotError))
    if found is None:
        return None
    err: BaseException = found
    while isinstance(err, BaseExceptionGroup):
        err = err.exceptions[0]
    return err if isinstance(err, AgentError) else AgentError(f"uav {uav}: {err}")


async def run(opts: AgentOptions) -> dict[str, object]:
    """Fly one aircraft until the mission ends, Ctrl-C or SIGTERM; returns the run report."""
    loop = asyncio.get_running_loop()
    # MAVSDK and Zenoh call back on their own threads; a short GIL switch interval lets the
    # control loop wake on time when they are busy (measured: benchmarks/stack_latency.py).
    sys.setswitchinterval(0.001)
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    async with contextlib.AsyncExitStack() as stack:
        try:
            mesh = stack.enter_context(Mesh(opts.mission_id, opts.zenoh_connect, opts.zenoh_listen))
        except MeshError as err:
            raise AgentError(f"uav {opts.uav}: {err}") from None
        announce, m = await fetch_mission(mesh, opts.mission_timeout_s, stop)
        if not 0 <= opts.uav < announce.uavs:
            raise AgentError(f"--uav {opts.uav}: mission {opts.mission_id!r} has "
                             f"UAVs 0..{announce.uavs - 1}")  # fmt: skip
        log.info("uav %d: mission %s (%s), %d UAVs, time x%g", opts.uav, opts.mission_id,
                 m.name, announce.uavs, announce.time_scale)  # fmt: skip
        try:
            link = await stack.enter_async_context(
                AutopilotLink(opts.autopilot_url, opts.autopilot_timeout_s)
            )
        except AutopilotError as err:
            raise AgentError(f"uav {opts.uav}: {err}") from None
        agent = Agent(opts, announce, m, mesh, link, stop)
        for pattern in ("fire/*", "state/*", "map/*", f"sense/{opts.uav}"):
            mesh.subscribe_to_loop(pattern, loop, agent.inbox)
        try:
            async with asyncio.TaskGroup() as tg:
                side = [tg.create_task(agent.telemetry_loop(), name="telemetry"),
                        tg.create_task(agent.mesh_loop(), name="mesh")]  # fmt: skip
                brain = tg.create_task(agent.brain_loop(), name="brain")
                brain.add_done_callback(lambda _: [s.cancel() for s in side])
        except BaseExceptionGroup as group:
            error = _first_error(group, opts.uav)
            if error is not None:
                raise error from None
            raise
        finally:
            if agent.armed:
                await agent.link.land_safely()
        report = agent.report()
        agent.gc.close()
        log.info("uav %d: report %s", opts.uav, report)
        if opts.stats_path:
            with open(opts.stats_path, "w", encoding="utf-8") as f:
                f.write(msgspec.json.encode(report).decode() + os.linesep)
        return report
    raise AssertionError("unreachable")
