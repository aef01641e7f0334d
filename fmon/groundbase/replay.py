"""A mission log -> the offline engine's per-second metrics, tracks and figures.

The six metrics of ``core/metrics.py`` computed from what the ground base recorded, once per
second of mission time, each message taken at its own (sender's) mission time:

- VA coverage: the latest VA of every UAV (``state``) on the monitoring area of the latest
  ``truth``;
- UAV coverage and efficiency: the camera frames (``sense``) of the last window, and the
  latest frame of each UAV;
- conflicts: onsets of the RVO conflicts the agents report in their states (pairs seen in a
  second; the engine counts per control step, so an episode that breaks for less than a
  second counts once here);
- collisions: the world sim's episode count (true positions at 50 Hz);
- fire inaccuracy: the latest map snapshot (``map``) of every UAV against the truth.

A UAV no state has come from for ``SILENT_AFTER_S`` is out of the team: its VA, camera
frames and map count no more (the offline engine's ``lost`` UAVs, seen from the ground).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import numpy.typing as npt

from fmon.core import messages, metrics
from fmon.core.admission import Gate
from fmon.core.fire_map import FireMaps
from fmon.core.fire_spread import CellState
from fmon.core.run_result import RunResult, is_frame
from fmon.groundbase import log as mission_log
from fmon.groundbase.base import SILENT_AFTER_S, admitted, announced
from fmon.mission import Mission
from fmon.ports.zenoh_mesh import kind_of


class ReplayError(ValueError):
    """A log that cannot be replayed; one line."""


REPLAYED = ("state", "sense", "truth", "map")  #: the key kinds the metrics are made of


def _decoded(path: Path):
    """The announcement, its mission, (kind, message) of every record the ground base would
    admit, time-ordered, and how many records were skipped: malformed, refused by the
    admission checks at the time they arrived (``core.admission``), or whole maps that do
    not fit the grid. A bad record never stops a replay."""
    records = list(mission_log.read(path))
    found = announced(records)
    if found is None:
        raise ReplayError(f"{path}: no mission announcement in the log")
    announce, m = found
    gate = Gate(m.admission(announce.uavs))
    out, skipped = [], 0
    for received, k, payload in records:
        kind = kind_of(k)
        if kind not in REPLAYED:
            continue
        now = (received - announce.start_unix_s) * announce.time_scale
        msg = admitted(k, payload, m.grid.shape, gate, now)
        if msg is None:
            skipped += 1
            continue
        out.append((kind, msg))
    out.sort(key=lambda rec: rec[1].t)
    return announce, m, out, skipped


def _recorded_s(m: Mission, records: list) -> float:
    """The mission seconds the log holds: its mission's length, or less when the recording
    ended sooner (a ground base stopped early), to the last record's second."""
    last = max((rec[1].t for rec in records), default=0.0)
    return min(m.mission.duration_s, math.ceil(last))


def replay(path: str | Path, duration_s: float | None = None) -> RunResult:
    """Metrics of a recorded mission, as ``Engine.run`` reports them."""
    return replay_mission(path, duration_s)[1]


class _Picture:
    """What the ground base knew at a moment of the replay: the latest of every message."""

    def __init__(self, m: Mission, n: int, fire: np.ndarray) -> None:
        grid = m.grid
        self.m, self.n = m, n
        self.truth = FireMaps(grid, m.map_radii, fire)
        self.area = metrics.LiveArea(grid, self.truth)
        self.seen = metrics.SeenWindow(grid, m.monitoring.uav_coverage_window_s)
        self.edge_age = metrics.EdgeAge()
        self.conflicts = metrics.PairEpisodes()
        self.va = np.full((n, 2), np.nan)
        self.heard = np.full(n, -np.inf)  #: mission time of each UAV's latest state
        self.pos = np.full((n, 2), np.nan)
        self.alt = np.full(n, np.nan)
        self.mode = [""] * n  #: each UAV's latest activity (``UavState.activity``)
        self.footprints: list[np.ndarray] = [np.empty(0, np.int64)] * n
        self.maps: dict[int, np.ndarray] = {}
        self.collisions = 0
        self.min_separation_m = math.inf  #: the world sim's closest approach of two planes
        self.pairs: set[tuple[int, int]] = set()  #: conflicts reported in this second

    def take(self, kind: str, msg) -> None:
        if kind == "truth":
            new = messages.unpack_map(msg.bits, self.m.grid.shape)
            changed = new != self.truth.fire
            self.truth.apply(np.flatnonzero(changed & new), np.flatnonzero(changed & ~new))
            self.collisions = msg.collisions
            self.min_separation_m = min(self.min_separation_m, msg.min_separation_m)
        elif msg.uav >= self.n:
            return
        elif kind == "state":
            self.heard[msg.uav] = max(self.heard[msg.uav], msg.t)
            self.va[msg.uav] = (msg.va_east_m, msg.va_north_m)
            self.pos[msg.uav] = (msg.east_m, msg.north_m)
            self.alt[msg.uav] = msg.alt_m
            self.mode[msg.uav] = msg.activity
            self.pairs.update((msg.uav, j) for j in msg.conflicts)
        elif kind == "sense":
            if self.silent(msg.t)[msg.uav]:
                return  # frames of a camera whose agent is gone reach nobody
            ids = np.asarray(msg.ids, dtype=np.int64)
            self.footprints[msg.uav] = ids
            self.seen.saw(msg.t, ids)
        elif kind == "map":
            self.maps[msg.uav] = messages.unpack_map(msg.bits, self.m.grid.shape)

    def silent(self, t: float) -> npt.NDArray[np.bool_]:
        """(n,): the UAVs heard from once and not for ``SILENT_AFTER_S`` by ``t``."""
        return np.isfinite(self.heard) & (self.heard < t - SILENT_AFTER_S)

    def sample(self, t: float) -> dict[str, float]:
        """The six metrics now (the engine's per-second row); closes the second's conflicts."""
        self.conflicts.update(self.pairs)
        self.pairs = set()
        truth, live = self.truth, self.area.area
        silent = self.silent(t)
        vas = self.va[~np.isnan(self.va).any(axis=1) & ~silent]
        footprints = [f for f, gone in zip(self.footprints, silent, strict=True) if not gone]
        maps = [fire for uav, fire in self.maps.items() if not silent[uav]]
        return {
            "t": t,
            "va_coverage": live.covered(vas, self.m.r_cov_m),
            "uav_coverage": self.seen.coverage_of(t, live),
            "uav_coverage_efficiency": metrics.coverage_efficiency(truth.priority, footprints),
            "conflicts": float(self.conflicts.count),
            "collisions": float(self.collisions),
            "fire_inaccuracy": metrics.inaccuracy(truth.fire, maps)
            if maps else float(truth.fire_cells),
            "fire_cells": float(truth.fire_cells),
            "edge_age_s": self.edge_age.sample(t, truth, self.seen),
        }  # fmt: skip


def _cell_states(on: np.ndarray) -> np.ndarray:
    return np.where(on, CellState.BURNING, CellState.BURNABLE).astype(np.uint8)


def replay_mission(path: str | Path, duration_s: float | None = None) -> tuple[Mission, RunResult]:
    """The recorded mission and its metrics (``replay``)."""
    path = Path(path)
    try:
        announce, m, records, skipped = _decoded(path)
    except OSError as err:
        raise ReplayError(f"{path}: cannot read: {err}") from None
    wall0 = time.perf_counter()
    fire = messages.unpack_map(announce.fire_bits, m.grid.shape)
    now = _Picture(m, announce.uavs, fire)
    end = int(_recorded_s(m, records) if duration_s is None else duration_s)
    series: list[dict[str, float]] = []
    frames: dict[int, np.ndarray] = {}
    tracks: dict[str, list] = {"t": [], "uav": [], "va": [], "alt": [], "mode": []}
    at = 0
    for second in range(end + 1):
        while at < len(records) and records[at][1].t <= second:
            now.take(*records[at])
            at += 1
        series.append(now.sample(float(second)))
        silent = now.silent(float(second))
        for name, value in (("uav", now.pos), ("va", now.va), ("alt", now.alt)):
            value = np.copy(value)
            value[silent] = np.nan  # a silent UAV's track ends where it was last heard
            tracks[name].append(value)
        tracks["t"].append(float(second))
        if is_frame(second, end):
            frames[second] = now.truth.fire.copy()
        tracks["mode"].append(["silent" if gone else mode
                               for mode, gone in zip(now.mode, silent, strict=True)])  # fmt: skip
    return m, RunResult(
        mission=m.name, uavs=announce.uavs, seed=announce.seed, sim_seconds=float(end),
        wall_seconds=time.perf_counter() - wall0, series=series,
        tracks={k: np.array(v) for k, v in tracks.items()},
        fire_start=_cell_states(fire), fire_end=_cell_states(now.truth.fire),
        fire_frames=frames,
        stats={"collisions": float(now.collisions), "records_skipped": float(skipped),
               "min_separation_m": now.min_separation_m,
               **now.edge_age.stats()},
    )  # fmt: skip
