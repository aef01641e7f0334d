"""The three ports of a flying UAV (docs/architecture.md): small protocols the agent is
written against, so the same wiring drives PX4 through MAVSDK over Zenoh on the wall clock,
or in-memory fakes in a test.

- ``Clock``: mission time. ``(unix time - start) * time_scale`` for a flight, a manual
  clock in tests (``fmon.ports.fakes.ManualClock``).
- ``Mesh``: one UAV's link to its team: publish its own messages, drain what the team sent.
  Zenoh (``fmon.ports.zenoh_mesh.PeerMesh``) or the offline engine's in-memory bus
  (``fmon.ports.memory_bus.MemoryBus.endpoint``).
- ``Autopilot``: the aircraft: its latest telemetry and the few commands the agent needs.
  MAVSDK to PX4 or simplane (``fmon.ports.mavsdk_autopilot.MavsdkAutopilot``), or
  ``fmon.ports.fakes.FakeAutopilot``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from fmon.core.brain import Pose
from fmon.core.cadence import Inbox
from fmon.core.guidance import AttitudeCommand
from fmon.core.messages import FireDelta, MapSnapshot, UavState

PeerMessage = FireDelta | UavState | MapSnapshot  #: what a UAV tells its team

OFFBOARD = "OFFBOARD"  #: the flight mode in which the agent flies the plane (PX4's name)


class Clock(Protocol):
    """Mission time, the same on every process of a mission."""

    @property
    def time_scale(self) -> float:
        """Mission seconds per wall second (``--speed``)."""
        ...

    def now(self) -> float:
        """Mission seconds since the mission's start."""
        ...

    async def sleep(self, mission_s: float) -> None:
        """Wait ``mission_s`` mission seconds."""
        ...


class Mesh(Protocol):
    """One UAV's view of the team's mesh."""

    def publish(self, msg: PeerMessage) -> None:
        """Send one of this UAV's messages to the team."""
        ...

    def drain(self) -> Inbox:
        """Everything the team sent this UAV since the last drain, decoded and validated;
        its own messages and rejected payloads left out."""
        ...


class AutopilotError(RuntimeError):
    """The autopilot cannot be reached or used; the message is one line for the user."""


@dataclass(slots=True)
class AutopilotStatus:
    """The latest of what an autopilot reports; None or -inf where nothing arrived yet."""

    pose: Pose | None = None  #: position, altitude above home, yaw (paper frame), speed
    pose_wall_s: float = -math.inf  #: monotonic wall time of the newest position
    mode: str | None = None  #: PX4's flight mode name ("OFFBOARD", "HOLD", "TAKEOFF"...)
    armed: bool | None = None
    in_air: bool | None = None
    armable: bool | None = None  #: the autopilot's pre-arm checks pass
    connected: bool = True  #: the link's own heartbeat judgement
    airspeed_m_s: float | None = None  #: the autopilot's airspeed (VFR_HUD)
    battery_pct: float | None = None  #: the battery's remaining charge, percent


class Autopilot(Protocol):
    """What the agent needs of the aircraft's autopilot."""

    @property
    def status(self) -> AutopilotStatus:
        """The latest telemetry (updated in the background)."""
        ...

    def wall_time(self) -> float:
        """Monotonic wall seconds, on the clock of ``status.pose_wall_s``."""
        ...

    async def configure(self, params: dict[str, int | float]) -> None:
        """Set the autopilot's parameters (ints: INT32, floats: REAL32) and read each back;
        ``AutopilotError`` naming the first that did not take."""
        ...

    async def read_params(self, names: tuple[str, ...]) -> dict[str, float | None]:
        """Each parameter's value, None where the autopilot has no such parameter."""
        ...

    async def arm(self) -> None: ...

    async def takeoff(self, alt_m: float) -> None:
        """The autopilot's own takeoff to ``alt_m`` above home."""
        ...

    async def start_offboard(self) -> None:
        """Offboard with a level setpoint, a few tries; ``AutopilotError`` if refused."""
        ...

    async def resume_offboard(self) -> bool:
        """Ask for offboard once more (the plane left it); whether it was accepted."""
        ...

    async def set_attitude(self, command: AttitudeCommand) -> None:
        """One attitude + thrust setpoint (paper frame; converted at the port)."""
        ...

    async def trim_telemetry(self) -> None:
        """Ask for less of what the agent does not read."""
        ...

    async def land_safely(self) -> None:
        """Offboard stop, then return to launch; never raises (the agent is ending)."""
        ...
