"""What a UAV admits from the mesh (core.admission), and how its brain keeps neighbours."""

from __future__ import annotations

import numpy as np
import pytest

from fmon import mission
from fmon.core import admission
from fmon.core.admission import AdmissionRules, Gate
from fmon.core.brain import Brain, Observation, Pose
from fmon.core.messages import FireDelta, MapSnapshot, UavState

SMALL = mission.load("small")


def _state(uav: int, seq: int, t: float, east: float = 1000.0, north: float = 1000.0) -> UavState:
    return UavState(uav=uav, seq=seq, t=t, east_m=east, north_m=north, alt_m=300.0,
                    yaw_rad=0.0, speed_m_s=20.0, vel_east_m_s=20.0, vel_north_m_s=0.0,
                    va_east_m=east, va_north_m=1150.0, phase_rad=0.0)  # fmt: skip


def _gate(**kw) -> Gate:
    rules = {"team": 3, "max_delta_cells": 100, "delta_side_cells": 20, "grid_cols": 100}
    return Gate(AdmissionRules(**{**rules, **kw}))


def test_a_well_behaved_team_is_admitted_whole() -> None:
    gate = _gate()
    for k in range(50):
        t = 0.2 * k
        for uav in range(3):
            assert gate.admit("state", uav, _state(uav, k + 1, t), t) is None
    assert gate.admitted == 150
    assert not gate.refused


@pytest.mark.parametrize(
    ("key_uav", "msg", "cause"),
    [
        (1, _state(2, 1, 10.0), admission.SENDER),  # uav 2's state on uav 1's key
        (5, _state(5, 1, 10.0), admission.TEAM),  # beyond the team
        (1, _state(1, 1, 10.0 + 2.5), admission.FUTURE),  # stamped in the future
        (1, _state(1, 1, -5.0), admission.PAST),
        (1, FireDelta(uav=1, seq=1, t=10.0, on=list(range(101))), admission.OVERSIZE),
        (1, FireDelta(uav=1, seq=1, t=10.0, on=[0, 5000]), admission.OVERSIZE),  # 50 rows apart
        (1, FireDelta(uav=1, seq=1, t=10.0, on=[0, 25]), admission.OVERSIZE),  # 25 cols apart
    ],
)
def test_each_lie_is_refused_for_its_cause(key_uav, msg, cause) -> None:
    gate = _gate()
    assert gate.admit("state", key_uav, msg, 10.0) == cause
    assert gate.refused == {cause: 1}
    assert cause in gate.summary()


def test_a_replayed_or_reordered_old_message_is_refused_per_kind() -> None:
    gate = _gate()
    assert gate.admit("state", 1, _state(1, 7, 1.0), 1.0) is None
    assert gate.admit("state", 1, _state(1, 7, 1.0), 1.1) == admission.REPLAY
    assert gate.admit("state", 1, _state(1, 3, 0.5), 1.1) == admission.REPLAY
    delta = FireDelta(uav=1, seq=5, t=1.0, on=[1, 2])  # another kind has its own count
    assert gate.admit("fire", 1, delta, 1.1) is None


def test_a_flood_from_one_sender_is_cut_and_the_others_are_served() -> None:
    gate = _gate(rates_per_s=(("state", 10.0),))  # bursts of twice the rate
    flooded = sum(gate.admit("state", 0, _state(0, s, 0.0), 0.0) is None for s in range(1, 1001))
    assert flooded == 20  # the burst, then nothing within the same instant
    assert gate.refused[admission.RATE] == 980
    assert gate.admit("state", 1, _state(1, 1, 0.0), 0.0) is None  # another sender: served
    later = sum(gate.admit("state", 0, _state(0, s, 1.0), 1.0) is None for s in range(2000, 2100))
    assert later == 10  # one second later: rate_per_s more


def test_the_missions_bounds_admit_what_a_camera_frame_changes() -> None:
    rules = SMALL.admission()
    assert rules.team == SMALL.team.uavs
    width = 2 * SMALL.r_cov_m  # the footprint is wider than the coverage disc
    assert rules.max_delta_cells > (width / SMALL.area.cell_m) ** 2
    assert rules.max_delta_cells < SMALL.grid.size / 4  # and far from the whole map
    assert rules.delta_side_cells**2 == rules.max_delta_cells
    assert dict(rules.rates_per_s)["fire"] == 2 * SMALL.guidance.sense_hz


def test_neighbours_are_dropped_by_the_time_their_states_arrived() -> None:
    """A state stamped in the future cannot keep a silent neighbour alive, and a newer state
    with a smaller sequence number (a restarted agent) is taken."""
    cfg = SMALL.brain_config(3)
    brain = Brain(0, cfg, np.zeros(SMALL.grid.shape, bool), Pose(500.0, 500.0, 300.0, 0.0, 20))
    pose = Pose(500.0, 500.0, 300.0, 0.0, 20.0)
    brain._take_messages(Observation(t=10.0, pose=pose, states=[_state(1, 900, 11.9)]))
    assert 1 in brain.neighbours
    brain._take_messages(Observation(t=11.0, pose=pose, states=[_state(1, 5, 12.0, 1100.0)]))
    assert brain.neighbours[1].east_m == 1100.0  # newer by time: a restart's low seq is fine
    timeout = cfg.guidance.neighbour_timeout_s
    brain._take_messages(Observation(t=11.0 + timeout + 1.1, pose=pose))
    assert 1 not in brain.neighbours  # silent since it arrived at 11 s, whatever it claimed


def _block(m, east_m: float, north_m: float, half: int = 3) -> list[int]:
    """Cell ids of a small square around a point (what a camera sees change there)."""
    row, col = m.grid.cell_of_point(east_m, north_m)
    return [int((row + dr) * m.grid.cols + col + dc)
            for dr in range(-half, half + 1) for dc in range(-half, half + 1)]  # fmt: skip


def test_a_delta_is_admitted_only_around_its_senders_track() -> None:
    gate = Gate(SMALL.admission())
    rules = gate.rules
    here = _block(SMALL, 300.0, 500.0)
    assert gate.admit("fire", 1, FireDelta(uav=1, seq=1, t=10.0, on=here), 10.0) == (
        admission.ELSEWHERE
    )  # no position reported yet
    assert gate.admit("state", 1, _state(1, 1, 10.0, 300.0, 500.0), 10.0) is None
    assert gate.admit("fire", 1, FireDelta(uav=1, seq=2, t=10.2, on=here), 10.2) is None
    far_e = 300.0 + rules.reach_m(0.5) + 2 * SMALL.area.cell_m
    far = _block(SMALL, far_e, 500.0, half=0)
    assert gate.admit("fire", 1, FireDelta(uav=1, seq=3, t=10.5, on=far), 10.5) == (
        admission.ELSEWHERE
    )
    assert gate.refused == {admission.ELSEWHERE: 2}


def test_a_state_that_jumps_is_admitted_but_its_track_follows_at_a_planes_speed() -> None:
    gate = Gate(SMALL.admission())
    rules = gate.rules
    assert gate.admit("state", 1, _state(1, 1, 10.0, 100.0, 500.0), 10.0) is None
    # a lie: 800 m east one second later. Admitted (a real plane is never hidden) but noted
    assert gate.admit("state", 1, _state(1, 2, 11.0, 900.0, 500.0), 11.0) is None
    assert gate.noted[admission.SPEED] == 1
    there = _block(SMALL, 900.0, 500.0)
    assert gate.admit("fire", 1, FireDelta(uav=1, seq=1, t=11.0, on=there), 11.0) == (
        admission.ELSEWHERE
    )
    # it keeps claiming to be there: the track gets there at the speed bound, not before
    t, seq = 11.0, 2
    while t < 11.0 + 400.0 / rules.max_speed_m_s:
        t, seq = t + 0.5, seq + 1
        gate.admit("state", 1, _state(1, seq, t, 900.0, 500.0), t)
    track_e = gate._where[1][1]
    assert track_e < 900.0 - rules.reach_m(0)  # not there yet: the delta is still refused
    assert gate.admit("fire", 1, FireDelta(uav=1, seq=2, t=t, on=there), t) == (admission.ELSEWHERE)
    assert track_e > 100.0 + rules.max_speed_m_s * (t - 12.0)  # but on its way
    for _ in range(40):
        t, seq = t + 0.5, seq + 1
        gate.admit("state", 1, _state(1, seq, t, 900.0, 500.0), t)
    assert gate.admit("fire", 1, FireDelta(uav=1, seq=3, t=t, on=there), t) is None
    assert "speed" in gate.summary()


def test_a_snapshot_from_the_future_is_refused() -> None:
    gate = Gate(SMALL.admission())
    snap = MapSnapshot(uav=1, seq=1, t=500.0, bits=b"", cells=0, digest="0" * 16)
    assert gate.admit("map", 1, snap, 100.0) == admission.FUTURE


def test_a_lying_snapshot_moves_a_map_by_a_bounded_amount() -> None:
    """A peer claims the whole area is on fire: the map takes at most ``max_repair_cells``,
    all of them next to the fire it knew (inside its augmentation map)."""
    from conftest import disc_fire

    from fmon.core.messages import bits_digest, pack_map

    cfg = SMALL.brain_config(3)
    fire = disc_fire(SMALL, 8.0)
    brain = Brain(0, cfg, fire, Pose(100.0, 100.0, 300.0, 0.0, 20.0))
    aug_before = brain.maps.augmentation.copy()
    lie = np.ones(SMALL.grid.shape, dtype=bool)
    bits = pack_map(lie)
    brain._sync.repair(MapSnapshot(uav=1, seq=1, t=1.0, bits=bits, cells=int(lie.sum()),
                                   digest=bits_digest(bits)))  # fmt: skip
    added = brain.maps.fire & ~fire
    assert 0 < added.sum() <= cfg.maps.max_repair_cells
    assert aug_before[added].all()
    assert brain._sync.refused == lie.sum() - fire.sum() - added.sum()
    for k in range(2, 40):  # the same lie again and again: it cannot crawl outwards
        brain._sync.repair(MapSnapshot(uav=1, seq=k, t=float(k), bits=bits,
                                       cells=int(lie.sum()), digest=bits_digest(bits)))  # fmt: skip
    added = brain.maps.fire & ~fire
    ring = aug_before & ~fire
    assert (added == ring).all()  # the first ring around the known fire, and nothing beyond


def test_a_snapshots_cell_seen_by_the_own_camera_becomes_known_fire() -> None:
    """Hearsay confirmed by this UAV's camera seeds the next repair like any fire it knows."""
    from conftest import disc_fire

    from fmon.core.messages import bits_digest, pack_map

    cfg = SMALL.brain_config(3)
    fire = disc_fire(SMALL, 8.0)
    brain = Brain(0, cfg, fire, Pose(100.0, 100.0, 300.0, 0.0, 20.0))
    aug_before = brain.maps.augmentation.copy()
    bigger = disc_fire(SMALL, 20.0)
    bits = pack_map(bigger)
    snap = MapSnapshot(uav=1, seq=1, t=1.0, bits=bits, cells=int(bigger.sum()),
                       digest=bits_digest(bits))  # fmt: skip
    for _ in range(40):
        brain._sync.repair(snap)
    first = brain.maps.fire.copy()
    assert aug_before[first].all()
    # its camera has seen every cell since, and agreed (still fire)
    brain._seen_t[np.arange(SMALL.grid.size)] = 2.0
    for k in range(2, 40):
        again = MapSnapshot(uav=1, seq=k, t=3.0 + k, bits=bits, cells=int(bigger.sum()),
                            digest=bits_digest(bits))  # fmt: skip
        brain._sync.repair(again)
    assert (brain.maps.fire & ~first).any()  # from the confirmed fire, the next ring
    assert not (brain.maps.fire & ~bigger).any()


def _log_with_lies(path, m) -> float:
    """A mission log: the announcement, a UAV's honest states, and lies among them."""
    from fmon.core import messages
    from fmon.groundbase.base import announcement
    from fmon.groundbase.log import MissionLog

    start = 1_000_000.0
    ann = announcement(m, "lies", 0, 2, 1.0, start_unix_s=start)
    log = MissionLog(path)
    log.write(start, "fmon/lies/mission", messages.encode(ann))
    bad_bits = messages.Truth(uav=messages.WORLD, seq=1, t=5.0, bits=b"\x00" * 17,
                              fire_updates=0, collisions=999, min_separation_m=1.0)  # fmt: skip
    future = messages.Truth(uav=messages.WORLD, seq=2, t=500.0, bits=ann.fire_bits,
                            fire_updates=0, collisions=999, min_separation_m=1.0)  # fmt: skip
    for k in range(1, 60):
        t = float(k)
        log.write(start + t, "fmon/lies/state/0", messages.encode(_state(0, k, t)))
        if k == 5:
            log.write(start + t, "fmon/lies/truth", messages.encode(bad_bits))
            log.write(start + t, "fmon/lies/truth", messages.encode(future))
            log.write(start + t, "fmon/lies/state/1", messages.encode(_state(0, 1, t)))  # spoof
            log.write(start + t, "fmon/lies/map/1", b"\x93garbage")
    log.close()
    return start


def test_replay_skips_and_counts_what_it_cannot_use(tmp_path) -> None:
    from fmon.groundbase.replay import replay

    path = tmp_path / "lies.mcap"
    _log_with_lies(path, SMALL)
    result = replay(path, 60.0)  # no traceback
    assert result.stats["records_skipped"] == 4
    assert result.final["collisions"] == 0.0  # neither lie reached the metrics


def test_the_ground_base_table_survives_a_map_that_does_not_fit() -> None:
    import time

    from fmon.core import messages
    from fmon.groundbase.base import Watch
    from fmon.ports.fakes import ManualClock

    clock = ManualClock(t=10.0)
    watch = Watch(1.0, Gate(SMALL.admission(2)), clock, SMALL.grid.shape)
    short = messages.Truth(uav=messages.WORLD, seq=1, t=9.0, bits=b"\x00" * 17, fire_updates=0,
                           collisions=999, min_separation_m=1.0)  # fmt: skip
    assert not watch.see("fmon/x/truth", messages.encode(short))
    assert watch.see("fmon/x/state/0", messages.encode(_state(0, 1, 9.5)))
    assert not watch.see("fmon/x/state/7", messages.encode(_state(7, 1, 9.5)))  # not a member
    assert watch.truth is None
    assert watch.fire_cells(SMALL) is None  # nothing to show yet, and no traceback
    assert watch.rejected == 2
    assert [row[0] for row in watch.rows()] == ["0"]
    assert watch.states[0][0] <= time.monotonic()
