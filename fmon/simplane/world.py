"""The world sim of the distributed stack: the true fire and an ideal camera per UAV.

Runs inside ``fmon simplane --world`` beside the planes, so it sees their true poses. On the
mission clock of the ground base's announcement it advances the true fire
(``core.fire_spread``, ``fire_updates`` steps over the mission as the offline engine), publishes
each airborne UAV's camera frame on ``sense/<uav>`` at ``sense_hz`` (footprint of eq. 2-3 at
the plane's true pose, the detector's verdict, the thermometer), tracks true separations
(collision episodes: distance < 2 r_s), and publishes ``truth`` once a second for metrics.
The fire it starts from is grown from the mission seed exactly as the ground base grows
the first fire map; a digest mismatch is refused.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from fmon.core import fire_spread, messages, metrics, sensing
from fmon.core.aircraft import PlaneStates
from fmon.mission import Mission
from fmon.ports.zenoh_mesh import Mesh

log = logging.getLogger("fmon.world")

MIN_CAMERA_ALT_M = 10.0  #: below this the camera sees nothing useful (on the ground)
TRUTH_PERIOD_S = 1.0


class World:
    """The true fire and the cameras, ticked by the simplane loop."""

    def __init__(self, announce: messages.MissionAnnounce, m: Mission, mesh: Mesh) -> None:
        self.announce, self.m, self.mesh = announce, m, mesh
        self.fire = fire_spread.initial_fire(
            m.grid, m.fire_start, np.random.default_rng(announce.seed)
        )
        if messages.map_digest(self.fire.on_fire) != announce.digest:
            raise ValueError("the world's first fire differs from the ground base's")
        # the camera's compiled kernels now (the fire's compiled as it grew), not at the
        # first frame: a first compile takes seconds
        sensing.footprint_cells(m.grid, 0.0, 0.0, 0.0, 100.0)
        sensing.thermometer(m.grid, self.fire.burning, 0.0, 0.0, 300.0)
        self.fire_every = m.mission.duration_s / max(1, m.mission.fire_updates)
        self.next_fire = self.fire_every
        self.sense_period = 1.0 / m.guidance.sense_hz
        self.next_sense = 0.0
        self.next_truth = 0.0
        self.collisions = metrics.PairEpisodes()
        self.min_separation_m = math.inf
        # sequence numbers from the mission clock (ms), as the agents' own: a world sim
        # restarted mid-mission is not taken for a replay of its earlier run
        self.seq = max(0, int(self.mission_time() * 1e3))

    def mission_time(self) -> float:
        return (time.time() - self.announce.start_unix_s) * self.announce.time_scale

    def tick(self, states: PlaneStates, airborne: list[bool]) -> None:
        """Advance to the current mission time; publish what fell due."""
        m, t = self.m, self.mission_time()
        while t >= self.next_fire and self.fire.steps < m.mission.fire_updates:
            self.fire.step()
            self.next_fire += self.fire_every
        self._separation(t, states, airborne)
        if t >= self.next_sense:
            self.next_sense = max(self.next_sense + self.sense_period, t)
            for k, up in enumerate(airborne):
                if up and states.alt_m[k] >= MIN_CAMERA_ALT_M:
                    self._sense(t, k, states)
        if t >= self.next_truth:
            self.next_truth = max(self.next_truth + TRUTH_PERIOD_S, t)
            self.seq += 1
            truth = messages.Truth(
                uav=messages.WORLD, seq=self.seq, t=t, bits=messages.pack_map(self.fire.on_fire),
                fire_updates=self.fire.steps, collisions=self.collisions.count,
                min_separation_m=min(self.min_separation_m, 1e9),
            )  # fmt: skip
            self.mesh.put(messages.encode(truth), "truth")

    def _sense(self, t: float, k: int, s: PlaneStates) -> None:
        m = self.m
        e, n, alt, yaw = (float(s.east_m[k]), float(s.north_m[k]), float(s.alt_m[k]),
                          float(s.yaw_rad[k]))  # fmt: skip
        width = sensing.footprint_width_m(alt, m.uav.camera_hfov_rad)
        ids = sensing.footprint_cells(m.grid, e, n, yaw, width)
        on = sensing.detect(self.fire.on_fire, ids)
        heat = sensing.thermometer(m.grid, self.fire.burning, e, n, alt)
        self.seq += 1
        frame = messages.Sense(
            uav=k, seq=self.seq, t=t, ids=ids.tolist(), fire=ids[on].tolist(), heat_c=heat
        )
        self.mesh.put(messages.encode(frame), "sense", k)

    def _separation(self, t: float, s: PlaneStates, airborne: list[bool]) -> None:
        up = np.flatnonzero(airborne)
        if up.size < 2:
            return
        pos = np.column_stack([s.pos[up], s.alt_m[up]])  # in three dimensions, as the engine
        d = np.sqrt(((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1))
        d[np.diag_indices(up.size)] = np.inf
        self.min_separation_m = min(self.min_separation_m, float(d.min()))
        pairs = metrics.close_pairs(pos, 2.0 * self.m.uav.safety_radius_m)
        at = {int(plane): i for i, plane in enumerate(up)}  # plane -> row of d
        for a, b in self.collisions.onsets([(int(up[i]), int(up[j])) for i, j in pairs]):
            log.warning("world: collision at t = %.1f s: planes %d and %d %.1f m apart at "
                        "%.0f and %.0f m, %d so far", t, a, b, d[at[a], at[b]],
                        s.alt_m[a], s.alt_m[b], self.collisions.count)  # fmt: skip
