"""A UAV gone silent (lost, landed, its agent dead) leaves the ground base's coverage figures
and the replayed metrics after ``SILENT_AFTER_S``: its last VA covers nothing."""

from __future__ import annotations

import time

import numpy as np
import pytest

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
