"""Collision and fire avoidance (paper sec. 5.3.3).

Conflict detection is the paper's: 2D reciprocal velocity obstacles (van den Berg, Lin and
Manocha 2008). For a neighbour j (within d_n) with position p_j and velocity v_j, a velocity
v' of UAV i lies in RVO_ij when the relative velocity ``2 v' - v_i - v_j`` (each UAV taking
half of the avoidance) brings the two safety discs (radius r_s each, so the centres within
2 r_s) into contact within the time horizon ``tau``. A finite horizon is our addition:
without one, every pair of loitering UAVs whose circles ever line up is in permanent
"conflict". The UAV is in conflict with j when its desired velocity (desired yaw and the
speed the desired thrust gives) lies in RVO_ij; the metrics count these.

Resolution departs from the paper, which flies the heading nearest the desired one outside
every RVO cone. That assumes the velocity can jump to a new heading; a fixed wing needs
seconds to turn, and in the 8-UAV runs two planes crossing in a crowd met while both were
"avoiding", choosing cone edges they could not reach in time and flipping sides
(``resolve_turn``; docs/results/readings.md). Instead
the UAV samples turn rates it can fly, predicts each as an arc over the horizon against
each neighbour's own predicted arc, and flies the one nearest its desired turn rate whose
closest approach keeps ``margin * 2 r_s`` -- holding that choice for a few seconds after
the conflict ends, and breaking ties with a right turn (the rule of the air).

Fire: a UAV does not turn onto an arc that crosses fire it knows of (``fire_safe_turn``),
unless it is off station by the fire: then it heads for its VA over as little fire as it
can; a conflict is resolved, among the collision-free turns, by those crossing least fire
(both beyond the paper). A thermometer reading above the platform's limit makes it climb
until it is safe (``heat_altitude``), as the paper resolves heat vertically.

Neighbours come as (M, 5) rows of where each is now (east, north), its velocity (east,
north) and its turn rate, from its state messages (``neighbourhood.Neighbourhood.near``,
``failsafe.orphans_near``). Pure: numpy, numba and math only.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
import numpy.typing as npt

from fmon.core.aircraft import Pose

_jit = numba.njit(cache=True, nogil=True)


@_jit
def _contact_within(
    px: float, py: float, ux: float, uy: float, radius: float, horizon: float
) -> bool:
    """Scalar ``time_to_contact(p, u, radius) <= horizon`` for one pair (the hot path)."""
    c = px * px + py * py - radius * radius
    if c <= 0.0:
        return True
    b = ux * px + uy * py
    if b <= 0.0:
        return False
    a = ux * ux + uy * uy
    disc = b * b - a * c
    return disc >= 0.0 and (b - math.sqrt(disc)) / a <= horizon


class FireGrid(NamedTuple):
    """A fire map and the size of its cells, for the checks of arcs against fire."""

    fire: npt.NDArray[np.bool_]
    cell_m: float


def rvo_conflicts(
    pose: Pose, yaw_des: float, speed_des: float, neighbours: npt.NDArray[np.float64],
    safety_radius_m: float, horizon_s: float,
) -> npt.NDArray[np.int64]:  # fmt: skip
    """The indices of the neighbours (neighbour rows: module docstring) whose reciprocal
    velocity obstacle holds the desired velocity (sec. 5.3.3).

    ``2 v' - v_i - v_j`` (``v_i`` the UAV's velocity now, along its yaw) brings the safety
    discs (centres within 2 r_s) into contact within ``horizon_s``: the paper's conflict,
    counted by the metrics.
    """
    east, north, _, yaw, speed = pose
    return _conflicts(
        neighbours, east, north, speed * math.cos(yaw), speed * math.sin(yaw),
        speed_des * math.cos(yaw_des), speed_des * math.sin(yaw_des), 2.0 * safety_radius_m,
        horizon_s,
    )  # fmt: skip


@_jit
def _conflicts(nb, east, north, vel_east, vel_north, vx, vy, radius, horizon):
    out = np.empty(nb.shape[0], dtype=np.int64)
    m = 0
    for j in range(nb.shape[0]):
        if _contact_within(nb[j, 0] - east, nb[j, 1] - north,
                           2 * vx - vel_east - nb[j, 2], 2 * vy - vel_north - nb[j, 3],
                           radius, horizon):  # fmt: skip
            out[m] = j
            m += 1
    return out[:m]


@_jit
def _arc_point(
    e: float, n: float, yaw: float, v: float, w: float, t: float
) -> tuple[float, float]:  # fmt: skip
    """Where a plane flying a constant-rate turn is after ``t`` (eq. 1)."""
    if abs(w) < 1e-6:
        return e + v * math.cos(yaw) * t, n + v * math.sin(yaw) * t
    radius = v / w  # signed turn radius
    heading = yaw + w * t
    return (e + radius * (math.sin(heading) - math.sin(yaw)),
            n - radius * (math.cos(heading) - math.cos(yaw)))  # fmt: skip


#: below this turn rate (rad/s; a radius of 2 km at 20 m/s) ``_walk`` takes each point's
#: sines: a step's rounding, times the radius, would reach a few nanometres
WALK_MIN_RATE = 1e-2


@_jit
def _walk(e, n, yaw, v, w, t, out_e, out_n):
    """Fills ``out_e``, ``out_n`` with ``_arc_point`` at each of the evenly spaced times
    ``t``: the heading's unit vector turned by ``w dt`` a step, four products a point
    instead of two sines and cosines (the same arc to rounding: a step errs by an ulp, a
    point by picometres at the radius of ``WALK_MIN_RATE``)."""
    if abs(w) < WALK_MIN_RATE:  # a wide turn: its radius would magnify a step's error
        for k in range(t.shape[0]):
            out_e[k], out_n[k] = _arc_point(e, n, yaw, v, w, t[k])
        return
    radius = v / w  # signed turn radius
    cos0, sin0 = math.cos(yaw), math.sin(yaw)
    heading = yaw + w * t[0]
    c, s = math.cos(heading), math.sin(heading)  # the heading's unit vector, turned a step
    turn = w * (t[1] - t[0]) if t.shape[0] > 1 else 0.0
    step_c, step_s = math.cos(turn), math.sin(turn)
    for k in range(t.shape[0]):
        out_e[k] = e + radius * (s - sin0)
        out_n[k] = n - radius * (c - cos0)
        c, s = c * step_c - s * step_s, c * step_s + s * step_c


@_jit
def _turns(east, north, yaw, speed, omegas, t):
    """(K, S) positions at the times ``t`` of one plane trying each of the turn rates
    ``omegas`` (``_arc_point``)."""
    out_e, out_n = np.empty((omegas.shape[0], t.shape[0])), np.empty((omegas.shape[0], t.shape[0]))
    for i in range(omegas.shape[0]):
        for k in range(t.shape[0]):
            out_e[i, k], out_n[i, k] = _arc_point(east, north, yaw, speed, omegas[i], t[k])
    return out_e, out_n


@functools.cache
def horizon_times(horizon_s: float) -> npt.NDArray[np.float64]:
    """Sample times of a conflict prediction over ``horizon_s`` (every 0.5 s), read-only."""
    t = np.linspace(0.5, horizon_s, max(2, int(2 * horizon_s)))
    t.flags.writeable = False
    return t


_TURN_STEPS = np.linspace(-1.0, 1.0, 21)  #: sampled turn rates, as fractions of the maximum


@dataclass(frozen=True, slots=True)
class TurnChoice:
    """The outcome of the turn-rate resolution."""

    omega: float  #: turn rate to fly, rad/s (positive anticlockwise)
    clearance_m: float  #: predicted closest approach over the horizon with that turn rate


def resolve_turn(
    pose: Pose, omega_des: float, omega_max: float, neighbours: npt.NDArray[np.float64],
    clearance_m: float, horizon_s: float, hold_omega: float | None = None,
    fire_grid: FireGrid | None = None,
) -> TurnChoice:  # fmt: skip
    """Conflict resolution for a fixed wing: the reachable turn rate nearest the desired one
    (the module's note says why not the paper's heading outside the cones).

    Each candidate turn rate in [-omega_max, omega_max] is flown forward as an arc over the
    horizon against every neighbour's own arc (its estimated turn rate; ``neighbours``:
    neighbour rows); the UAV keeps the candidate nearest ``omega_des`` whose closest
    approach stays above ``clearance_m`` (``_nearest_safe``; ``fire_grid``, the UAV's fire
    map, ranks them by fire crossed). The desired rate, then ``hold_omega`` (the last
    choice, kept while safe and, given a fire map, off it) are tried before the sampled
    ones (most calls stop there; a candidate's clearance is the same in either batch).
    """
    if len(neighbours) == 0:  # e.g. holding a manoeuvre after the neighbour has left d_n
        return TurnChoice(omega_des, math.inf)
    east, north, _, yaw, speed = pose
    fire, cell_m = fire_grid if fire_grid is not None else (_NO_FIRE, 0.0)
    omega, clearance = _resolve(
        east, north, yaw, speed, omega_des, math.nan if hold_omega is None else hold_omega,
        omega_max, neighbours, horizon_times(horizon_s), clearance_m, fire, cell_m,
    )  # fmt: skip
    return TurnChoice(omega, clearance)


_NO_FIRE = np.zeros((0, 0), dtype=np.bool_)  #: no fire map (``resolve_turn``)


@_jit
def _resolve(east, north, yaw, speed, omega_des, hold, omega_max, nb, t, clearance, fire, cell_m):
    """``resolve_turn`` in one compiled call: (turn rate, its closest approach). ``hold``:
    NaN when there is none; ``fire``: empty when there is no fire map."""
    nb_e, nb_n = _neighbour_arcs(nb, t)
    nb_e, nb_n, bound = _nearest_first(east, north, speed, t, nb_e, nb_n)
    has_hold = not math.isnan(hold)
    first = np.array([omega_des, hold]) if has_hold else np.array([omega_des])
    # the approaches below the clearance need not be known exactly until no rate is safe
    closest = _closest(east, north, yaw, speed, first, t, nb_e, nb_n, bound, clearance)
    if closest[0] >= clearance:
        return omega_des, closest[0]
    if has_hold and closest[1] >= clearance and (
        fire.size == 0 or _arc_clear(east, north, yaw, speed, hold, fire, cell_m)
    ):  # fmt: skip
        return hold, closest[1]
    steps = _TURN_STEPS * omega_max
    cand = np.concatenate((first, steps))
    closest = np.concatenate(
        (closest, _closest(east, north, yaw, speed, steps, t, nb_e, nb_n, bound, clearance))
    )
    if not (closest >= clearance).any():  # none safe: the largest approach, exactly
        closest = _closest(east, north, yaw, speed, cand, t, nb_e, nb_n, bound, -1.0)
    hits = np.zeros(cand.shape[0], dtype=np.int64)
    if fire.size > 0 and (closest >= clearance).any():
        hits = _hits(*_turns(east, north, yaw, speed, cand, FIRE_LOOKAHEAD_S), fire, cell_m)
    best = _nearest_safe(cand, closest, clearance, omega_des, hits)
    return cand[best], closest[best]


@_jit
def _neighbour_arcs(nb, t):
    """(M, S) east and north of each neighbour's predicted arc (rows of ``nb``: east, north,
    velocity east, north, turn rate) at the evenly spaced times ``t`` (``_walk``)."""
    out_e, out_n = np.empty((nb.shape[0], t.shape[0])), np.empty((nb.shape[0], t.shape[0]))
    for j in range(nb.shape[0]):
        yaw = math.atan2(nb[j, 3], nb[j, 2])
        v = math.hypot(nb[j, 2], nb[j, 3])
        _walk(nb[j, 0], nb[j, 1], yaw, v, nb[j, 4], t, out_e[j], out_n[j])
    return out_e, out_n


@_jit
def _nearest_first(east, north, speed, t, nb_e, nb_n):
    """The neighbours' arcs (M, S) reordered by ``bound``, ascending, and ``bound``: per
    neighbour, how near any arc of the UAV at ``speed`` could come to it over the times
    ``t``: the least distance of its arc from the UAV's position now, less the farthest the
    UAV flies (an arc's chord is at most its length), less a millimetre for rounding."""
    bound = np.empty(nb_e.shape[0])
    reach = speed * t[-1] + 1e-3
    for j in range(nb_e.shape[0]):
        low = math.inf
        for k in range(t.shape[0]):
            de, dn = nb_e[j, k] - east, nb_n[j, k] - north
            low = min(low, de * de + dn * dn)
        bound[j] = math.sqrt(low) - reach
    order = np.argsort(bound)
    return nb_e[order], nb_n[order], bound[order]


@_jit
def _closest(east, north, yaw, speed, omegas, t, nb_e, nb_n, bound, stop):
    """(K,): per turn rate of ``omegas``, the closest approach over the evenly spaced times
    ``t`` of its arc (``_walk``) to the neighbours' arcs ``nb_e``, ``nb_n`` (M, S), at equal
    times (the least squared gap, one square root per rate). The neighbours come nearest
    ``bound`` first (``_nearest_first``): once one's bound is past the closest approach so
    far, so are the rest's, and the approach is the closest. A rate whose approach falls
    below ``stop`` stops there: its value is then some approach closer than ``stop``, not
    the closest (``stop`` < 0: every value exact)."""
    out = np.empty(omegas.shape[0])
    cut = stop * stop if stop > 0.0 else -1.0
    own_e, own_n = np.empty(t.shape[0]), np.empty(t.shape[0])
    for i in range(omegas.shape[0]):
        _walk(east, north, yaw, speed, omegas[i], t, own_e, own_n)
        best = math.inf
        for j in range(nb_e.shape[0]):
            if bound[j] > 0.0 and bound[j] * bound[j] > best:
                break  # no later neighbour comes nearer than the nearest so far
            for k in range(t.shape[0]):
                de, dn = own_e[k] - nb_e[j, k], own_n[k] - nb_n[j, k]
                gap = de * de + dn * dn
                if gap < best:
                    best = gap
            if best < cut and math.sqrt(best) < stop:
                break
        out[i] = math.sqrt(best)
    return out


@_jit
def _nearest_safe(cand, closest, clearance, omega_des, hits):
    """Index of the turn rate to fly among ``cand``: of the safe ones (closest approach at
    least ``clearance``), those crossing the fewest fire cells (``hits``), then the one
    nearest ``omega_des``, ties to the right (clockwise) turn; with none safe, the largest
    ``closest`` approach. Collisions come first: a turn over fire is taken when it is the
    only safe one."""
    best, best_key = -1, math.inf
    for i in range(cand.shape[0]):
        if closest[i] >= clearance:
            # |difference| < 2 omega_max, far below the 1e3 a fire hit adds
            key = abs(cand[i] - omega_des) + 1e-6 * cand[i] + 1e3 * hits[i]
            if key < best_key:
                best, best_key = i, key
    return best if best >= 0 else int(np.argmax(closest))


#: Look-ahead times (s) at which a UAV's predicted arc is checked against its fire map:
#: every FIRE_LOOKAHEAD_STEP_S (~10 m along the arc) up to 8 s.
FIRE_LOOKAHEAD_STEP_S = 0.5
FIRE_LOOKAHEAD_S = np.arange(1, 17) * FIRE_LOOKAHEAD_STEP_S


@_jit
def _arc_clear(
    east: float, north: float, yaw: float, speed: float, omega: float,
    fire: npt.NDArray[np.bool_], cell_m: float,
    aug: npt.NDArray[np.bool_] | None = None, aug_clear_m: float = 0.0,
) -> bool:  # fmt: skip
    """Whether the arc of ``omega`` stays off ``fire`` at the look-ahead times (compiled:
    this check runs every control step of every UAV).

    The same arc as ``_arc_point`` (eq. 1 at constant turn rate), walked in the complex plane:
    position p(t) = p0 - i v/omega (z(t) - z0), z(t) = exp(i (yaw + omega t)), so each
    look-ahead point costs one complex product instead of four trig calls.

    ``aug``, ``aug_clear_m``: a map whose False cells have no fire cell centre within
    ``aug_clear_m`` of their own centre (the augmentation map, ``FireMaps.fire_clearance``).
    A UAV on such a cell is clear of fire at every look-ahead point within that distance
    less 1.5 cells (the arc is no longer than speed x time, and a point and its cell centre
    are within 0.71 cells): those are not looked up. Same answer, fewer look-ups.
    """
    rows, cols = fire.shape
    n_points = FIRE_LOOKAHEAD_S.size
    safe_until = 0  # look-ahead points 1..safe_until are known to be off fire
    if aug is not None and aug_clear_m > 1.5 * cell_m:
        r, c = math.floor(north / cell_m), math.floor(east / cell_m)
        if 0 <= r < rows and 0 <= c < cols and not aug[r, c]:
            reach = aug_clear_m - 1.5 * cell_m
            hop = speed * FIRE_LOOKAHEAD_STEP_S  # arc length between look-ahead points
            if hop * n_points <= reach:
                return True
            safe_until = int(reach / hop)
    p0 = complex(east, north)
    z0 = complex(math.cos(yaw), math.sin(yaw))
    straight = abs(omega) < 1e-6
    step, w, k = z0 * (speed * FIRE_LOOKAHEAD_STEP_S), complex(1.0, 0.0), complex(0.0, 0.0)
    if not straight:
        turn = omega * FIRE_LOOKAHEAD_STEP_S
        w, k = complex(math.cos(turn), math.sin(turn)), complex(0.0, -speed / omega)
    z, p = z0, p0
    for i in range(1, n_points + 1):
        if straight:
            p += step
        else:
            z *= w
        if i <= safe_until:
            continue
        if not straight:
            p = p0 + k * (z - z0)
        r, c = math.floor(p.imag / cell_m), math.floor(p.real / cell_m)
        if 0 <= r < rows and 0 <= c < cols and fire[r, c]:
            return False
    return True


def fire_safe_turn(
    pose: Pose, omega_des: float, omega_max: float, fire_grid: FireGrid,
    aug: npt.NDArray[np.bool_] | None = None, aug_clear_m: float = 0.0,
    goal: tuple[float, float] | None = None,
) -> float:  # fmt: skip
    """The turn rate nearest ``omega_des`` whose arc stays off the fire for a few seconds.

    Loitering over a VA outside the augmentation map never crosses fire, but a UAV joining
    its circle can cut across the fire's edge. Each
    candidate turn rate is flown forward as an arc and checked at ``FIRE_LOOKAHEAD_S``
    against the fire map of ``fire_grid``; with every candidate over fire, the one over it
    least.

    ``goal`` (beyond the paper): a UAV off station in the augmentation map flies instead the
    arc whose end is nearest ``goal`` (its VA), each metre it would fly over fire counting a
    metre more to go. Nearest-clear turns kept a UAV of exp5, taken by an avoidance
    manoeuvre over an unburned bay inside the fire, there for 80 s (the bay's arcs were
    clear; every way out crossed fire).

    ``aug``, ``aug_clear_m`` (``FireMaps.fire_clearance``): the augmentation map and how far
    its False cells are from any fire; they let the check of the desired arc skip the
    look-ups that cannot meet fire (``_arc_clear``). The same answer as without them.
    """
    east, north, _, yaw, speed = pose
    fire, cell_m = fire_grid
    ge, gn = (math.nan, math.nan) if goal is None else goal
    return _fire_safe(east, north, yaw, speed, omega_des, omega_max, fire, cell_m, aug,
                      aug_clear_m, ge, gn)  # fmt: skip


@_jit
def _fire_safe(east, north, yaw, speed, omega_des, omega_max, fire, cell_m, aug, aug_clear_m,
               goal_e, goal_n):  # fmt: skip
    """``fire_safe_turn`` compiled (the brain's control step calls it so); no goal: NaN."""
    if _arc_clear(east, north, yaw, speed, omega_des, fire, cell_m, aug, aug_clear_m):
        return omega_des  # the common case
    cand = _TURN_STEPS * omega_max
    e, n = _turns(east, north, yaw, speed, cand, FIRE_LOOKAHEAD_S)
    hits = _hits(e, n, fire, cell_m)
    if not math.isnan(goal_e):  # off station by the fire: towards the goal, over little fire
        to_go = np.hypot(e[:, -1] - goal_e, n[:, -1] - goal_n)
        cost = to_go + hits * (speed * FIRE_LOOKAHEAD_STEP_S)  # metres
        return cand[np.argmin(cost)]
    key = np.where(hits == hits.min(), np.abs(cand - omega_des), np.inf)
    return cand[np.argmin(key)]


def fire_hits(
    east: float, north: float, yaw: float, speed: float, omegas: npt.NDArray[np.float64],
    fire: npt.NDArray[np.bool_], cell_m: float,
) -> npt.NDArray[np.int64]:  # fmt: skip
    """(K,): how many of the ``FIRE_LOOKAHEAD_S`` points of each turn rate's arc lie on a
    ``fire`` cell (0: the arc stays off the fire for the look-ahead)."""
    return _hits(*_turns(east, north, yaw, speed, omegas, FIRE_LOOKAHEAD_S), fire, cell_m)


@_jit
def _hits(e, n, fire, cell_m):
    """(K,): how many of the (K, S) points lie on a ``fire`` cell."""
    rows, cols = fire.shape
    out = np.zeros(e.shape[0], dtype=np.int64)
    for i in range(e.shape[0]):
        for k in range(e.shape[1]):
            r, c = math.floor(n[i, k] / cell_m), math.floor(e[i, k] / cell_m)
            if 0 <= r < rows and 0 <= c < cols and fire[r, c]:
                out[i] += 1
    return out


@_jit
def heat_altitude(
    reading_c: float, limit_c: float, alt_m: float, mission_alt_m: float, climb_m: float,
    current_target_m: float,
) -> float:  # fmt: skip
    """Altitude to hold: climb ``climb_m`` above where it is while too hot, else come back.

    Below 90% of the limit the UAV returns to the mission altitude (hysteresis).
    """
    if reading_c > limit_c:
        return max(current_target_m, alt_m + climb_m)
    if reading_c < 0.9 * limit_c:
        return mission_alt_m
    return current_target_m
