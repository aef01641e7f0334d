"""In-memory stand-ins for the ports, for in-process tests of the agent's wiring.

``ManualClock`` is mission time that moves only when its sleepers sleep: to the earliest
wake-up at once, so a test of a 120 s time-out takes no wall time, and concurrent tasks (the
agent's takeoff and its announcements) wake in the order of their times.
``FakeAutopilot`` is a plane that does what PX4 does at the level the agent sees it:
arming only when armable, a takeoff that climbs, TAKEOFF mode until offboard, offboard
refused a set number of times, and knobs to lose offboard or the link.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

from fmon.core.brain import Pose
from fmon.core.guidance import AttitudeCommand
from fmon.ports.protocols import OFFBOARD, AutopilotError, AutopilotStatus


@dataclass
class ManualClock:
    """The ``Clock`` port for tests: sleeping advances mission time, no wall time passes.
    Each sleeper waits for its wake-up; while it waits, and no sleeper woken before has run
    yet, it wakes the earliest (maybe itself), moving the time to that one's wake-up."""

    t: float = 0.0
    time_scale: float = 1.0
    _sleepers: list[tuple[float, int, asyncio.Future[None]]] = field(default_factory=list)
    _order: itertools.count = field(default_factory=itertools.count)
    _woken: int = 0  #: sleepers woken that have not run yet

    def now(self) -> float:
        return self.t

    async def sleep(self, mission_s: float) -> None:
        woken = asyncio.get_running_loop().create_future()
        heapq.heappush(self._sleepers, (self.t + max(0.0, mission_s), next(self._order), woken))
        try:
            await asyncio.sleep(0)  # let the other tasks run (and sleep)
            while not woken.done():
                if not self._woken and self._sleepers:
                    wake, _, first = heapq.heappop(self._sleepers)
                    if not first.done():  # (a cancelled sleeper's is)
                        self.t = max(self.t, wake)
                        first.set_result(None)
                        self._woken += 1
                await asyncio.sleep(0)
        finally:
            if woken.done() and not woken.cancelled():
                self._woken -= 1
            else:
                woken.cancel()  # cancelled while asleep: skipped when its turn comes


@dataclass
class FakeAutopilot:
    """The ``Autopilot`` port in memory, on a ``ManualClock``.

    ``climb_m_s`` of mission time after ``takeoff``; ``refuse_offboard`` offboard requests are
    refused first; ``in_air`` True starts it flying (an agent restarted mid-flight).
    """

    clock: ManualClock
    home: Pose = field(default_factory=lambda: Pose(0.0, 0.0, 0.0, 0.0, 0.0))
    armable: bool = True
    in_air: bool = False
    climb_m_s: float = 3.0
    refuse_offboard: int = 0
    refuse_arm: bool = False
    #: parameters it holds (``configure`` writes them), and those it refuses to change
    params: dict[str, int | float] = field(default_factory=dict)
    refuse_params: frozenset[str] = frozenset()
    #: (mission time, action): each action runs once, when the status is first read at or
    #: after its time (a test's script of faults)
    script: list[tuple[float, Callable[[FakeAutopilot], None]]] = field(default_factory=list)
    setpoints: list[AttitudeCommand] = field(default_factory=list)
    log: list[str] = field(default_factory=list)  #: the commands received, in order
    _status: AutopilotStatus = field(init=False)
    _takeoff_at: float | None = field(default=None, init=False)
    _takeoff_alt_m: float = field(default=0.0, init=False)
    _silent: bool = field(default=False, init=False)

    def __post_init__(self) -> None:
        alt = 50.0 if self.in_air else 0.0
        self._status = AutopilotStatus(
            pose=self.home._replace(alt_m=alt), mode="HOLD", armed=self.in_air,
            in_air=self.in_air, armable=self.armable, battery_pct=100.0,
        )  # fmt: skip

    # -- what the port promises ---------------------------------------------------------
    @property
    def status(self) -> AutopilotStatus:
        now = self.clock.now()
        while self.script and self.script[0][0] <= now:
            self.script.pop(0)[1](self)
        s = self._status
        if not self._silent:
            s.pose_wall_s = self.wall_time()
            if self._takeoff_at is not None and s.pose is not None:
                climbed = (self.clock.now() - self._takeoff_at) * self.climb_m_s
                s.pose = s.pose._replace(alt_m=min(self._takeoff_alt_m, climbed))
        return s

    def wall_time(self) -> float:
        return self.clock.now() / self.clock.time_scale

    async def configure(self, params: dict[str, int | float]) -> None:
        for name, value in params.items():
            self.log.append(f"param {name} {value:g}")
            if name in self.refuse_params:
                raise AutopilotError(f"parameter {name} = {value}: DOES_NOT_EXIST")
            self.params[name] = value

    async def read_params(self, names: tuple[str, ...]) -> dict[str, float | None]:
        return {name: None if name not in self.params else float(self.params[name])
                for name in names}  # fmt: skip

    async def arm(self) -> None:
        self.log.append("arm")
        if self.refuse_arm or not self._status.armable:
            raise AutopilotError("arm refused: DENIED")
        self._status.armed = True

    async def takeoff(self, alt_m: float) -> None:
        self.log.append(f"takeoff {alt_m:g}")
        if not self._status.armed:
            raise AutopilotError("takeoff refused: COMMAND_DENIED")
        self._takeoff_at, self._takeoff_alt_m = self.clock.now(), alt_m
        self._status.mode, self._status.in_air = "TAKEOFF", True

    async def start_offboard(self) -> None:
        for _ in range(5):
            if await self.resume_offboard():
                return
        raise AutopilotError("the autopilot refuses offboard")

    async def resume_offboard(self) -> bool:
        self.log.append("offboard")
        if self.refuse_offboard > 0:
            self.refuse_offboard -= 1
            return False
        self._status.mode = OFFBOARD
        self._takeoff_at = None  # the agent flies it now
        return True

    async def set_attitude(self, command: AttitudeCommand) -> None:
        self.setpoints.append(command)

    async def trim_telemetry(self) -> None:
        self.log.append("trim")

    async def land_safely(self) -> None:
        self.log.append("rtl")
        self._status.mode = "RETURN_TO_LAUNCH"

    # -- knobs for tests ----------------------------------------------------------------
    def leave_offboard(self, mode: str = "HOLD") -> None:
        """What PX4 does on setpoint loss or when a pilot takes over."""
        self._status.mode = mode

    def lose_link(self) -> None:
        """No telemetry and no heartbeat any more."""
        self._silent, self._status.connected = True, False

    def restore_link(self) -> None:
        self._silent, self._status.connected = False, True

    def miss_heartbeats(self) -> None:
        """The link's heartbeat judgement says lost while telemetry still flows (a lossy
        radio: a few 1 Hz heartbeats missed, the 10 Hz positions keep coming)."""
        self._status.connected = False

    def reboot(self) -> None:
        """The autopilot restarted (power cycle, emulator restart): on the ground at home,
        disarmed, in Hold, its parameters back to their defaults."""
        self._status.pose = self.home._replace(alt_m=0.0)
        self._status.mode, self._status.armed, self._status.in_air = "HOLD", False, False
        self._takeoff_at = None
        self.params.clear()

    def hold_at(self, alt_m: float) -> None:
        """Stop a takeoff's climb at ``alt_m``: the climb-out never completes."""
        self._takeoff_alt_m = alt_m
