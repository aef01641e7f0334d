"""The reference transcription of a UAV's control step (paper sec. 5.3), in Python.

The brain's step as it was written before it ran as ``fmon/core/control.py``'s two compiled
calls: one guidance or avoidance function after another, the manoeuvre held in plain
attributes. ``tests/test_control.py`` holds the compiled step to it on random scenes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from fmon.core import airspace, avoidance, failsafe, guidance
from fmon.core.aircraft import Pose
from fmon.core.brain_config import BrainConfig
from fmon.core.control import (
    AVOID_HOLD_S,
    LEVEL_M,
    LEVEL_PHASES,
    OFF_STATION,
    PATROL_APPROACH_M,
    PATROL_STANDOFF_M,
)
from fmon.core.fire_map import FireMaps
from fmon.core.neighbourhood import Neighbourhood


@dataclass
class Held:
    """The state a control step carries to the next."""

    alt_target_m: float
    avoid_omega: float | None = None
    avoid_until: float = -math.inf


@dataclass
class Outcome:
    omega: float
    yaw_cmd: float
    yaw_des: float
    thrust: float
    phase: str
    conflicts: tuple[int, ...]


def control(
    cfg: BrainConfig, maps: FireMaps, nearby: Neighbourhood, homes: npt.NDArray[np.float64],
    held: Held, pose: Pose, t: float, heat_c: float, va: tuple[float, float],
    va_vel: tuple[float, float], edge: tuple[float, float] | None,
) -> Outcome:  # fmt: skip
    """One control step; ``held`` is updated."""
    plane, g = cfg.limits, cfg.guidance
    east, north, alt, yaw, speed = pose
    va_e, va_n = va
    phase = guidance.polar_angle(east, north, va_e, va_n)
    near_ids, near, mean_phase = nearby.near(east, north, g.neighbour_radius_m, t, phase)
    omega_max = guidance.max_turn_rate(speed, plane.max_bank_rad)
    motion = guidance.VaMotion(va_e, va_n, *va_vel)
    if edge is None:
        demand = guidance.follow_va(pose, motion, g.loiter_radius_m, speed / omega_max)
    else:
        demand = guidance.follow_edge(pose, *edge, PATROL_STANDOFF_M, PATROL_APPROACH_M)
    held.alt_target_m = avoidance.heat_altitude(
        heat_c, g.heat_limit_c, alt, g.alt_m, g.heat_climb_m, held.alt_target_m
    )  # fmt: skip
    flight = _phase(cfg, held.alt_target_m, east, north, alt, va_e, va_n)
    if edge is not None:
        thrust = guidance.pace_thrust(pose, motion, g.loiter_radius_m)
    elif cfg.modules.synchronisation and (flight in LEVEL_PHASES or not g.sync_when_level):
        thrust = guidance.thrust_toward(phase, mean_phase)
    else:
        thrust = guidance.THRUST_NOMINAL
    omega = guidance.turn_rate(demand, yaw, g.heading_gain, omega_max)
    omega = _safe_turn(cfg, maps, pose, omega, omega_max, va)
    yaw_des = guidance.wrap(yaw + omega / g.heading_gain)
    ids, neighbours = near_ids, near
    if nearby.any_silent:
        orphan_ids, orphans = failsafe.orphans_near(
            nearby.silent_rows(), east, north, t, g.neighbour_radius_m, homes, g.offboard_loss_s
        )  # fmt: skip
        if len(orphans):
            ids, neighbours = np.concatenate([ids, orphan_ids]), np.concatenate([near, orphans])
    in_conflict = avoidance.rvo_conflicts(
        pose, yaw_des, plane.steady_speed(thrust), neighbours, g.safety_radius_m, g.rvo_horizon_s
    )  # fmt: skip
    conflicts = tuple(ids[in_conflict].tolist()) if len(in_conflict) else ()
    yaw_cmd = yaw_des
    if cfg.modules.collision_avoidance:
        avoided = _resolve(cfg, maps, held, t, pose, omega, omega_max, conflicts, neighbours)
        if avoided != omega:
            omega = avoided
            yaw_cmd = guidance.wrap(yaw + omega / g.heading_gain)
    return Outcome(omega, yaw_cmd, yaw_des, thrust, flight, conflicts)


def _phase(
    cfg: BrainConfig, alt_target: float, east: float, north: float, alt: float, va_e: float,
    va_n: float,
) -> str:  # fmt: skip
    to_go = alt_target - alt
    if to_go > LEVEL_M:
        return "heat_climb" if alt_target > cfg.guidance.alt_m + LEVEL_M else "climb"
    if to_go < -LEVEL_M:
        return "descent"
    d = math.hypot(east - va_e, north - va_n)
    return "station" if d <= OFF_STATION * cfg.guidance.loiter_radius_m else "transit"


def _fire_grid(cfg: BrainConfig, maps: FireMaps) -> avoidance.FireGrid | None:
    if not cfg.guidance.fire_safe_turns:
        return None
    return avoidance.FireGrid(maps.fire, cfg.maps.grid.cell_m)


def _safe_turn(
    cfg: BrainConfig, maps: FireMaps, pose: Pose, omega: float, omega_max: float,
    va: tuple[float, float],
) -> float:  # fmt: skip
    fence, fire = cfg.formation.inside_fence, _fire_grid(cfg, maps)
    if fence is not None:
        fenced = _fenced(pose, omega, omega_max, fence, fire)
        if fenced is not None:
            return fenced
    if fire is None:
        return omega
    goal, off = None, OFF_STATION * cfg.guidance.loiter_radius_m
    if math.hypot(pose.east_m - va[0], pose.north_m - va[1]) > off:
        goal = va if maps.augmented_at(pose.east_m, pose.north_m) else None
    return avoidance.fire_safe_turn(pose, omega, omega_max, fire, *maps.fire_clearance(), goal)


def _resolve(
    cfg: BrainConfig, maps: FireMaps, held: Held, t: float, pose: Pose, omega: float,
    omega_max: float, conflicts: tuple[int, ...], neighbours: npt.NDArray[np.float64],
) -> float:  # fmt: skip
    holding = t < held.avoid_until
    if not (conflicts or holding):
        return omega
    if conflicts:
        held.avoid_until = t + AVOID_HOLD_S
    g = cfg.guidance
    choice = avoidance.resolve_turn(
        pose, omega, omega_max, neighbours, g.rvo_margin * 2.0 * g.safety_radius_m,
        g.rvo_horizon_s, held.avoid_omega if holding else None, _fire_grid(cfg, maps),
    )  # fmt: skip
    held.avoid_omega = choice.omega if choice.omega != omega else None
    return choice.omega


def _fenced(
    pose: Pose, omega_des: float, omega_max: float, fence: airspace.Fence,
    fire_grid: avoidance.FireGrid | None,
) -> float | None:  # fmt: skip
    """``airspace.fenced_turn`` in numpy over the fence's own ``outside``."""
    east, north, _, yaw, speed = pose
    if fence.far_inside(east, north, speed * float(airspace.FENCE_LOOKAHEAD_S[-1])):
        return None
    cand = np.concatenate([[omega_des], avoidance._TURN_STEPS * omega_max])
    e, n = avoidance._turns(east, north, yaw, speed, cand, airspace.FENCE_LOOKAHEAD_S)
    out = fence.outside(e, n).sum(axis=1)
    if out[0] == 0:
        return None
    if fire_grid is not None:
        fe, fn = avoidance._turns(east, north, yaw, speed, cand, avoidance.FIRE_LOOKAHEAD_S)
        out = out + avoidance._hits(fe, fn, *fire_grid)
    return float(cand[np.lexsort((np.abs(cand - omega_des), out))[0]])
