"""``fmon world``: the world sim for autopilots fmon does not emulate (PX4 SITL, real planes).

``fmon simplane --world`` reads its own planes' true poses. With PX4 SITL or real aircraft
there are no emulated planes: this world takes each UAV's pose from the states its agent
publishes (``state/<uav>``, through the admission gate like any receiver), and ticks the
same ``World`` with them: the true fire on the mission clock, each airborne UAV's camera
frame on ``sense/<uav>``, separations and ``truth``. A UAV counts as airborne while its
states keep coming (``STALE_S``) and it reports a camera-useful altitude. A real
aircraft's camera would replace the frames; the truth is then only as true as the states.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time

import numpy as np

from fmon.core import messages
from fmon.core.admission import Gate
from fmon.core.aircraft import PlaneStates
from fmon.mission import Mission
from fmon.ports.clock import WallClock
from fmon.ports.zenoh_mesh import Mesh, kind_of, uav_of
from fmon.simplane.world import MIN_CAMERA_ALT_M, World

log = logging.getLogger("fmon.world")

STALE_S = 3.0  #: wall seconds without a state after which a UAV is not flown by anyone here
TICK_S = 0.05  #: wall seconds between two ticks of the world
MAX_PENDING = 10_000


class StateWorld:
    """A ``World`` whose planes are the team's published states."""

    def __init__(self, announce: messages.MissionAnnounce, m: Mission, mesh: Mesh) -> None:
        n = announce.uavs
        self.world = World(announce, m, mesh)
        self.clock = WallClock(announce.start_unix_s, announce.time_scale)
        self.gate = Gate(m.admission(n))
        zeros = [np.zeros(n) for _ in range(5)]
        self.states = PlaneStates(*zeros)
        self.heard = np.full(n, -math.inf)  #: monotonic wall time of each UAV's last state
        self.malformed = 0
        self._pending: collections.deque[tuple[str, bytes]] = collections.deque(maxlen=MAX_PENDING)
        mesh.subscribe("state/*", lambda k, payload: self._pending.append((k, payload)))

    def take_states(self) -> None:
        """File the states that arrived since the last call (decoded, admitted)."""
        now, wall = self.clock.now(), time.monotonic()
        for _ in range(len(self._pending)):
            k, payload = self._pending.popleft()
            if kind_of(k) != "state":
                continue
            try:
                s = messages.decode(payload, messages.UavState)
            except messages.MessageError:
                self.malformed += 1
                continue
            if self.gate.admit("state", uav_of(k), s, now) is not None:
                continue
            i = s.uav
            st = self.states
            st.east_m[i], st.north_m[i], st.alt_m[i] = s.east_m, s.north_m, s.alt_m
            st.yaw_rad[i], st.speed_m_s[i] = s.yaw_rad, s.speed_m_s
            self.heard[i] = wall

    def airborne(self) -> list[bool]:
        fresh = time.monotonic() - self.heard < STALE_S
        return (fresh & (self.states.alt_m >= MIN_CAMERA_ALT_M)).tolist()

    def run(self, stop: threading.Event, end_s: float | None = None) -> None:
        """Tick until ``stop`` (or mission time ``end_s``)."""
        while not stop.is_set():
            if end_s is not None and self.clock.now() >= end_s:
                break
            self.take_states()
            self.world.tick(self.states, self.airborne())
            stop.wait(TICK_S)
        log.info("world: stopped (%s)", self.gate.summary())
