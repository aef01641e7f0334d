"""What the ground base and ``fmon monitor`` show on a real flight, with no world sim: the
fire the team knows (the first fire and the UAVs' maps) and the coverage against it, each
figure saying what it is measured against."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import disc_fire

from fmon import mission
from fmon.core import messages, metrics
from fmon.core.fire_map import FireMaps
from fmon.groundbase.base import Watch
from fmon.groundbase.monitor import caption

SMALL = mission.load("small")


def _snapshot(uav: int, fire: np.ndarray, seq: int = 1) -> bytes:
    bits = messages.pack_map(fire)
    return messages.encode(messages.MapSnapshot(
        uav=uav, seq=seq, t=1.0, bits=bits, cells=int(fire.sum()),
        digest=messages.bits_digest(bits),
    ))  # fmt: skip


def _state(uav: int, va: tuple[float, float]) -> bytes:
    return messages.encode(messages.UavState(
        uav=uav, seq=1, t=1.0, east_m=va[0], north_m=va[1], alt_m=120.0, yaw_rad=0.0,
        speed_m_s=15.0, vel_east_m_s=15.0, vel_north_m_s=0.0, va_east_m=va[0],
        va_north_m=va[1], phase_rad=0.0,
    ))  # fmt: skip


def test_the_known_fire_is_the_first_fire_and_every_uavs_map_united() -> None:
    first = disc_fire(SMALL, 5.0)
    watch = Watch(first=first)
    assert watch.known(SMALL) == (int(first.sum()), None)  # no UAV heard yet
    grown = disc_fire(SMALL, 7.0)
    east = np.zeros_like(first)
    east[48:52, 70:74] = True  # a spot fire only UAV 1 saw
    assert watch.see("fmon/m/map/0", _snapshot(0, grown))
    assert watch.see("fmon/m/map/1", _snapshot(1, first | east))
    union = grown | east
    assert watch.known_fire().sum() == union.sum()
    va = (SMALL.grid.width_m / 2, SMALL.grid.height_m / 2 + 150.0)
    assert watch.see("fmon/m/state/0", _state(0, va))
    cells, cov = watch.known(SMALL)
    assert cells == int(union.sum())
    area = metrics.LiveArea(SMALL.grid, FireMaps(SMALL.grid, SMALL.map_radii, union)).area
    assert cov == pytest.approx(float(area.share(area.within(np.array([va]), SMALL.r_cov_m))))
    assert 0.0 < cov < 1.0


def test_each_figure_says_what_it_is_measured_against() -> None:
    watch = Watch(first=disc_fire(SMALL, 5.0))
    text = caption(watch, SMALL, 12.0)
    assert "(the team's maps)" in text
    assert "true fire and coverage: need a world sim" in text
    truth = disc_fire(SMALL, 6.0)
    watch.truth = messages.Truth(uav=messages.WORLD, seq=1, t=1.0,
                                 bits=messages.pack_map(truth), fire_updates=1, collisions=0,
                                 min_separation_m=100.0)  # fmt: skip
    text = caption(watch, SMALL, 13.0)
    assert f"true fire {int(truth.sum())} cells" in text
    assert "(world sim)" in text
