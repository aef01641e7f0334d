"""``fmon agent``: the process beside one aircraft, as wiring (docs/architecture.md).

``Agent`` flies the SAME ``Brain`` the offline engine runs, through the three ports: an
``Autopilot`` (MAVSDK), a ``Mesh`` (Zenoh) and a ``Clock`` (the mission clock of the ground
base's announcement). Its control loop, every ``dt`` of mission time: drain the mesh,
``Brain.step`` on the observation (``cadence.observe``), the attitude setpoint, the fire
delta on change, the state and the map snapshot when the cadence says so (the offline
engine's ``Cadence``), offboard re-entry if the plane left offboard. The procedures around
it (takeoff, link watch, offboard re-entry) live in ``agent/flight.py``.

``run`` builds the real ports: the mission's end, Ctrl-C or SIGTERM ends in offboard stop
and RTL, exit 0. Every wait on the network has a time-out that ends in one clear line
(``AgentError``).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import math
import os
import resource
import signal
import sys
from dataclasses import dataclass

import msgspec

from fmon.agent.flight import (
    FlightError,
    FlightStopped,
    LinkWatch,
    OffboardKeeper,
    Relaunch,
    StartPoint,
    TakeoffTimeouts,
    Takeover,
    airframe_limits,
    take_off,
)
from fmon.agent.loop_stats import GcWatch, PeriodStats, settle_memory
from fmon.core import messages
from fmon.core.admission import Gate
from fmon.core.brain import Brain
from fmon.core.cadence import observe
from fmon.core.failsafe import failsafe_of
from fmon.mission import Mission
from fmon.ports.clock import WallClock
from fmon.ports.credentials import Credentials
from fmon.ports.mavsdk_autopilot import AutopilotLink, MavsdkAutopilot
from fmon.ports.protocols import (
    OFFBOARD,
    Autopilot,
    AutopilotError,
    AutopilotStatus,
    Clock,
    Mesh,
)
from fmon.ports.zenoh_mesh import Mesh as ZenohSession
from fmon.ports.zenoh_mesh import MeshError, PeerMesh, wait_for_mission

log = logging.getLogger("fmon.agent")


class AgentError(RuntimeError):
    """The agent cannot fly; one line for the user."""


@dataclass(frozen=True, slots=True)
class AgentOptions:
    uav: int
    mission_id: str
    autopilot_url: str
    gcs_url: str | None = None  #: a ground station the autopilot link is forwarded to
    zenoh_connect: tuple[str, ...] = ()
    zenoh_listen: tuple[str, ...] = ()
    zenoh_mode: str = "peer"  #: "client": the team through one relay (``fmon relay``)
    mission_timeout_s: float = 30.0
    autopilot_timeout_s: float = 20.0
    stats_path: str | None = None
    credentials: Credentials | None = None  #: this UAV's bundle; None: an open mesh


class Agent:
    """One aircraft's flight: its brain between an autopilot, a mesh and a clock."""

    def __init__(
        self, uav: int, m: Mission, announce: messages.MissionAnnounce, ap: Autopilot,
        mesh: Mesh, clock: Clock, stopping: asyncio.Event,
    ) -> None:  # fmt: skip
        self.uav, self.m, self.ap, self.mesh, self.clock = uav, m, ap, mesh, clock
        self.stopping = stopping
        self.cfg = m.brain_config(announce.uavs)
        self.failsafe = failsafe_of(uav, m.failsafe_rules(announce.uavs))
        east, north, _ = m.start_line(announce.uavs)[uav]
        self.start = StartPoint(east, north, m.team.start_tolerance_m, f"UAV {uav} of {m.name}")
        self.cadence = m.cadence
        self.fire0 = messages.unpack_map(announce.fire_bits, m.grid.shape)
        self.brain: Brain | None = None
        self.link = LinkWatch(ap)
        self.offboard = OffboardKeeper(ap, clock)
        self.timeouts = TakeoffTimeouts.at_scale(clock.time_scale)
        self.relaunch = Relaunch(ap, clock, self._launch)
        self.takeover = Takeover(ap, m.failsafe.offboard_loss_s / clock.time_scale)  # wall s
        self.heat_c = 20.0
        self.stats = PeriodStats()
        self.gc = GcWatch()
        self.armed = False  #: armed (or taken over) by this agent: bring it home on the way out
        self.steps = 0
        self.reported_fire = False  #: this agent has sent its camera's first fire delta

    async def _take_off(self) -> bool:
        return await take_off(
            self.ap, self.clock, self.cfg.guidance.alt_m, self.stopping.is_set, self.timeouts,
            self.failsafe, self.start,
        )  # fmt: skip

    async def _launch(self) -> None:
        """The whole launch again (``Relaunch``): takeoff sequence, then offboard."""
        await self._take_off()
        await self.ap.start_offboard()

    async def fly(self) -> None:
        """Take off, then fly the formation until the mission ends or ``stopping``; a plane
        found on the ground on the way is relaunched (``Relaunch``).

        From arming, the plane's states go out (``_announce``: mode "takeoff" while its
        autopilot flies the climb-out and until offboard is on), so that a teammate already
        in offboard counts it as an obstacle. Silent until then, a plane still climbing out
        on its course was invisible to a neighbour's avoidance, and on a loaded machine
        whose offboard switch came seconds late a neighbour turned into it (the world sim
        saw two planes 20 m apart at 19 m)."""
        announcing = asyncio.create_task(self._announce())
        try:
            self.cfg = dataclasses.replace(
                self.cfg, limits=await airframe_limits(self.ap, self.cfg.limits)
            )
            self.armed = await self._take_off()
            pose = self.ap.status.pose
            assert pose is not None  # take_off waited for it
            # sequence numbers from the mission clock (ms), above the announcements': a
            # restarted agent is not taken for a replay of its earlier run by its peers
            self.brain = Brain(
                self.uav, self.cfg, self.fire0, pose, seq_start=int(self.clock.now() * 1e3)
            )
            settle_memory()
            self.gc.pauses.clear()  # report the collections of the flight, not of start-up
            await self.ap.start_offboard()
        except FlightStopped:
            return
        except (FlightError, AutopilotError) as err:
            raise AgentError(f"uav {self.uav}: {err}") from None
        finally:
            announcing.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await announcing
        try:
            await self._control_loop()
        finally:
            await self.relaunch.close()

    async def _announce(self) -> None:
        """The plane's states, mode "takeoff", at the state rate while it is armed or in the
        air and its autopilot flies it (``fly``): from its pose alone until the brain is
        made (its VA where it is, sequence numbers from the mission clock), then the
        brain's."""
        k = 0
        while True:
            k += 1
            st, t = self.ap.status, self.clock.now()
            flying = (st.armed or st.in_air) and st.pose is not None and t >= 0.0
            if self.brain is not None:
                self._publish_as(t, k, "takeoff")
            elif flying and self.cadence.state_due(k):
                p = st.pose
                self.mesh.publish(messages.UavState(
                    uav=self.uav, seq=int(t * 1e3), t=t, east_m=p.east_m, north_m=p.north_m,
                    alt_m=p.alt_m, yaw_rad=p.yaw_rad, speed_m_s=p.speed_m_s,
                    vel_east_m_s=p.speed_m_s * math.cos(p.yaw_rad),
                    vel_north_m_s=p.speed_m_s * math.sin(p.yaw_rad), va_east_m=p.east_m,
                    va_north_m=p.north_m, phase_rad=0.0, mode="takeoff", **reported(st),
                ))  # fmt: skip
            await self.clock.sleep(self.cadence.dt_s)

    async def _control_loop(self) -> None:
        clock, dt, scale = self.clock, self.cadence.dt_s, self.clock.time_scale
        wake = clock.now()
        k = 0
        while not self.stopping.is_set():
            started = clock.now()
            self.stats.tick(started / scale, wake / scale)
            if started >= self.m.mission.duration_s:
                log.info("uav %d: mission over (t = %.0f s)", self.uav, started)
                return
            k += 1
            if not self.link.ok():
                pass
            elif self.takeover.taken():  # before a relaunch: a plane landed by an operator
                self._publish_as(started, k, "operator")
            elif self.relaunch.watch():
                self._publish_as(started, k, self.relaunch.mode)
            else:
                await self._step(started, k)
                await self.offboard.keep()
            wake += dt
            now = clock.now()
            self.stats.work.append((now - started) / scale)
            if wake < now:  # overran: start the next period from now
                self.stats.overruns += 1
                wake = now
            await clock.sleep(wake - now)

    async def _step(self, t: float, k: int) -> None:
        assert self.brain is not None
        pose = self.ap.status.pose
        assert pose is not None
        inbox = self.mesh.drain()
        if inbox.sense is not None:
            self.heat_c = inbox.sense.heat_c
        obs = observe(t, pose, inbox, self.heat_c)
        obs.airspeed_m_s = self.ap.status.airspeed_m_s
        out = self.brain.step(obs)
        c = out.command
        await self.ap.set_attitude(c)
        self.takeover.setpoint_sent()
        self.steps += 1
        if out.fire_delta is not None:
            self.mesh.publish(out.fire_delta)
            if not self.reported_fire:  # the operator's sign that the camera works
                self.reported_fire = True
                d = out.fire_delta
                log.info("uav %d: first fire delta from the camera, %d cells on, %d off "
                         "(t = %.0f s)", self.uav, len(d.on), len(d.off), t)  # fmt: skip
        if self.cadence.state_due(k):
            st = self.ap.status
            mode = "formation" if st.mode == OFFBOARD else "autopilot"
            self.mesh.publish(msgspec.structs.replace(
                self.brain.state(t, pose), thrust=c.thrust, conflicts=list(out.conflicts),
                mode=mode, **reported(st),
            ))  # fmt: skip
        if self.cadence.map_due(k):
            self.mesh.publish(self.brain.snapshot(t))

    def _publish_as(self, t: float, k: int, mode: str) -> None:
        """A plane the agent does not command now: on the ground or climbing out again (mode
        "ground" or "takeoff": its VA waits where it was in the formation), or taken by
        someone else ("operator", ``Takeover``). Its states say so, with its position."""
        pose = self.ap.status.pose
        if self.brain is None or pose is None or not self.cadence.state_due(k):
            return
        self.mesh.publish(msgspec.structs.replace(
            self.brain.state(t, pose), mode=mode, thrust=0.0, **reported(self.ap.status),
        ))  # fmt: skip

    def report(
        self, rejected: int, refused: dict[str, int], noted: dict[str, int] | None = None
    ) -> dict[str, object]:
        """The run's figures: control period, GC, CPU, and what the mesh port turned away
        (``rejected`` in all, ``refused`` by the admission gate per cause, ``noted``:
        admitted but implausible)."""
        usage = resource.getrusage(resource.RUSAGE_SELF)
        nominal = self.cadence.dt_s / self.clock.time_scale
        return {
            "uav": self.uav, "control": self.stats.summary(nominal), "gc": self.gc.summary(),
            "cpu_s": round(usage.ru_utime + usage.ru_stime, 3), "rejected": rejected,
            "refused": refused, "noted": noted or {}, "link_losses": self.link.losses,
            "relaunches": self.relaunch.done, "takeovers": self.takeover.takeovers,
        }  # fmt: skip


def reported(st: AutopilotStatus) -> dict[str, float | None]:
    """The airspeed and battery an autopilot reports, in the range a state may carry."""

    def within(x: float | None, hi: float) -> float | None:
        return None if x is None or not math.isfinite(x) else min(max(x, 0.0), hi)

    return {"airspeed_m_s": within(st.airspeed_m_s, 500.0),
            "battery_pct": within(st.battery_pct, 100.0)}  # fmt: skip


async def fetch_mission(
    session: ZenohSession, timeout_s: float, stop: asyncio.Event
) -> tuple[messages.MissionAnnounce, Mission]:
    """The ground base's announcement (``wait_for_mission`` off the event loop)."""
    try:
        return await asyncio.to_thread(wait_for_mission, session, timeout_s, stop.is_set)
    except MeshError as err:
        raise AgentError(str(err)) from None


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
            session = stack.enter_context(
                ZenohSession(
                    opts.mission_id,
                    opts.zenoh_connect,
                    opts.zenoh_listen,
                    opts.credentials,
                    opts.zenoh_mode,
                )
            )
        except MeshError as err:
            raise AgentError(f"uav {opts.uav}: {err}") from None
        announce, m = await fetch_mission(session, opts.mission_timeout_s, stop)
        if not 0 <= opts.uav < announce.uavs:
            raise AgentError(f"--uav {opts.uav}: mission {opts.mission_id!r} has "
                             f"UAVs 0..{announce.uavs - 1}")  # fmt: skip
        if opts.credentials is not None and announce.uavs > opts.credentials.team:
            team = opts.credentials.team
            raise AgentError(f"uav {opts.uav}: the credentials are for a team of {team}, "
                             f"the mission has {announce.uavs}")  # fmt: skip
        log.info("uav %d: mission %s (%s), %d UAVs, time x%g", opts.uav, opts.mission_id,
                 m.name, announce.uavs, announce.time_scale)  # fmt: skip
        try:
            link = await stack.enter_async_context(
                # the aircraft's MAVLink system id is uav + 1 (PX4 SITL instance uav's)
                AutopilotLink(
                    opts.autopilot_url,
                    opts.autopilot_timeout_s,
                    opts.gcs_url,
                    system_id=opts.uav + 1,
                )
            )
        except AutopilotError as err:
            raise AgentError(f"uav {opts.uav}: {err}") from None
        ap = await stack.enter_async_context(MavsdkAutopilot(link, m.origin))
        clock = WallClock(announce.start_unix_s, announce.time_scale)
        peers = PeerMesh(session, opts.uav, Gate(m.admission(announce.uavs)), clock)
        agent = Agent(opts.uav, m, announce, ap, peers, clock, stop)
        try:
            await agent.fly()
        finally:
            if agent.takeover.active:  # someone else flies it: theirs to bring home
                log.warning("uav %d: the plane stays in %s, as it was put", opts.uav,
                            agent.takeover.by)  # fmt: skip
            elif agent.armed:
                await ap.land_safely()
        report = agent.report(peers.rejected, dict(peers.gate.refused), dict(peers.gate.noted))
        agent.gc.close()
        log.info("uav %d: report %s", opts.uav, report)
        if opts.stats_path:
            with open(opts.stats_path, "w", encoding="utf-8") as f:
                f.write(msgspec.json.encode(report).decode() + os.linesep)
        return report
    raise AssertionError("unreachable")
