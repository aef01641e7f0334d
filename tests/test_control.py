"""The compiled control step (``fmon/core/control.py``) against its Python transcription
(``tests/reference_control.py``) on random scenes: a UAV anywhere over a small mission's
fire, its VA near it, heat, neighbours heard and gone silent, a manoeuvre held or not, a
fire edge to patrol; with fmon's defaults and with the paper's profile (no fire-safe turns,
synchronisation at any altitude), with and without each module of table 2, by the fire
and by the area's geofence."""

from __future__ import annotations

import dataclasses
import functools
import math

import msgspec
import numpy as np
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference_control import Held, control

from fmon import mission
from fmon.core import airspace, fire_spread, guidance
from fmon.core.brain import Brain, Observation, Pose
from fmon.core.messages import UavState
from fmon.core.neighbourhood import StateBlock


@functools.cache
def _mission(profile: str, collision_avoidance: bool, synchronisation: bool) -> mission.Mission:
    m = mission.load("small")
    if profile == "paper":
        m = mission.paper_profile(m)
    modules = msgspec.structs.replace(
        m.modules, collision_avoidance=collision_avoidance, synchronisation=synchronisation
    )  # fmt: skip
    return msgspec.structs.replace(m, modules=modules)


@functools.cache
def _first_fire(profile: str) -> np.ndarray:
    m = _mission(profile, True, True)
    return fire_spread.initial_fire(m.grid, m.fire_start, np.random.default_rng(0)).on_fire


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    profile=st.sampled_from(["fmon", "paper"]), avoid=st.booleans(), sync=st.booleans(),
    patrol=st.booleans(), peers=st.integers(0, 6), hold=st.booleans(),
    seed=st.integers(0, 2**32 - 1), shape=st.booleans(), airspeed=st.booleans(),
)  # fmt: skip
def test_the_compiled_step_is_the_python_step(
    profile, avoid, sync, patrol, peers, hold, seed, shape, airspeed
):  # fmt: skip
    # the numbers from a seed: hypothesis's floats crowd their bounds, far from the fire
    rng = np.random.default_rng(seed)
    m = _mission(profile, avoid, sync)
    cfg = m.brain_config()
    if (
        shape and cfg.formation.inside_fence is not None
    ):  # a fence of polygons (shapely's, between the compiled steps): a corner cut off
        lo_e, lo_n, hi_e, hi_n = cfg.formation.inside_fence.box
        cut = shapely.Polygon([(lo_e, lo_n), (hi_e - 300.0, lo_n), (hi_e, lo_n + 300.0),
                               (hi_e, hi_n), (lo_e, hi_n)])  # fmt: skip
        fence = airspace.ShapeFence(cut)
        cfg = dataclasses.replace(
            cfg, formation=dataclasses.replace(cfg.formation, inside_fence=fence)
        )
    g = cfg.guidance
    near_fire = rng.uniform(300.0, 700.0, 2)  # the fire is at the centre of the 1 km area
    if rng.random() < 0.5:  # or by the area's edge: its geofence
        near_fire[rng.integers(2)] = rng.choice([rng.uniform(0.0, 180.0), rng.uniform(820.0, 1e3)])
    level = rng.uniform(-4.0, 4.0) * (1.0 if rng.random() < 0.5 else 20.0)  # often level
    p = Pose(*near_fire, g.alt_m + level, rng.uniform(-math.pi, math.pi), rng.uniform(14.0, 26.0))
    va_off, va_vel = rng.uniform(-500.0, 500.0, 2), rng.uniform(-25.0, 25.0, 2)
    heat, alt_target = rng.uniform(20.0, 150.0), g.alt_m + rng.uniform(0.0, 70.0)
    # offset east, north, yaw, speed, age, phase, silent
    peers = [(*rng.uniform(-400.0, 400.0, 2), rng.uniform(-math.pi, math.pi),
              rng.uniform(14.0, 26.0), rng.uniform(0.0, 12.0), rng.uniform(-math.pi, math.pi),
              rng.random() < 0.3) for _ in range(peers)]  # fmt: skip
    hold, hold_for = (rng.uniform(-0.4, 0.4) if hold else None), rng.uniform(-3.0, 3.0)
    brain = Brain(0, cfg, _first_fire(profile), p)
    t = 100.0
    loud = [q for q in peers if not q[6]]
    for k, (de, dn, yaw, speed, age, phase, silent) in enumerate(peers, start=1):
        state = UavState(
            uav=k, seq=1, t=t - age - (g.neighbour_timeout_s + 1.0 if silent else 0.0),
            east_m=p.east_m + de, north_m=p.north_m + dn, alt_m=p.alt_m, yaw_rad=yaw,
            speed_m_s=speed, vel_east_m_s=speed * math.cos(yaw),
            vel_north_m_s=speed * math.sin(yaw), va_east_m=p.east_m + de, va_north_m=p.north_m,
            phase_rad=phase,
        )  # fmt: skip
        brain._nearby.take(StateBlock([state]), None, state.t if silent else t)
    brain._nearby.sweep(t, g.neighbour_timeout_s, g.silent_obstacle_s or 60.0)
    assert brain._nearby.count == len(loud)
    brain.va = np.array([p.east_m + va_off[0], p.north_m + va_off[1]])
    brain.va_vel = va_vel
    brain.alt_target_m = alt_target
    brain.patrolling = patrol
    until = t + hold_for
    brain._hold[:] = (math.nan if hold is None else hold, until)
    held = Held(alt_target, hold, until)
    brain._aim(p)  # the edge to fly along, as the brain's ``prepare`` takes it
    edge = brain._edge(p.east_m, p.north_m) if patrol else None
    edge = None if edge is None or math.isnan(edge[0]) else edge

    air = rng.uniform(14.0, 30.0) if airspeed else None  # the autopilot's (wind)
    command, conflicts, yaw_des = brain._control(
        Observation(t=t, pose=p, heat_c=heat, airspeed_m_s=air)
    )  # fmt: skip
    want = control(cfg, brain.maps, brain._nearby, brain._homes, held, p, t, heat,
                   tuple(brain.va.tolist()), tuple(va_vel.tolist()), edge)  # fmt: skip

    assert (conflicts, yaw_des, command.yaw_rad) == (want.conflicts, want.yaw_des, want.yaw_cmd)
    assert (brain.phase, brain.alt_target_m) == (want.phase, held.alt_target_m)
    assert command == guidance.attitude_command(
        want.omega, p, held.alt_target_m, want.yaw_cmd, want.thrust, cfg.limits,
        g.altitude_gain, air,
    )  # fmt: skip
    held_omega = math.nan if held.avoid_omega is None else held.avoid_omega
    assert np.array_equal(brain._hold, [held_omega, held.avoid_until], equal_nan=True)
