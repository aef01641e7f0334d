"""Lost fire deltas are repaired from peers' map snapshots (the paper's sec. 7;
docs/architecture.md)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core.brain import Brain, Observation, Pose
from fmon.core.grid import Grid, TiledCells
from fmon.ports.memory_bus import Faults
from fmon.sim.engine import Engine

SMALL = mission.load("small")


def two_brains() -> tuple[Brain, Brain, np.ndarray]:
    cfg = SMALL.brain_config(2)
    fire = np.zeros(SMALL.grid.shape, dtype=bool)
    fire[50:55, 50:55] = True
    pose = Pose(100.0, 100.0, SMALL.uav.alt_m, 0.0, 12.0)
    return Brain(0, cfg, fire, pose), Brain(1, cfg, fire, pose), fire


def frame(brain: Brain, t: float, ids: np.ndarray, on: np.ndarray) -> None:
    brain.step(Observation(t=t, pose=Pose(500.0, 500.0, SMALL.uav.alt_m, 0.0, 12.0),
                           seen_ids=ids, seen_on_fire=on))  # fmt: skip


def test_a_lost_delta_is_repaired_from_the_peers_snapshot():
    a, b, _ = two_brains()
    new = np.ravel_multi_index(([56, 56, 57], [50, 51, 52]), SMALL.grid.shape)
    frame(a, 10.0, new, np.ones(3, dtype=bool))  # A sees new fire; its delta to B is lost
    assert not b.maps.fire.reshape(-1)[new].any()
    b.step(Observation(t=12.0, pose=Pose(100.0, 100.0, 150.0, 0.0, 12.0),
                       snapshots=[a.snapshot(11.0)]))  # fmt: skip
    assert b.maps.fire.reshape(-1)[new].all()
    assert b.repaired == 3
    assert np.array_equal(a.maps.fire, b.maps.fire)


def test_own_newer_observation_beats_a_peers_older_snapshot():
    a, b, _ = two_brains()
    cell = np.ravel_multi_index(([56], [50]), SMALL.grid.shape)
    frame(a, 10.0, cell, np.ones(1, dtype=bool))
    snap = a.snapshot(10.0)
    frame(b, 20.0, cell, np.zeros(1, dtype=bool))  # B looked at it later: not on fire
    b.step(Observation(t=21.0, pose=Pose(100.0, 100.0, 150.0, 0.0, 12.0), snapshots=[snap]))
    assert not b.maps.fire.reshape(-1)[cell].any()
    assert b.repaired == 0


def test_a_snapshot_for_another_grid_is_ignored():
    a, b, _ = two_brains()
    snap = a.snapshot(5.0)
    bad = type(snap)(uav=0, seq=1, t=5.0, bits=snap.bits[:-1], cells=0, digest="x")
    before = b.maps.fire.copy()
    b.step(Observation(t=6.0, pose=Pose(100.0, 100.0, 150.0, 0.0, 12.0), snapshots=[bad]))
    assert np.array_equal(before, b.maps.fire)


def test_on_a_lossy_mesh_snapshots_keep_the_maps_near_the_truth():
    clean = Engine(SMALL, seed=1).run()
    lossy_engine = Engine(SMALL, seed=1, faults=Faults(drop=0.6))
    lossy = lossy_engine.run()
    assert sum(b.repaired for b in lossy_engine.brains) > 0
    # measured: clean 6.0 cells, 60% drop 8.5 with repair, 20.25 without it
    assert lossy.final["fire_inaccuracy"] <= clean.final["fire_inaccuracy"] + 5.0


def test_a_peers_snapshot_is_read_right_after_our_own():
    """Our last snapshot's digest settles only a snapshot of that very map."""
    a, b, _ = two_brains()
    b.snapshot(9.0)
    new = np.ravel_multi_index(([56, 56, 57], [50, 51, 52]), SMALL.grid.shape)
    frame(a, 10.0, new, np.ones(3, dtype=bool))  # its delta to B is lost
    b.step(Observation(t=12.0, pose=Pose(100.0, 100.0, 150.0, 0.0, 12.0),
                       snapshots=[a.snapshot(11.0)]))  # fmt: skip
    assert b.repaired == 3


def test_our_digest_settles_a_snapshot_only_while_our_map_is_unchanged():
    """A snapshot carrying the digest of our last snapshot is taken as that map (a false one
    only costs its sender the repair) -- but once our map has changed, the bits are read."""
    a, b, _ = two_brains()
    old_digest = b.snapshot(9.0).digest
    new = np.ravel_multi_index(([56, 56, 57], [50, 51, 52]), SMALL.grid.shape)
    frame(a, 10.0, new, np.ones(3, dtype=bool))
    lying = a.snapshot(11.0)
    lying = type(lying)(uav=0, seq=2, t=11.0, bits=lying.bits, cells=lying.cells,
                        digest=old_digest)  # fmt: skip
    pose = Pose(100.0, 100.0, 150.0, 0.0, 12.0)
    b.step(Observation(t=12.0, pose=pose, snapshots=[lying]))
    assert b.repaired == 0  # taken at its word: the map of B's own last snapshot
    mine = np.ravel_multi_index(([40], [40]), SMALL.grid.shape)
    frame(b, 13.0, mine, np.ones(1, dtype=bool))  # B's map changes: its digest is stale
    b.step(Observation(t=14.0, pose=pose, snapshots=[lying]))
    assert b.repaired == 3


TILED_GRID = Grid(70, 45, 10.0)  # neither side a whole number of tiles
writes = st.lists(
    st.tuples(st.lists(st.integers(0, TILED_GRID.size - 1), max_size=60),
              st.floats(0, 1e5, width=32),
              st.tuples(st.integers(0, TILED_GRID.size - 1), st.integers(0, 100))),
    max_size=15,
)  # fmt: skip


@settings(max_examples=100, deadline=None)
@given(writes=writes)
def test_tiled_seen_times_read_as_a_flat_float32_array(writes) -> None:
    """A UAV's seen-at record in tiles made on first write reads back what a flat float32
    array of the whole grid holds, after any writes, and holds only the tiles written."""
    tiled = TiledCells(TILED_GRID, -np.inf)
    flat = np.full(TILED_GRID.size, -np.inf, dtype=np.float32)
    every = np.arange(TILED_GRID.size)
    cells = []
    for ids, t, (start, run) in writes:  # and a run of ids along rows, as a camera's
        ids = np.array(sorted(set(ids) | set(range(start, min(start + run, TILED_GRID.size)))),
                       dtype=np.int64)  # fmt: skip
        cells.extend(ids.tolist())
        tiled[ids] = t
        flat[ids] = t
        assert np.array_equal(tiled[every], flat)
        assert np.array_equal(tiled[ids[::-1]], flat[ids[::-1]])
    written = {(i // 45 // 32, i % 45 // 32) for i in cells}
    assert tiled.tiles == len(written)
