"""Kinematic fixed-wing plane (paper eq. 1) under a PX4-like attitude controller.

The input is what PX4 fixed-wing offboard takes from ``SET_ATTITUDE_TARGET``: roll, pitch
and thrust (docs/px4-fixedwing-mavlink.md). The attitude loop brings roll and pitch to
their setpoints as a first-order lag with a rate limit; the plane then turns in a
coordinated turn, ``omega = g tan(roll) / v`` (clockwise for a positive, right-wing-down
roll), climbs at ``v sin(pitch)`` (bounded), and its
speed follows thrust between ``v_min`` (at ``thrust_at_v_min``, stall margin included) and
``v_max`` (thrust 1) with a first-order lag. Heading is the paper's yaw (counter-clockwise
from east); no wind, so ground speed is airspeed.

All arrays are shape (N,): one entry per plane, stepped together. Pure: numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

G = 9.81


class Pose(NamedTuple):
    """Where a UAV is and how fast it goes (paper frame: yaw anticlockwise from east)."""

    east_m: float
    north_m: float
    alt_m: float  #: above home
    yaw_rad: float
    speed_m_s: float


Vec = npt.NDArray[np.float64]


def _clip(a: npt.ArrayLike, lo: float, hi: float) -> Vec:
    """``np.clip`` without its Python wrapper (a few microseconds a call on 8 planes)."""
    return np.minimum(np.maximum(a, lo), hi)


@dataclass(frozen=True, slots=True)
class PlaneParams:
    """Plane constants in SI units (resolved from a mission's ``[plane]``)."""

    v_min_m_s: float
    v_max_m_s: float
    thrust_at_v_min: float
    speed_tau_s: float
    max_bank_rad: float
    attitude_tau_s: float
    roll_rate_rad_s: float
    max_pitch_rad: float
    max_climb_m_s: float

    def steady_speed(self, thrust: float) -> float:
        """Speed the plane settles at for a thrust (0..1), clipped to [v_min, v_max]: linear
        from v_min at ``thrust_at_v_min`` to v_max at full thrust."""
        frac = (thrust - self.thrust_at_v_min) / (1.0 - self.thrust_at_v_min)
        return self.v_min_m_s + min(1.0, max(0.0, frac)) * (self.v_max_m_s - self.v_min_m_s)

    def steady_speeds(self, thrust: Vec) -> Vec:
        """``steady_speed`` of each plane's thrust (N,)."""
        return np.fromiter(map(self.steady_speed, thrust.tolist()), np.float64, len(thrust))

    def thrust_for_speed(self, speed_m_s: npt.ArrayLike) -> Vec:
        """Inverse of ``steady_speed`` inside [v_min, v_max]."""
        frac = (np.asarray(speed_m_s, dtype=np.float64) - self.v_min_m_s) / (
            self.v_max_m_s - self.v_min_m_s
        )
        return self.thrust_at_v_min + _clip(frac, 0.0, 1.0) * (1.0 - self.thrust_at_v_min)


@dataclass(slots=True)
class PlaneStates:
    """The state of N planes; every field is an (N,) array."""

    east_m: Vec
    north_m: Vec
    alt_m: Vec
    yaw_rad: Vec  #: paper yaw: counter-clockwise from east
    speed_m_s: Vec
    roll_rad: Vec = field(default=None)  # type: ignore[assignment]  # + = right wing down
    pitch_rad: Vec = field(default=None)  # type: ignore[assignment]  # + = nose up

    def __post_init__(self) -> None:
        n = self.east_m.shape
        if self.roll_rad is None:
            self.roll_rad = np.zeros(n)
        if self.pitch_rad is None:
            self.pitch_rad = np.zeros(n)

    @property
    def n(self) -> int:
        return int(self.east_m.shape[0])

    @property
    def pos(self) -> npt.NDArray[np.float64]:
        """(N, 2) east/north position."""
        return np.stack([self.east_m, self.north_m], 1)


def _track(value: Vec, target: Vec, tau: float, rate: float, dt: float) -> Vec:
    """First-order lag toward ``target`` with a rate limit."""
    change = (target - value) * min(1.0, dt / tau)
    return value + _clip(change, -rate * dt, rate * dt)


def step(
    s: PlaneStates, roll_cmd: Vec, pitch_cmd: Vec, thrust: Vec, p: PlaneParams, dt: float
) -> None:
    """Advance all planes by ``dt`` seconds in place (eq. 1)."""
    roll_cmd = _clip(roll_cmd, -p.max_bank_rad, p.max_bank_rad)
    pitch_cmd = _clip(pitch_cmd, -p.max_pitch_rad, p.max_pitch_rad)
    s.roll_rad = _track(s.roll_rad, roll_cmd, p.attitude_tau_s, p.roll_rate_rad_s, dt)
    s.pitch_rad = _track(s.pitch_rad, pitch_cmd, p.attitude_tau_s, p.roll_rate_rad_s, dt)
    v_target = p.steady_speeds(np.asarray(thrust, dtype=np.float64))
    s.speed_m_s = s.speed_m_s + (v_target - s.speed_m_s) * min(1.0, dt / p.speed_tau_s)
    s.speed_m_s = _clip(s.speed_m_s, p.v_min_m_s, p.v_max_m_s)
    # Aircraft roll is positive right wing down: a right (clockwise) turn, so the paper's
    # anticlockwise yaw DEcreases.
    omega = -G * np.tan(s.roll_rad) / s.speed_m_s
    # Integrate the heading over the step (exact arc for constant omega and speed).
    yaw0 = s.yaw_rad
    yaw1 = yaw0 + omega * dt
    straight = np.abs(omega) < 1e-9
    radius = s.speed_m_s / np.where(straight, 1.0, omega)  # signed turn radius
    cos0, sin0, cos1, sin1 = np.cos(yaw0), np.sin(yaw0), np.cos(yaw1), np.sin(yaw1)
    de = radius * (sin1 - sin0)
    dn = -radius * (cos1 - cos0)
    if straight.any():  # wings level: a straight line (rare: the roll is exactly 0)
        de = np.where(straight, s.speed_m_s * cos0 * dt, de)
        dn = np.where(straight, s.speed_m_s * sin0 * dt, dn)
    s.east_m = s.east_m + de
    s.north_m = s.north_m + dn
    s.yaw_rad = np.arctan2(sin1, cos1)
    climb = _clip(s.speed_m_s * np.sin(s.pitch_rad), -p.max_climb_m_s, p.max_climb_m_s)
    s.alt_m = s.alt_m + climb * dt
