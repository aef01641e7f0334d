"""A mission log -> the offline engine's per-second metrics, tracks and figures.

The six metrics of ``sim/metrics.py`` computed from what the ground base recorded, once per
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
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fmon import messages
from fmon.agent.fire_map import FireMaps
from fmon.agent.mesh import decode_mission, kind_of
from fmon.groundbase import log as mission_log
from fmon.mission import Mission
from fmon.sim import metrics
from fmon.sim.engine import RunResult
from fmon.simplane.fire_world import CellState


class ReplayError(ValueError):
    """A log that cannot be replayed; one line."""


def _decoded(path: Path):
    """(t, kind, uav, message) of every valid record, plus the announcement."""
    announce = m = None
    out = []
    for _, k, payload in mission_log.read(path):
        kind = kind_of(k)
        try:
            if kind == "mission" and announce is None:
                announce, m = decode_mission(payload)
            elif kind == "state":
                out.append(("state", messages.decode(payload, messages.UavState)))
            elif kind == "sense":
                out.append(("sense", messages.decode(payload, messages.Sense)))
            elif kind == "truth":
                out.append(("truth", messages.decode(payload, messages.Truth)))
            elif kind == "map":
                out.append(("map", messages.decode(payload, messages.MapSnapshot)))
        except messages.MessageError:
            continue  # the agents rejected these too
    if announce is None or m is None:
        raise ReplayError(f"{path}: no mission announcement in the log")
    out.sort(key=lambda rec: rec[1].t)
    return announce, m, out


def replay(path: str | Path, duration_s: float | None = None) -> RunResult:
    """Metrics of a recorded mission, as ``Engine.run`` reports them."""
    return replay_mission(path, duration_s)[1]


def replay_mission(path: str | Path, duration_s: float | None = None) -> tuple[Mission, RunResult]:
    """The recorded mission and its metrics (``replay``)."""
    path = Path(path)
    try:
        announce, m, records = _decoded(path)
    except OSError as err:
        raise ReplayError(f"{path}: cannot read: {err}") from None
    n, grid = announce.uavs, m.grid
    fire = messages.unpack_map(announce.fire_bits, grid.shape)
    truth = FireMaps(grid, m.map_radii, fire)
    area = metrics.LiveArea(grid, truth)
    seen = metrics.SeenWindow(grid, m.monitoring.uav_coverage_window_s)
    conflicts = metrics.PairEpisodes()
    nan2 = np.full(2, np.nan)
    va = [nan2] * n
    pos = [nan2] * n
    alt = [np.nan] * n
    footprints: list[np.ndarray] = [np.empty(0, np.int64)] * n
    maps: dict[int, np.ndarray] = {}
    collisions = 0
    end = m.mission.duration_s if duration_s is None else duration_s
    series: list[dict[str, float]] = []
    tracks: dict[str, list] = {"t": [], "uav": [], "va": [], "alt": []}
    at = 0
    for second in range(int(end) + 1):
        pairs: set[tuple[int, int]] = set()
        while at < len(records) and records[at][1].t <= second:
            kind, msg = records[at]
            at += 1
            if kind == "truth":
                new = messages.unpack_map(msg.bits, grid.shape)
                changed = new != truth.fire
                truth.apply(np.flatnonzero(changed & new), np.flatnonzero(changed & ~new))
                collisions = msg.collisions
            elif msg.uav >= n:
                continue
            elif kind == "state":
                va[msg.uav] = np.array([msg.va_east_m, msg.va_north_m])
                pos[msg.uav] = np.array([msg.east_m, msg.north_m])
                alt[msg.uav] = msg.alt_m
                pairs.update((msg.uav, j) for j in msg.conflicts)
            elif kind == "sense":
                ids = np.asarray(msg.ids, dtype=np.int64)
                footprints[msg.uav] = ids
                seen.saw(msg.t, ids)
            elif kind == "map":
                maps[msg.uav] = messages.unpack_map(msg.bits, grid.shape)
        conflicts.update(pairs)
        vas = np.array([v for v in va if not np.isnan(v).any()]).reshape(-1, 2)
        live = area.area
        series.append({
            "t": float(second),
            "va_coverage": live.share(live.within(vas, m.r_cov_m)) if len(vas) else 0.0,
            "uav_coverage": seen.coverage_of(float(second), live),
            "uav_coverage_efficiency": metrics.coverage_efficiency(truth.priority, footprints),
            "conflicts": float(conflicts.count),
            "collisions": float(collisions),
            "fire_inaccuracy": metrics.inaccuracy(truth.fire, list(maps.values()))
            if maps else float(truth.fire_cells),
            "fire_cells": float(truth.fire_cells),
        })  # fmt: skip
        tracks["t"].append(float(second))
        tracks["uav"].append(np.array(pos))
        tracks["va"].append(np.array(va))
        tracks["alt"].append(np.array(alt))

    def states(on: np.ndarray) -> np.ndarray:
        return np.where(on, CellState.BURNING, CellState.BURNABLE).astype(np.uint8)

    return m, RunResult(
        mission=m.name, uavs=n, seed=announce.seed, sim_seconds=float(int(end)),
        wall_seconds=0.0, series=series, tracks={k: np.array(v) for k, v in tracks.items()},
        fire_start=states(fire), fire_end=states(truth.fire),
        stats={"collisions": float(collisions)},
    )  # fmt: skip
