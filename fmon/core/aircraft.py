"""Kinematic fixed-wing plane (paper eq. 1) under a PX4-like attitude controller.

The input is what PX4 fixed-wing offboard takes from ``SET_ATTITUDE_TARGET``: roll, pitch
and thrust (docs/px4-fixedwing-mavlink.md). The attitude loop brings roll and pitch to
their setpoints as a first-order lag with a rate limit; the plane then turns in a
coordinated turn, ``omega = g tan(roll) / v`` (clockwise for a positive, right-wing-down
roll), climbs at ``v sin(pitch)`` (bounded), and its speed follows thrust between ``v_min``
(at ``thrust_at_v_min``) and ``v_max`` (thrust 1) with a first-order lag, less what the climb
costs: a climb at ``h'`` takes ``g h' / v`` of acceleration (the energy that lifts the plane
comes out of its speed, and a descent gives it back), down to the stall speed. Heading is the
paper's yaw (counter-clockwise from east); no wind, so ground speed is airspeed.

Airspeeds as PX4 names them: ``v_stall_m_s`` is ``FW_AIRSPD_STALL``; ``airframe_min_m_s`` =
``v_min - airspeed_margin`` is ``FW_AIRSPD_MIN``, the slowest the airframe may fly; the
formation never asks for less than ``v_min``, the margin above it (``guidance``).

All arrays are shape (N,): one entry per plane, stepped together. Pure: numpy only.
"""

from __future__ import annotations

import dataclasses
import math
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
    v_stall_m_s: float  #: FW_AIRSPD_STALL: the model's floor
    airspeed_margin_m_s: float  #: v_min above FW_AIRSPD_MIN

    @property
    def airframe_min_m_s(self) -> float:
        """FW_AIRSPD_MIN: the slowest the airframe may fly."""
        return self.v_min_m_s - self.airspeed_margin_m_s

    def with_airframe(self, p: dict[str, float | None]) -> PlaneParams:
        """These limits with an autopilot's airspeeds (``FW_AIRSPD_STALL/MIN/TRIM/MAX``,
        ``FW_THR_TRIM``; a missing one keeps the mission's): the formation's ``v_min`` is
        ``FW_AIRSPD_MIN`` plus the margin, ``v_max`` is ``FW_AIRSPD_MAX``, thrust maps to
        speed on the line through (trim airspeed, trim thrust) and (max airspeed, 1).
        ``ValueError`` naming the values when they are not ordered stall < min < max."""
        have = {k: v for k, v in p.items() if v is not None and math.isfinite(v)}
        if not have:
            return self
        stall = have.get("FW_AIRSPD_STALL", self.v_stall_m_s)
        lowest = have.get("FW_AIRSPD_MIN", self.airframe_min_m_s)
        v_max = have.get("FW_AIRSPD_MAX", self.v_max_m_s)
        v_min = lowest + self.airspeed_margin_m_s
        if not 0 < stall < lowest < v_min < v_max:
            raise ValueError(f"airspeeds stall {stall:g}, min {lowest:g} (+ margin "
                             f"{self.airspeed_margin_m_s:g}), max {v_max:g} m/s are not in "
                             "order")  # fmt: skip
        trim = have.get("FW_AIRSPD_TRIM", 0.5 * (v_min + v_max))
        trim_thrust = have.get("FW_THR_TRIM", float(self.thrust_for_speed(trim)))
        if not (lowest <= trim < v_max and 0.0 < trim_thrust < 1.0):
            raise ValueError(f"trim airspeed {trim:g} m/s at thrust {trim_thrust:g} does not "
                             f"lie between min {lowest:g} and max {v_max:g}")  # fmt: skip
        at_v_min = trim_thrust + (v_min - trim) * (1.0 - trim_thrust) / (v_max - trim)
        return dataclasses.replace(
            self, v_min_m_s=v_min, v_max_m_s=v_max, v_stall_m_s=stall,
            thrust_at_v_min=min(0.99, max(0.0, at_v_min)),
        )  # fmt: skip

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
    climb = _clip(s.speed_m_s * np.sin(s.pitch_rad), -p.max_climb_m_s, p.max_climb_m_s)
    v_target = p.steady_speeds(np.asarray(thrust, dtype=np.float64))
    s.speed_m_s = (s.speed_m_s + (v_target - s.speed_m_s) * min(1.0, dt / p.speed_tau_s)
                   - G * climb / np.maximum(s.speed_m_s, 1.0) * dt)  # fmt: skip
    s.speed_m_s = _clip(s.speed_m_s, p.v_stall_m_s, p.v_max_m_s)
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
    s.alt_m = s.alt_m + climb * dt
