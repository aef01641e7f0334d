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

All arrays are shape (N,): one entry per plane, stepped together, in place, by one compiled
call (numba). Pure: numpy and numba only.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numba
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


@numba.njit(cache=True, nogil=True)
def steady_speed_at(thrust: float, thrust_at_v_min: float, v_min: float, v_max: float) -> float:
    """``PlaneParams.steady_speed`` of these constants (compiled: the planes' step and the
    brain's control step call it)."""
    frac = (thrust - thrust_at_v_min) / (1.0 - thrust_at_v_min)
    return v_min + min(1.0, max(0.0, frac)) * (v_max - v_min)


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
        return steady_speed_at(thrust, self.thrust_at_v_min, self.v_min_m_s, self.v_max_m_s)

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
        """Every field its own float64 array (``step`` writes them in place)."""
        n = self.east_m.shape
        if self.roll_rad is None:
            self.roll_rad = np.zeros(n)
        if self.pitch_rad is None:
            self.pitch_rad = np.zeros(n)
        for f in dataclasses.fields(self):
            setattr(self, f.name, np.array(getattr(self, f.name), dtype=np.float64))

    @property
    def n(self) -> int:
        return int(self.east_m.shape[0])

    @property
    def pos(self) -> npt.NDArray[np.float64]:
        """(N, 2) east/north position (a new array)."""
        out = np.empty((len(self.east_m), 2))
        out[:, 0], out[:, 1] = self.east_m, self.north_m
        return out


def step(
    s: PlaneStates, roll_cmd: Vec, pitch_cmd: Vec, thrust: Vec, p: PlaneParams, dt: float
) -> None:
    """Advance all planes by ``dt`` seconds in place (eq. 1; ``_step``)."""
    _step(
        s.east_m, s.north_m, s.alt_m, s.yaw_rad, s.speed_m_s, s.roll_rad, s.pitch_rad,
        np.asarray(roll_cmd, dtype=np.float64), np.asarray(pitch_cmd, dtype=np.float64),
        np.asarray(thrust, dtype=np.float64),
        p.max_bank_rad, p.max_pitch_rad, p.attitude_tau_s, p.roll_rate_rad_s, p.max_climb_m_s,
        p.thrust_at_v_min, p.v_min_m_s, p.v_max_m_s, p.speed_tau_s, p.v_stall_m_s, dt,
    )  # fmt: skip


@numba.njit(cache=True, nogil=True)
def _step(
    east, north, alt, yaw, speed, roll, pitch, roll_cmd, pitch_cmd, thrust,
    max_bank, max_pitch, attitude_tau, attitude_rate, max_climb, thrust_at_v_min, v_min, v_max,
    speed_tau, v_stall, dt,
) -> None:  # fmt: skip
    """Each plane's step: the attitude loop's lag toward the clipped setpoints (rate
    limited), the climb and what it costs the speed, the speed's lag toward the thrust's
    steady speed (``PlaneParams.steady_speed``), then the exact arc of the coordinated
    turn over ``dt`` (a straight line with the wings level)."""
    lag, speed_lag, rate = min(1.0, dt / attitude_tau), min(1.0, dt / speed_tau), attitude_rate * dt
    for i in range(east.shape[0]):
        roll_to = min(max(roll_cmd[i], -max_bank), max_bank)
        pitch_to = min(max(pitch_cmd[i], -max_pitch), max_pitch)
        roll[i] += min(max((roll_to - roll[i]) * lag, -rate), rate)
        pitch[i] += min(max((pitch_to - pitch[i]) * lag, -rate), rate)
        v = speed[i]
        climb = min(max(v * math.sin(pitch[i]), -max_climb), max_climb)
        v_target = steady_speed_at(thrust[i], thrust_at_v_min, v_min, v_max)
        v = v + (v_target - v) * speed_lag - G * climb / max(v, 1.0) * dt
        v = min(max(v, v_stall), v_max)
        speed[i] = v
        # Aircraft roll is positive right wing down: a right (clockwise) turn, so the
        # paper's anticlockwise yaw DEcreases.
        omega = -G * math.tan(roll[i]) / v
        yaw0 = yaw[i]
        yaw1 = yaw0 + omega * dt
        cos0, sin0, cos1, sin1 = math.cos(yaw0), math.sin(yaw0), math.cos(yaw1), math.sin(yaw1)
        if abs(omega) < 1e-9:  # wings level: a straight line (rare: the roll is exactly 0)
            east[i] += v * cos0 * dt
            north[i] += v * sin0 * dt
        else:
            radius = v / omega  # signed turn radius
            east[i] += radius * (sin1 - sin0)
            north[i] += -radius * (cos1 - cos0)
        yaw[i] = math.atan2(sin1, cos1)
        alt[i] += climb * dt
