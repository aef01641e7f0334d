"""A UAV's control step (paper sec. 5.3) as compiled calls, for ``brain.Brain``.

Every control step of every UAV runs, in order:

1. ``steer``: the loiter phase, the neighbours within d_n dead-reckoned to now and the
   mean of their phases (``neighbourhood``, eq. 16); VA following (eq. 14-15) or, for a
   patrolling UAV, the fire's edge; the heat climb; the flight phase (``PHASES``); the
   thrust (synchronisation, eq. 17-18, in level flight; pace along the edge); the turn rate.
2. a geofence of polygons (``airspace.fenced_turn``, in Python: shapely's);
3. ``avoid``: a box geofence (``fenced_turn``'s); the fire-safe turn
   (``avoidance.fire_safe_turn``) where no fence had anything to say; the obstacles (those
   neighbours and the silent peers where fmon's failsafe has flown them, ``failsafe``);
   the RVO conflicts (sec. 5.3.3); the turn resolution, held ``AVOID_HOLD_S`` past a
   conflict (``avoidance.resolve_turn``).

4. the attitude command that flies the result (``guidance.attitude_command``).

``step`` runs them all in one call where no geofence of polygons needs Python between them;
else the brain calls ``steer``, the fence, ``avoid`` and the command in turn. The functions
called are the modules' own compiled ones, so a step here is the step they describe; a
step in Python cost a few dozen function calls per UAV.

The brain's constants go in as one vector (``params``, laid out by ``PARAMS``): numba
unboxes an array in a tenth of the time of a tuple of its numbers. Pure: numpy, numba, math.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

from fmon.core import airspace, avoidance, failsafe, guidance
from fmon.core.aircraft import Pose, steady_speed_at
from fmon.core.brain_config import BrainConfig
from fmon.core.neighbourhood import near_pass

_jit = numba.njit(cache=True, nogil=True)

AVOID_HOLD_S = 3.0  #: keep an avoidance heading this long after the last conflict
OFF_STATION = 1.5  #: a UAV farther than this many r_l from its VA is off station
#: a patrolling UAV flies along the fire's edge this far from it (its camera's footprint
#: reaches ~150 m), turning in over ``PATROL_APPROACH_M``, when the edge is within
#: ``PATROL_SEARCH`` r_l of it or of its VA (else it loiters over its VA as before)
PATROL_STANDOFF_M = 90.0
PATROL_APPROACH_M = 80.0
PATROL_SEARCH = 2.0
LEVEL_M = 5.0  #: within this of its target altitude a UAV flies level
#: what a UAV is doing (``Brain.phase``, ``steer``'s code indexes it): on station over its
#: VA, on the way to it, climbing to the mission altitude, climbing away from heat, or
#: descending
PHASES = ("station", "transit", "climb", "heat_climb", "descent")
STATION, TRANSIT, CLIMB, HEAT_CLIMB, DESCENT = range(5)
LEVEL_PHASES = ("station", "transit")  #: synchronisation acts in these (``sync_when_level``)

#: the layout of ``params`` (switches as 0.0 / 1.0)
PARAMS = (
    "loiter_radius_m", "heading_gain", "neighbour_radius_m", "safety_radius_m",
    "rvo_horizon_s", "rvo_clearance_m", "heat_limit_c", "alt_m", "heat_climb_m",
    "offboard_loss_s", "max_bank_rad", "thrust_at_v_min", "v_min_m_s", "v_max_m_s", "cell_m",
    "aug_clear_m", "synchronisation", "sync_when_level", "collision_avoidance",
    "fire_safe_turns", "altitude_gain", "max_pitch_rad", "max_climb_m_s", "speed_tau_s",
    "airspeed_guard",
)  # fmt: skip
(R_L, HEADING_GAIN, D_N, R_S, HORIZON, CLEARANCE, HEAT_LIMIT, ALT, HEAT_CLIMB_M, LOSS_S,
 MAX_BANK, AT_V_MIN, V_MIN, V_MAX, CELL_M, AUG_CLEAR, SYNC, SYNC_LEVEL, AVOID,
 FIRE_SAFE, ALT_GAIN, MAX_PITCH, MAX_CLIMB, SPEED_TAU, GUARD) = range(len(PARAMS))  # fmt: skip


def params(cfg: BrainConfig, aug_clear_m: float) -> npt.NDArray[np.float64]:
    """The constants the steps read, from a brain's config (``PARAMS``);
    ``aug_clear_m``: its maps' ``fire_clearance`` distance."""
    g, plane = cfg.guidance, cfg.limits
    values = {
        **{k: getattr(g, k) for k in PARAMS if hasattr(g, k)},
        **{k: getattr(plane, k) for k in PARAMS if hasattr(plane, k)},
        "rvo_clearance_m": g.rvo_margin * 2.0 * g.safety_radius_m, "cell_m": cfg.maps.grid.cell_m,
        "aug_clear_m": aug_clear_m, "synchronisation": cfg.modules.synchronisation,
        "collision_avoidance": cfg.modules.collision_avoidance,
    }  # fmt: skip
    return np.array([float(values[k]) for k in PARAMS])


@_jit
def steer(p, east, north, alt, yaw, speed, va, va_vel, edge_e, edge_n, t, heat_c, alt_target,
          table, order, count, near_idx, near):  # fmt: skip
    """Step 1 of the module docstring. ``edge_e``, ``edge_n``: the fire's edge to fly along
    (NaN: loiter over the VA ``va``); ``table`` .. ``near``: the brain's ``Neighbourhood``
    (``near_idx``, ``near`` filled). Returns (turn rate, the largest, thrust, phase code,
    altitude target, how many neighbours)."""
    pose = Pose(east, north, alt, yaw, speed)
    motion = guidance.VaMotion(va[0], va[1], va_vel[0], va_vel[1])
    phase = guidance.polar_angle(east, north, va[0], va[1])
    m, mean_phase = near_pass(table, order, count, east, north, p[D_N], t, phase, near_idx, near)
    omega_max = guidance.max_turn_rate(speed, p[MAX_BANK])
    patrol = not math.isnan(edge_e)
    if patrol:
        demand = guidance.follow_edge(pose, edge_e, edge_n, PATROL_STANDOFF_M, PATROL_APPROACH_M)
    else:
        demand = guidance.follow_va(pose, motion, p[R_L], speed / omega_max)
    alt_target = avoidance.heat_altitude(heat_c, p[HEAT_LIMIT], alt, p[ALT], p[HEAT_CLIMB_M],
                                         alt_target)  # fmt: skip
    code = flight_phase(east, north, alt, va[0], va[1], alt_target, p[ALT], p[R_L])
    if patrol:  # no loiter phase to synchronise: keep abreast of the VA
        thrust = guidance.pace_thrust(pose, motion, p[R_L])
    elif p[SYNC] != 0.0 and (code <= TRANSIT or p[SYNC_LEVEL] == 0.0):
        thrust = guidance.thrust_toward(phase, mean_phase)
    else:
        thrust = guidance.THRUST_NOMINAL
    omega = guidance.turn_rate(demand, yaw, p[HEADING_GAIN], omega_max)
    return omega, omega_max, thrust, code, alt_target, m


@_jit
def step(p, east, north, alt, yaw, speed, va, va_vel, edge_e, edge_n, t, heat_c, alt_target,
         table, order, count, near_idx, near, box, silent, homes, fire, aug, times, hold,
         out_ids, airspeed):  # fmt: skip
    """``steer``, ``avoid`` (no fence of polygons: ``box`` or none) and the attitude command
    (``airspeed`` NaN: the ground speed's) in one call, the arguments theirs. Returns (roll,
    pitch, thrust, yaw to command, desired yaw, phase code, altitude target, how many in
    conflict)."""
    omega, omega_max, thrust, code, alt_target, m = steer(
        p, east, north, alt, yaw, speed, va, va_vel, edge_e, edge_n, t, heat_c, alt_target,
        table, order, count, near_idx, near,
    )  # fmt: skip
    omega, yaw_cmd, yaw_des, k = avoid(
        p, east, north, yaw, speed, omega, omega_max, False, box, thrust, t, va[0], va[1],
        near_idx, near, m, silent, homes, fire, aug, times, hold, out_ids,
    )  # fmt: skip
    roll, pitch, thrust = attitude(p, omega, alt, speed, alt_target, thrust, airspeed)
    return roll, pitch, thrust, yaw_cmd, yaw_des, code, alt_target, k


@_jit
def attitude(p, omega, alt, speed, alt_target, thrust, airspeed):
    """``guidance.attitude_command``'s (roll, pitch, thrust) with the brain's constants."""
    return guidance._attitude(
        omega, alt, speed, alt_target, thrust, p[ALT_GAIN], airspeed, p[MAX_BANK], p[MAX_PITCH],
        p[MAX_CLIMB], p[V_MIN], p[V_MAX], p[AT_V_MIN], p[SPEED_TAU], p[GUARD] != 0.0,
    )  # fmt: skip


@_jit
def flight_phase(east, north, alt, va_e, va_n, alt_target, mission_alt, r_l):
    """One of ``PHASES`` (its index): climbing or descending while more than ``LEVEL_M``
    from the target altitude, else on station within ``OFF_STATION`` r_l of the VA."""
    to_go = alt_target - alt
    if to_go > LEVEL_M:
        return HEAT_CLIMB if alt_target > mission_alt + LEVEL_M else CLIMB
    if to_go < -LEVEL_M:
        return DESCENT
    return STATION if math.hypot(east - va_e, north - va_n) <= OFF_STATION * r_l else TRANSIT


@_jit
def avoid(p, east, north, yaw, speed, omega, omega_max, fenced, box, thrust, t, va_e, va_n,
          near_idx, near, m, silent, homes, fire, aug, times, hold, out_ids):  # fmt: skip
    """Step 3 of the module docstring, after ``steer`` (its ``omega``, ``omega_max``,
    ``thrust``, ``m``) and a fence of another shape (``fenced``: whether it chose
    ``omega``); ``box``: a box fence, or empty (``safe_turn``). ``silent``: the silent
    peers' rows (``Neighbourhood.silent_rows``), ``homes`` (H, 2); ``fire``, ``aug``: the
    fire and augmentation maps; ``times``: the RVO horizon's sample times;
    ``hold``: the manoeuvre held, (turn rate or NaN, until), updated. Fills ``out_ids`` with
    the UAVs in conflict; returns (turn rate, yaw to command, desired yaw before avoidance,
    how many in conflict)."""
    omega = safe_turn(p, east, north, yaw, speed, omega, omega_max, fenced, box, va_e, va_n,
                      fire, aug)  # fmt: skip
    gain = p[HEADING_GAIN]
    yaw_des = guidance.wrap(yaw + omega / gain)
    ids, nb = near_idx[:m], near[:m]
    if silent.shape[0] > 0:  # the silent peers, where the failsafe has flown them
        rows = np.empty((silent.shape[0], 5))
        found = failsafe._orphans(silent, east, north, t, p[D_N], homes, p[LOSS_S], rows)
        if found.shape[0] > 0:
            orphan_ids = np.empty(found.shape[0], dtype=np.int64)
            for k in range(found.shape[0]):
                orphan_ids[k] = int(silent[found[k], 0])
            ids = np.concatenate((ids, orphan_ids))
            nb = np.concatenate((nb, rows[: found.shape[0]]))
    speed_des = steady_speed_at(thrust, p[AT_V_MIN], p[V_MIN], p[V_MAX])
    conflicts = avoidance._conflicts(
        nb, east, north, speed * math.cos(yaw), speed * math.sin(yaw),
        speed_des * math.cos(yaw_des), speed_des * math.sin(yaw_des), 2.0 * p[R_S], p[HORIZON],
    )  # fmt: skip
    k = conflicts.shape[0]
    for j in range(k):
        out_ids[j] = ids[conflicts[j]]
    if p[AVOID] == 0.0:
        return omega, yaw_des, yaw_des, k
    holding = t < hold[1]
    if not (k or holding):
        return omega, yaw_des, yaw_des, k
    if k:
        hold[1] = t + AVOID_HOLD_S
    chosen = omega
    if nb.shape[0] > 0:  # none: holding a manoeuvre after the neighbour has left d_n
        held = hold[0] if holding else math.nan
        args = (east, north, yaw, speed, omega, held, omega_max, nb, times, p[CLEARANCE])
        if p[FIRE_SAFE] != 0.0:
            chosen, _ = avoidance._resolve(*args, fire, p[CELL_M])
        else:
            chosen, _ = avoidance._resolve(*args, avoidance._NO_FIRE, 0.0)
    hold[0] = chosen if chosen != omega else math.nan
    if chosen == omega:
        return omega, yaw_des, yaw_des, k
    return chosen, guidance.wrap(yaw + chosen / gain), yaw_des, k


@_jit
def safe_turn(p, east, north, yaw, speed, omega, omega_max, fenced, box, va_e, va_n, fire, aug):
    """The turn rate nearest ``omega`` that keeps the UAV in its airspace and, where the
    fence has nothing to say, off known fire: a box fence (4,) checked here
    (``airspace.fenced_turn``; empty: none, or ``fenced``, another shape's chose
    ``omega``), then the fire-safe turn (``avoidance.fire_safe_turn``) towards the VA
    (``va_e``, ``va_n``) when the UAV is off station in the augmentation map ``aug``."""
    if box.shape[0] == 4 and not fenced:
        args = (east, north, yaw, speed, omega, omega_max, box[0], box[1], box[2], box[3])
        if p[FIRE_SAFE] != 0.0:
            chosen = airspace._box_fenced(*args, fire, p[CELL_M])
        else:
            chosen = airspace._box_fenced(*args, avoidance._NO_FIRE, 0.0)
        if not math.isnan(chosen):
            return chosen
    if fenced or p[FIRE_SAFE] == 0.0:
        return omega
    ge = gn = math.nan
    if math.hypot(east - va_e, north - va_n) > OFF_STATION * p[R_L]:  # off station
        r, c = math.floor(north / p[CELL_M]), math.floor(east / p[CELL_M])
        if 0 <= r < aug.shape[0] and 0 <= c < aug.shape[1] and aug[r, c]:
            ge, gn = va_e, va_n  # by the fire: make for the VA
    return avoidance._fire_safe(east, north, yaw, speed, omega, omega_max, fire, p[CELL_M],
                                aug, p[AUG_CLEAR], ge, gn)  # fmt: skip
