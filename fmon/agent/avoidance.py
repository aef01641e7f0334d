"""Collision and fire avoidance (paper sec. 5.3.3).

Inter-UAV: 2D reciprocal velocity obstacles (van den Berg, Lin and Manocha 2008). For a
neighbour j (within d_n) with position p_j and velocity v_j, a velocity v' of UAV i lies in
the reciprocal velocity obstacle RVO_ij when the relative velocity ``2 v' - v_i - v_j``
(each UAV taking half of the avoidance) brings the two safety discs (radius r_s each, so
the centres within 2 r_s) into contact within the time horizon ``tau``. A finite horizon
is our addition: without one, every pair of loitering UAVs whose circles ever line up is in
permanent "conflict". The UAV is in conflict with j when its desired velocity (desired yaw
and the speed that the desired thrust gives) lies in RVO_ij. It then flies the heading
nearest the desired one whose velocity lies outside every RVO, turning right first (below);
if no candidate heading is
free it takes the one whose earliest contact is latest. Two additions for planes that turn
slowly (both found by the head-on tests): the heading is chosen against discs inflated by
``margin`` (conflicts are still counted with the paper's 2 r_s), so a choice on a cone's
edge leaves room for the turn; and while a conflict lasts (and for a hold time after it)
the UAV keeps the heading it chose (``hold_yaw``) as long as that stays free, instead of
re-choosing each step and flipping sides together with the other plane. Among free
headings it prefers turns to the right (see ``_OFFSETS``).

Fire: a thermometer reading above the platform's limit makes the UAV climb until it is safe
(``heat_altitude``).

Pure: numpy and math only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

#: Candidate headings relative to the desired one, in order of preference: the desired one,
#: then turns to the RIGHT (clockwise, 5 deg steps, to 180 deg), then to the left. Both
#: UAVs of a conflict turning right is the rule of the air; without a shared preference two
#: planes picked opposite-but-mirrored sides and met (seen in the engine).
_OFFSETS = np.radians(
    np.concatenate([[0.0], -np.arange(5.0, 181.0, 5.0), np.arange(5.0, 180.0, 5.0)])
)


@dataclass(frozen=True, slots=True)
class Neighbour:
    """What a UAV knows of another from its last state message."""

    uav: int
    east_m: float
    north_m: float
    vel_east_m_s: float
    vel_north_m_s: float


def time_to_contact(
    rel_pos: npt.NDArray[np.float64], rel_vel: npt.NDArray[np.float64], radius: float
) -> npt.NDArray[np.float64]:
    """Earliest t >= 0 at which ``|rel_pos - rel_vel t| <= radius`` (inf if never).

    ``rel_pos`` (..., 2) is the neighbour's position relative to the UAV, ``rel_vel`` (..., 2)
    the UAV's velocity relative to the neighbour; 0 where the discs already overlap.
    """
    a = (rel_vel * rel_vel).sum(-1)
    b = (rel_vel * rel_pos).sum(-1)
    c = (rel_pos * rel_pos).sum(-1) - radius * radius
    disc = b * b - a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (b - np.sqrt(np.maximum(disc, 0.0))) / a
    hit = (disc >= 0.0) & (b > 0.0) & (a > 1e-12)
    out = np.where(hit, t, np.inf)
    return np.where(c <= 0.0, 0.0, out)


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


@dataclass(frozen=True, slots=True)
class Avoidance:
    """The outcome of the RVO step."""

    yaw_cmd: float  #: heading to fly, rad
    conflicts: tuple[int, ...]  #: neighbours whose RVO contains the desired velocity


def avoid(
    east: float, north: float, vel_east: float, vel_north: float,
    yaw_des: float, speed_des: float, neighbours: list[Neighbour],
    safety_radius_m: float, horizon_s: float, hold_yaw: float | None = None,
    margin: float = 1.5,
) -> Avoidance:  # fmt: skip
    """Reciprocal velocity obstacles: ``hold_yaw`` if given and free, else ``yaw_des`` if it
    is free, else the free heading nearest ``yaw_des`` (free: against discs * margin)."""
    radius = 2.0 * safety_radius_m
    vx, vy = speed_des * math.cos(yaw_des), speed_des * math.sin(yaw_des)
    conflicts = tuple(
        n.uav for n in neighbours
        if _contact_within(n.east_m - east, n.north_m - north,
                           2 * vx - vel_east - n.vel_east_m_s, 2 * vy - vel_north - n.vel_north_m_s,
                           radius, horizon_s)
    )  # fmt: skip
    if not conflicts and hold_yaw is None:
        return Avoidance(yaw_des, ())
    p = np.array([[n.east_m - east, n.north_m - north] for n in neighbours])
    v_j = np.array([[n.vel_east_m_s, n.vel_north_m_s] for n in neighbours])
    v_i = np.array([vel_east, vel_north])
    yaws = yaw_des + _OFFSETS
    if hold_yaw is not None:
        yaws = np.concatenate([[hold_yaw], yaws])
    cand = speed_des * np.stack([np.cos(yaws), np.sin(yaws)], axis=-1)  # (M, 2)
    rel = 2.0 * cand[:, None, :] - v_i - v_j[None, :, :]  # (M, K, 2)
    ttc = time_to_contact(p[None, :, :], rel, radius * margin)  # (M, K)
    inside = ttc <= horizon_s
    free = ~inside.any(axis=1)
    # Candidates are in order of preference; with none free, the latest contact.
    best = int(np.argmax(free)) if free.any() else int(np.argmax(ttc.min(axis=1)))
    return Avoidance(math.atan2(math.sin(yaws[best]), math.cos(yaws[best])), conflicts)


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
