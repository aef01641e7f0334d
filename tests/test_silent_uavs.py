"""A UAV gone silent (lost, landed, its agent dead) leaves the ground base's coverage figures
and the replayed metrics after ``SILENT_AFTER_S``: its last VA covers nothing."""

from __future__ import annotations

import time

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core import messages, metrics
from fmon.core.fire_map import FireMaps
from fmon.groundbase.base import SILENT_AFTER_S, Watch
from fmon.groundbase.replay import _Picture

SMALL = mission.load("small")
FIRE = SMALL.grid.disc(80.0)
VAS = ((500.0, 700.0), (500.0, 300.0))  # north and south of the fire


def _state(uav: int, t: float) -> messages.UavState:
    (e, n) = VAS[uav]
    return messages.UavState(
        uav=uav, seq=int(t * 10) + 1, t=t, east_m=e, north_m=n, alt_m=150.0, yaw_rad=0.0,
        speed_m_s=15.0, vel_east_m_s=15.0, vel_north_m_s=0.0, va_east_m=e, va_north_m=n,
        phase_rad=0.0,
    )  # fmt: skip


def _coverage(*uavs: int) -> float:
    area = metrics.MonitoringArea(SMALL.grid, FireMaps(SMALL.grid, SMALL.map_radii, FIRE).priority)
    return float(area.share(area.within(np.array([VAS[u] for u in uavs]), SMALL.r_cov_m)))


def test_both_vas_cover_more_than_one() -> None:
    assert _coverage(0, 1) > _coverage(0) + 0.2  # the tests below can tell them apart


def test_replay_drops_a_uav_silent_for_long_from_coverage_frames_and_maps() -> None:
    pic = _Picture(SMALL, 2, FIRE)
    pic.take("state", _state(0, 1.0))
    pic.take("state", _state(1, 1.0))
    assert pic.sample(2.0)["va_coverage"] == pytest.approx(_coverage(0, 1))
    assert pic.sample(1.0 + SILENT_AFTER_S)["va_coverage"] == pytest.approx(_coverage(0, 1))
    for t in range(2, 31):  # UAV 1 falls silent after t = 1 s
        pic.take("state", _state(0, float(t)))
    assert pic.sample(30.0)["va_coverage"] == pytest.approx(_coverage(0))
    frame = messages.Sense(uav=1, seq=99, t=30.0, ids=[5, 6, 7], fire=[], heat_c=20.0)
    pic.take("sense", frame)  # its plane's camera flies on; nobody gets the frames
    assert pic.footprints[1].size == 0
    pic.take("state", _state(1, 31.0))  # heard again: back in
    assert pic.sample(31.0)["va_coverage"] == pytest.approx(_coverage(0, 1))


def test_ground_base_coverage_counts_the_uavs_heard_within_the_silent_time() -> None:
    watch = Watch(time_scale=4.0)
    watch.truth = messages.Truth(
        uav=messages.WORLD, seq=1, t=0.0, bits=messages.pack_map(FIRE), fire_updates=0,
        collisions=0, min_separation_m=100.0,
    )  # fmt: skip
    now = time.monotonic()
    watch.states = {0: (now, _state(0, 0.0)), 1: (now, _state(1, 0.0))}
    assert watch.va_coverage(SMALL) == pytest.approx(_coverage(0, 1))
    # 3 wall seconds at 4x are 12 mission seconds: silent
    watch.states[1] = (now - 3.0, _state(1, 0.0))
    assert watch.va_coverage(SMALL) == pytest.approx(_coverage(0))
    assert len(watch.rows()) == 2  # the table still lists it, with its age


def test_the_orphans_track_is_its_course_then_straight_home() -> None:
    from fmon.core.failsafe import orphan_position

    here = (0.0, 0.0, 20.0, 0.0)  # flying east at 20 m/s
    assert orphan_position(*here, 0.5, (0.0, -1000.0), 1.0) == (10.0, 0.0, 20.0, 0.0)
    e, n, ve, vn = orphan_position(*here, 11.0, (20.0, -1000.0), 1.0)
    assert (e, n) == pytest.approx((20.0, -200.0))  # 1 s on course, then 10 s south at 20 m/s
    assert (ve, vn) == pytest.approx((0.0, -20.0))
    assert orphan_position(*here, 100.0, (20.0, -1000.0), 1.0) == (20.0, -1000.0, 0.0, 0.0)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-3000, 3000),
            st.floats(-3000, 3000),
            st.floats(-25, 25),
            st.floats(-25, 25),
            st.floats(0, 120),
        ),
        max_size=12,
    ),
    st.floats(50, 2000),
)
def test_orphans_near_finds_exactly_the_orphans_flown_within_the_radius(peers, radius) -> None:
    """The far-away shortcut (at most speed x age from its last state) drops none."""
    from fmon.core.failsafe import orphan_position, orphans_near

    homes = ((-500.0, -500.0), (2500.0, 0.0))
    t = 200.0
    silent = [msgspec.structs.replace(_state(0, t - age), uav=k, east_m=e, north_m=n,
                                      vel_east_m_s=ve, vel_north_m_s=vn)
              for k, (e, n, ve, vn, age) in enumerate(peers)]  # fmt: skip
    rows = np.array([(s.uav, s.t, s.east_m, s.north_m, s.vel_east_m_s, s.vel_north_m_s)
                     for s in silent]).reshape(-1, 6)  # fmt: skip
    found, where = orphans_near(rows, 100.0, 50.0, t, radius, np.array(homes), 1.0)
    brute = []
    for s in silent:
        home = homes[s.uav] if s.uav < len(homes) else (s.east_m, s.north_m)
        e, n, ve, vn = orphan_position(s.east_m, s.north_m, s.vel_east_m_s, s.vel_north_m_s,
                                       t - s.t, home, 1.0)  # fmt: skip
        if np.hypot(e - 100.0, n - 50.0) < radius:
            brute.append((s.uav, [e, n, ve, vn, 0.0]))
    assert list(zip(found.tolist(), where.tolist(), strict=True)) == brute


def test_a_silent_peer_stays_an_obstacle_until_it_has_climbed_out() -> None:
    """UAV 1 goes silent beside UAV 0, its home where UAV 0 flies: dropped from the
    neighbours after the neighbour time-out, but UAV 0 still gives way where fmon's
    failsafe flies it (home, through UAV 0), until it is known to be above the formation's
    layer; never with ``silent_obstacles`` off."""
    import dataclasses

    from fmon.core.brain import Brain, Observation, Pose

    no_fire = np.zeros(SMALL.grid.shape, bool)
    me = Pose(1000.0, 1000.0, 150.0, 0.0, 15.0)
    peer = messages.UavState(
        uav=1, seq=1, t=0.0, east_m=me.east_m, north_m=me.north_m + 5.0, alt_m=150.0,
        yaw_rad=np.pi / 2, speed_m_s=15.0, vel_east_m_s=0.0, vel_north_m_s=15.0,
        va_east_m=0.0, va_north_m=0.0, phase_rad=0.0,
    )  # fmt: skip

    def flown(cfg) -> list[tuple[int, ...]]:
        """UAV 0's conflicts: heard, just after the time-out, and past the climb-out."""
        g = dataclasses.replace(cfg.guidance, homes=((0.0, 0.0), (me.east_m, me.north_m)))
        brain = Brain(0, dataclasses.replace(cfg, guidance=g), no_fire, me)
        timeout, keep = g.neighbour_timeout_s, g.silent_obstacle_s
        out = [brain.step(Observation(t=0.0, pose=me, states=[peer])).conflicts]
        brain.step(Observation(t=timeout + 1.5, pose=me))
        assert 1 not in brain.neighbours  # out of the formation
        out.append(brain.step(Observation(t=timeout + 2.0, pose=me)).conflicts)
        brain.step(Observation(t=keep + 1.0, pose=me))
        out.append(brain.step(Observation(t=keep + 1.1, pose=me)).conflicts)
        return out

    cfg = SMALL.brain_config(2)
    assert cfg.guidance.silent_obstacle_s > cfg.guidance.neighbour_timeout_s
    assert flown(cfg) == [(1,), (1,), ()]
    off = msgspec.structs.replace(
        SMALL, guidance=msgspec.structs.replace(SMALL.guidance, silent_obstacles=False)
    ).brain_config(2)
    assert off.guidance.silent_obstacle_s == 0.0
    assert flown(off) == [(1,), (), ()]
