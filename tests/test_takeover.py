"""A plane a ground station took (its states say mode "operator", ``agent.flight.Takeover``)
is out of the formation for its peers: its VA pushes none of theirs, while its position
stays an obstacle."""

from __future__ import annotations

import math

import numpy as np
from conftest import disc_fire

from fmon import mission
from fmon.core.aircraft import Pose
from fmon.core.brain import Brain, Observation
from fmon.core.messages import UavState

SMALL = mission.load("small")


def _neighbour(mode: str, va: tuple[float, float], t: float) -> UavState:
    return UavState(
        uav=1, seq=int(t * 10) + 1, t=t, east_m=va[0] + 150.0, north_m=va[1], alt_m=300.0,
        yaw_rad=math.pi / 2, speed_m_s=20.0, vel_east_m_s=0.0, vel_north_m_s=20.0,
        va_east_m=va[0], va_north_m=va[1], phase_rad=0.0, mode=mode,
    )  # fmt: skip


def _va_after(mode: str) -> tuple[np.ndarray, np.ndarray, Brain]:
    """Where UAV 0's VA goes in 20 s with a neighbour's VA sitting 50 m east of where it
    starts (both outside the augmentation map of a small fire, within reach of it)."""
    cfg = SMALL.brain_config(2)
    fire = disc_fire(SMALL, 20.0)
    c = SMALL.grid.width_m / 2
    start = Pose(c - 250.0, c, 300.0, math.pi / 2, 20.0)
    brain = Brain(0, cfg, fire, start)
    va0 = brain.va.copy()
    near = (float(va0[0]) + 50.0, float(va0[1]))
    t = 0.0
    while t < 20.0:
        t += 0.1
        brain.step(Observation(t=t, pose=start, states=[_neighbour(mode, near, t)]))
    return va0, brain.va.copy(), brain


def test_an_operators_plane_pushes_no_va_but_a_formation_plane_does() -> None:
    va0, pushed, _ = _va_after("formation")
    _, free, brain = _va_after("operator")
    other = va0 + np.array([50.0, 0.0])  # where the neighbour's VA stays
    # a formation neighbour's VA pushes this one away (eq. 6-8); an operator's does not
    assert np.linalg.norm(pushed - other) > np.linalg.norm(free - other) + 30.0
    assert 1 in brain.neighbours  # still heard: an obstacle for avoidance
