"""The part one brain's VA plays beyond the paper's forces: which fire it serves, whether it
drifts to an arrival sector, whether it is held in reserve (beyond the paper).

``Roles`` is the brain's memory for these decisions: the fires of its map and the fire's
polar profile (each looked at again when the map has changed and ``FIRES_EVERY_S`` have
passed), the arrival sector until reached, and the reserve side (``standoff.Side``). The
rules themselves live in ``fires``, ``arrival`` and ``standoff``; ``brain`` asks here and
moves its VA by the answer. Pure: numpy and math.
"""

from __future__ import annotations

import math

import numpy as np

from fmon.core import arrival, fires, placement, standoff
from fmon.core.brain_config import BrainConfig
from fmon.core.fire_map import FireMaps

Vec = tuple[float, float]
FIRES_EVERY_S = 10.0  #: how often a brain looks again at the fires of its map


class Roles:
    """One brain's roles beyond the paper (module docstring)."""

    def __init__(self, uav: int, cfg: BrainConfig) -> None:
        self.uav, self.cfg = uav, cfg
        self._sector: float | bool | None = None  #: arrival's bearing; False: arrived
        self._fires: list[fires.Fire] = []  #: the map's fires, if several
        self._fires_version, self._fires_t = -1, -math.inf
        self.over_capacity = False  #: the team outnumbers what the ring holds
        self.side = standoff.Side()  #: in the reserve at a stand-off, or on the ring
        self._profile: standoff.Profile | None = None  #: the fire seen from its centre
        self._profile_version, self._profile_t = -1, -math.inf

    def fires_now(self, t: float, maps: FireMaps) -> list[fires.Fire]:
        """The fires of the map when it holds several (``fires.separate_fires``)."""
        if maps.version != self._fires_version and t >= self._fires_t + FIRES_EVERY_S:
            self._fires = fires.separate_fires(maps.fire, maps.augmentation,
                                               self.cfg.maps.grid.cell_m,
                                               maps.augmentation_window)  # fmt: skip
            self._fires_version, self._fires_t = maps.version, t
        return self._fires

    def arrival(self, q: Vec, centre: Vec, in_area: bool, d: float, several: bool) -> float:
        """The VA's speed along the fire's edge to its sector (``arrival``), until it has
        reached it: 0 from then on, with several fires (their quotas share the team) and
        while the team is over the ring's capacity (the reserve spreads it)."""
        f = self.cfg.formation
        if (
            self._sector is False or f.arrival_m_s <= 0.0 or several or self.over_capacity
            or self.cfg.team < f.arrival_min_team
        ):  # fmt: skip
            return 0.0
        if self._sector is None:
            sector = arrival.sector_bearing(self.uav, self.cfg.guidance.homes, centre)
            self._sector = False if sector is None else sector
        if self._sector is False or not in_area:
            return 0.0
        along = arrival.drift_m_s(q, centre, self._sector, d, f.arrival_m_s)
        if along == 0.0:
            self._sector = False  # arrived: the paper's forces alone from now on
        return along

    def reserve(
        self, t: float, q: Vec, known: tuple[np.ndarray, np.ndarray], cells: int,
        maps: FireMaps, eligible: bool = True,
    ) -> tuple[np.ndarray, np.ndarray] | None:  # fmt: skip
        """With far more UAVs than the ring round the fire holds and this VA in the reserve
        (``standoff``), its next position and velocity towards the stand-off; else None.
        ``known``: the other VAs weighed, their UAV ids and (M, 2) positions. Not
        ``eligible`` (a patrolling team, several fires): on the ring at once."""
        f = self.cfg.formation
        cap = standoff.capacity(
            placement.ring_length(cells, self.cfg.maps.grid.cell_m), f.lattice_d_m
        )  # fmt: skip
        self.over_capacity = (
            eligible and f.reserve and self.cfg.team >= standoff.RESERVE_ABOVE * cap
        )  # fmt: skip
        if not self.over_capacity:
            self.side.judge(None, settle=False)
            return None
        prof = self._fire_profile(t, maps)
        ids, vas = known
        rank = standoff.ranks(
            np.concatenate(([self.uav], ids)).astype(np.int64), np.vstack((q, vas)), prof, cap,
            f.reserve_depth_m,
        ).tolist()  # fmt: skip
        if self.side.judge(None if rank[0] < 0 else rank[0]) is None:
            return None
        reserve = [(j, (e, n)) for j, (e, n), r in zip(ids.tolist(), vas.tolist(), rank[1:],
                                                     strict=True) if r >= 0]  # fmt: skip
        placed, vel = standoff.hold(
            self.uav, q, prof, f.reserve_depth_m, reserve, f.lattice_d_m, f.constants,
            f.vel_max_m_s, f.step_s,
        )  # fmt: skip
        return np.array(placed), np.array(vel)

    def _fire_profile(self, t: float, maps: FireMaps) -> standoff.Profile:
        """The fire seen from its centre (``standoff.profile``)."""
        if self._profile is None or (
            maps.version != self._profile_version and t >= self._profile_t + FIRES_EVERY_S
        ):  # fmt: skip
            centre = maps.centre_m() or (0.0, 0.0)
            self._profile = standoff.profile_of(maps.fire, self.cfg.maps.grid.cell_m, centre)
            self._profile_version, self._profile_t = maps.version, t
        return self._profile
