"""What an orphaned plane does: the autopilot's failsafe that takes it out of the formation.

When a UAV's agent dies (or its offboard link does), the autopilot alone flies the plane.
PX4's default for offboard loss (``COM_OBL_RC_ACT = 0``, Position mode) flies it straight on
at the formation's altitude, through the formation; Hold (5) loiters it where it was, in
the formation's layer, unseen by the team. fmon sets Return (3) instead, with a return
altitude of its own per UAV (docs/px4-fixedwing-mavlink.md, "Failsafes"):

- every return altitude lies above the highest the formation flies (the mission altitude
  plus a heat climb) by ``clearance_m``: an orphan climbs out of the formation's layer on
  its way home and stays out of it;
- UAVs whose home loiter circles could overlap (homes on the start line closer than
  ``2 (r_l + r_s)``) get return altitudes ``layer_m`` apart (at least ``2 r_s``): their
  circles at home are stacked, not crossed.

The agent sets these on its autopilot before arming and checks them back; the offline engine
flies a lost UAV's plane the same way (``Engine(lost_plane="return")``). Pure: numpy, numba
and math.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

#: PX4 ``COM_OBL_RC_ACT`` values (the offboard-loss action; PX4's parameter reference)
POSITION, ALTITUDE, MANUAL, RETURN, LAND, HOLD = 0, 1, 2, 3, 4, 5
ACTION_NAMES = {POSITION: "Position", ALTITUDE: "Altitude", MANUAL: "Manual",
                RETURN: "Return", LAND: "Land", HOLD: "Hold"}  # fmt: skip


@dataclass(frozen=True, slots=True)
class FailsafeRules:
    """The team's failsafe geometry, resolved from a mission (``Mission.failsafe_rules``)."""

    formation_top_m: float  #: the highest the formation flies: altitude plus a heat climb
    clearance_m: float  #: how far above it the lowest return altitude lies
    layer_m: float  #: between the return altitudes of UAVs with overlapping home circles
    layers: int  #: how many distinct return altitudes the team cycles through
    offboard_loss_s: float  #: how long without setpoints before the autopilot acts


def layers_needed(spacing_m: float, loiter_radius_m: float, safety_radius_m: float) -> int:
    """Return altitudes needed so that no two home circles that could touch share one:
    homes ``spacing_m`` apart on a line, circles of ``loiter_radius_m`` plus the safety
    radius -- UAVs fewer than ``2 (r_l + r_s) / spacing`` homes apart need different
    layers."""
    return max(1, math.ceil(2.0 * (loiter_radius_m + safety_radius_m) / spacing_m) + 1)


@dataclass(frozen=True, slots=True)
class Failsafe:
    """One UAV's failsafe, as the parameters its autopilot holds."""

    action: int  #: ``COM_OBL_RC_ACT``
    timeout_s: float  #: ``COM_OF_LOSS_T``
    return_alt_m: float  #: ``RTL_RETURN_ALT``, metres above home

    def params(self) -> dict[str, int | float]:
        """PX4 parameter name -> value (ints for PX4's INT32 parameters)."""
        return {"COM_OBL_RC_ACT": self.action, "COM_OF_LOSS_T": self.timeout_s,
                "RTL_RETURN_ALT": self.return_alt_m}  # fmt: skip

    def describe(self) -> str:
        return (f"offboard loss after {self.timeout_s:g} s: {ACTION_NAMES[self.action]} at "
                f"{self.return_alt_m:.0f} m")  # fmt: skip


def return_altitude(uav: int, rules: FailsafeRules) -> float:
    """UAV ``uav``'s return altitude above home (m): layers cycle along the start line."""
    return rules.formation_top_m + rules.clearance_m + (uav % rules.layers) * rules.layer_m


#: the climb an orphan is counted on for, as a share of the plane's climb limit: the
#: autopilot's own climb home (Return) at trim thrust, under PX4's energy control
ORPHAN_CLIMB = 0.5


def climb_out_s(rules: FailsafeRules, from_alt_m: float, safety_radius_m: float,
                climb_m_s: float) -> float:  # fmt: skip
    """Seconds from an orphan's last word until it is known to be above the formation's
    layer: its autopilot's offboard-loss time-out, then its climb from ``from_alt_m`` to
    ``2 r_s`` above the highest the formation flies at ``climb_m_s``."""
    height = rules.formation_top_m + 2.0 * safety_radius_m - from_alt_m
    return rules.offboard_loss_s + max(0.0, height) / climb_m_s


@numba.njit(cache=True, nogil=True)
def orphan_position(
    east_m: float, north_m: float, vel_east_m_s: float, vel_north_m_s: float, age_s: float,
    home: tuple[float, float], offboard_loss_s: float,
) -> tuple[float, float, float, float]:  # fmt: skip
    """Where an orphan is ``age_s`` after its last state (position and velocity then),
    under fmon's failsafe: on its course until its autopilot's offboard-loss time-out, then
    straight for ``home`` at its speed (Return), stopping there. (east, north, velocity)."""
    straight = min(age_s, offboard_loss_s)
    e, n = east_m + vel_east_m_s * straight, north_m + vel_north_m_s * straight
    speed = math.hypot(vel_east_m_s, vel_north_m_s)
    to_e, to_n = home[0] - e, home[1] - n
    dist = math.hypot(to_e, to_n)
    if age_s <= offboard_loss_s or dist < 1e-6:
        return e, n, vel_east_m_s, vel_north_m_s
    ue, un = to_e / dist, to_n / dist
    go = speed * (age_s - offboard_loss_s)
    if go >= dist:
        return home[0], home[1], 0.0, 0.0
    return e + ue * go, n + un * go, ue * speed, un * speed


def orphans_near(
    silent: npt.NDArray[np.float64], east_m: float, north_m: float, t: float, radius_m: float,
    homes: npt.NDArray[np.float64], offboard_loss_s: float,
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:  # fmt: skip
    """Silent peers within ``radius_m`` of (east, north) at ``t``, where this failsafe has
    flown them since their last states (``orphan_position``; home: ``homes`` (H, 2), the
    start line, or where it was last heard if unknown): obstacles for collision avoidance.
    ``silent``: (K, 6) rows of UAV, time, east, north, velocity east, north of their last
    states. Their UAVs and (M, 5) rows as ``avoidance`` takes them."""
    out = np.empty((len(silent), 5))
    found = _orphans(silent, east_m, north_m, t, radius_m, homes, offboard_loss_s, out)
    return silent[:, 0][found].astype(np.int64), out[: len(found)]


@numba.njit(cache=True, nogil=True)
def _orphans(silent, east_m, north_m, t, radius_m, homes, offboard_loss_s, out):
    """``orphans_near``'s pass: fills ``out``, returns the rows of ``silent`` found."""
    found = np.empty(silent.shape[0], dtype=np.int64)
    m = 0
    for k in range(silent.shape[0]):
        uav, at, e0, n0, ve0, vn0 = silent[k]
        age = t - at
        # its failsafe flies it at its speed, so it is within speed x age of where it was
        # last heard: a peer that fell silent far away (out of radio range) costs one hypot
        reach = math.hypot(ve0, vn0) * abs(age)
        if math.hypot(e0 - east_m, n0 - north_m) - reach >= radius_m:
            continue
        u = int(uav)
        home = (homes[u, 0], homes[u, 1]) if u < homes.shape[0] else (e0, n0)
        e, n, ve, vn = orphan_position(e0, n0, ve0, vn0, age, home, offboard_loss_s)
        if math.hypot(e - east_m, n - north_m) < radius_m:
            out[m, 0], out[m, 1], out[m, 2], out[m, 3], out[m, 4] = e, n, ve, vn, 0.0
            found[m] = k
            m += 1
    return found[:m]


def failsafe_of(uav: int, rules: FailsafeRules) -> Failsafe:
    return Failsafe(RETURN, rules.offboard_loss_s, return_altitude(uav, rules))
