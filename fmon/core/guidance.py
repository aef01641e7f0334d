"""UAV control (paper sec. 5.3.1-5.3.2): VA following, phase synchronisation, command.

Scalar ``math`` and NamedTuples for the records, compiled (numba): the brain's control step
calls these from its own compiled calls (``core.control``), for every UAV at the control
rate; Python callers get the same functions (the command's arithmetic: ``_attitude``).

VA following (eq. 14-15). The UAV keeps its VA on its left (anticlockwise loiter). While the
VA is on the right or dead ahead (eq. 14 <= 0) it turns right at its maximum rate (the
paper's ``yaw - dyaw`` every step) -- but only while the VA is farther than the plane's
minimum turn diameter: closer, the right-turn circle can enclose the VA and the rule would
circle it clockwise for ever (seen in tests), so there the vector field takes over at once.
Otherwise it steers to the vector-field heading

    yaw_d = phi + 2 atan(d_va / r_l)

where ``phi`` is the polar angle of the UAV around its VA. This is eq. 15 with its polar
angle taken as the tangent direction ``phi + pi/2`` (the figure that defines it is missing
from the paper); it gives the limits the loiter needs: straight out from the VA at d = 0,
tangent anticlockwise at d = r_l, straight at the VA far away. A turn-rate feed-forward
(the rate of change of ``yaw_d`` along the UAV's motion) lets a P-loop on heading error hold
the circle without a steady-state error.

Synchronisation (eq. 16-18). Thrust ``0.7 + 0.3 s(dphi)`` with ``s(x) = 2 (1/(1+e^{2.3x}) - 0.5)``
and ``dphi`` the wrapped difference between the UAV's polar angle and the circular mean of
the polar angles of itself and its neighbours (angles must be averaged as angles), bounded
to ``[0.4, 1.0] thrust_max``. A UAV ahead of the group slows down, one behind speeds up.

Command. Fixed-wing PX4 offboard takes roll, pitch and thrust (docs/px4-fixedwing-mavlink.md):
``roll = atan(omega v / g)`` for the turn rate wanted, ``pitch = asin(climb / v)`` for the
climb rate that closes the altitude error.

Airspeed (beyond the paper: in offboard attitude control PX4's energy controller is out of
the loop, so the command keeps the plane flying). A climb at ``h'`` costs ``g h' / v`` of
acceleration (``core/aircraft.py``); the command buys it back with thrust, the speed that
thrust would settle at raised by ``tau g h' / v`` (``climb_thrust``), and where thrust runs
out the climb gives way: the climb rate shrinks to nothing as the airspeed falls through the
``CLIMB_BAND_M_S`` above ``v_min`` (itself the airframe's minimum plus a margin), and below
``v_min`` the plane flies level at full thrust until it is back. Synchronisation, which
trades speed for phase, acts only in level flight (``brain``, ``sync_when_level``): gated to
the loiter over the VA alone, it left UAVs on their way to a VA unsynchronised and raised
the RVO conflicts by half on exp2_1 for no airspeed gained (level flight never goes below
``v_min``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import NamedTuple

import numba

from fmon.core.aircraft import G, PlaneParams, Pose

#: compiled, as the brain's control step calls them (``core.control``); callable from Python
_jit = numba.njit(cache=True, nogil=True)

THRUST_MAX = 1.0
THRUST_NOMINAL = 0.7 * THRUST_MAX
CLIMB_BAND_M_S = 2.0  #: airspeed above v_min over which a climb is given up


@_jit
def wrap(angle: float) -> float:
    """Angle in [-pi, pi)."""
    return (angle + math.pi) % math.tau - math.pi


@_jit
def va_on_left(x: float, y: float, yaw: float, va_x: float, va_y: float) -> float:
    """Eq. 14: > 0 when the VA lies in the left half-plane of the UAV's heading."""
    return math.cos(yaw) * (va_y - y) - math.sin(yaw) * (va_x - x)


@_jit
def polar_angle(x: float, y: float, va_x: float, va_y: float) -> float:
    """Polar angle of the UAV around its VA (the loiter phase)."""
    return math.atan2(y - va_y, x - va_x)


class TurnDemand(NamedTuple):
    """What VA following asks for."""

    yaw_d: float  #: desired heading, rad (paper frame)
    omega_ff: float  #: feed-forward turn rate, rad/s (positive = anticlockwise)
    hard_right: bool  #: True while turning right at full rate (VA not on the left)


class VaMotion(NamedTuple):
    """Where a virtual agent is and how it moves."""

    east_m: float
    north_m: float
    vel_east_m_s: float
    vel_north_m_s: float


@_jit
def follow_va(pose: Pose, va: VaMotion, r_l: float, min_turn_radius: float) -> TurnDemand:
    """Desired heading and turn-rate feed-forward to loiter anticlockwise over the VA
    (eq. 14-15)."""
    x, y, _, yaw, speed = pose
    va_x, va_y, va_vx, va_vy = va
    px, py = x - va_x, y - va_y
    d = math.hypot(px, py)
    if d > 2.0 * min_turn_radius and va_on_left(x, y, yaw, va_x, va_y) <= 0.0:
        return TurnDemand(yaw, 0.0, True)
    yaw_d = math.atan2(py, px) + 2.0 * math.atan(d / r_l)
    # d/dt of yaw_d along the relative motion (UAV velocity minus VA velocity).
    wx, wy = speed * math.cos(yaw) - va_vx, speed * math.sin(yaw) - va_vy
    d2 = max(d * d, 1e-6)
    phi_dot = (px * wy - py * wx) / d2
    d_dot = (px * wx + py * wy) / max(d, 1e-3)
    omega_ff = phi_dot + 2.0 * r_l * d_dot / (r_l * r_l + d2)
    return TurnDemand(wrap(yaw_d), omega_ff, False)


@_jit
def follow_edge(pose: Pose, fire_e: float, fire_n: float, standoff_m: float,
                approach_m: float) -> TurnDemand:  # fmt: skip
    """Desired heading to fly along the fire's edge anticlockwise (the fire on the left),
    ``standoff_m`` from it (beyond the paper: how a patrolling UAV flies, ``brain``): the
    edge's tangent at the nearest fire cell (``fire_e``, ``fire_n``), turned towards the
    fire by ``atan((d - standoff) / approach)`` -- straight at it from far out, straight
    away from it when too close: a vector field a fixed wing follows without loops."""
    de, dn = pose.east_m - fire_e, pose.north_m - fire_n
    d = math.hypot(de, dn)
    tangent = math.atan2(dn, de) + 0.5 * math.pi
    return TurnDemand(wrap(tangent + math.atan((d - standoff_m) / approach_m)), 0.0, False)


@_jit
def pace_thrust(pose: Pose, va: VaMotion, r_l: float) -> float:
    """Thrust that keeps a UAV abreast of its moving VA: more while the VA is ahead (along
    its motion), less while it is behind, the full swing at r_l."""
    speed = max(math.hypot(va.vel_east_m_s, va.vel_north_m_s), 1e-9)
    ahead = ((va.east_m - pose.east_m) * va.vel_east_m_s
             + (va.north_m - pose.north_m) * va.vel_north_m_s) / speed  # fmt: skip
    swing = max(-1.0, min(1.0, ahead / r_l))
    return max(0.4 * THRUST_MAX, min(THRUST_MAX, THRUST_NOMINAL + 0.3 * swing))


@_jit
def turn_rate(demand: TurnDemand, yaw: float, gain: float, omega_max: float) -> float:
    """Turn rate to fly: full right while eq. 14 fails, else feed-forward + P on error."""
    if demand.hard_right:
        return -omega_max
    omega = demand.omega_ff + gain * wrap(demand.yaw_d - yaw)
    return max(-omega_max, min(omega_max, omega))


def circular_mean(angles: Iterable[float]) -> float:
    s = c = 0.0
    for a in angles:
        s += math.sin(a)
        c += math.cos(a)
    return math.atan2(s, c)


@_jit
def s_thrust(x: float) -> float:
    """Eq. 17: a sigmoid in (-1, 1), decreasing in x."""
    z = max(-50.0, min(50.0, 2.3 * x))
    return 2.0 * (1.0 / (1.0 + math.exp(z)) - 0.5)


def sync_thrust(own_phase: float, neighbour_phases: Iterable[float]) -> float:
    """Eq. 16-18: thrust that pulls the UAV's loiter phase to its neighbourhood's mean."""
    return thrust_toward(own_phase, circular_mean([own_phase, *neighbour_phases]))


@_jit
def thrust_toward(own_phase: float, mean_phase: float) -> float:
    """Eq. 17-18: ``sync_thrust`` given the circular mean of the UAV's own and its
    neighbours' phases (eq. 16; ``neighbourhood.Neighbourhood.near`` works it out)."""
    d_phase = wrap(own_phase - mean_phase)
    thrust = THRUST_NOMINAL + 0.3 * s_thrust(d_phase)
    return max(0.4 * THRUST_MAX, min(THRUST_MAX, thrust))


class AttitudeCommand(NamedTuple):
    """PX4 fixed-wing offboard setpoint (SET_ATTITUDE_TARGET), paper frame angles."""

    roll_rad: float  #: positive = right wing down = turning right (clockwise)
    pitch_rad: float  #: positive = nose up
    yaw_rad: float  #: heading wanted (PX4 ignores it in the air; logged)
    thrust: float  #: 0..1


def attitude_command(
    omega: float, pose: Pose, alt_target: float, yaw_cmd: float, thrust: float,
    limits: PlaneParams, altitude_gain: float, airspeed_m_s: float | None = None,
    guard: bool = True,
) -> AttitudeCommand:  # fmt: skip
    """Coordinated-turn bank for ``omega`` and pitch for the climb that closes the altitude,
    within the plane's bank, pitch and climb limits and its airspeed (module docstring:
    the climb shrinks near ``v_min``, its cost is paid in thrust). ``airspeed_m_s``: the
    autopilot's airspeed, where it differs from the pose's ground speed (wind). ``guard``
    off (``[guidance] airspeed_guard``): the command as it was before that guard, the climb
    asked and the thrust as given, to measure what the guard does."""
    p = limits
    roll, pitch, thrust = _attitude(
        omega, pose.alt_m, pose.speed_m_s, alt_target, thrust, altitude_gain,
        math.nan if airspeed_m_s is None else airspeed_m_s, p.max_bank_rad, p.max_pitch_rad,
        p.max_climb_m_s, p.v_min_m_s, p.v_max_m_s, p.thrust_at_v_min, p.speed_tau_s, guard,
    )  # fmt: skip
    return AttitudeCommand(roll, pitch, yaw_cmd, thrust)


@_jit
def _attitude(omega, alt, speed, alt_target, thrust, altitude_gain, airspeed, max_bank_rad,
              max_pitch_rad, max_climb, v_min, v_max, thrust_at_v_min, speed_tau,
              guard):  # fmt: skip
    """``attitude_command``'s (roll, pitch, thrust); ``airspeed`` NaN: the ground speed."""
    v = max(speed, 1.0)
    air = v if math.isnan(airspeed) else max(airspeed, 1.0)
    # Anticlockwise turn (omega > 0) is a LEFT bank: roll is negative in the aircraft frame.
    roll = -math.atan(omega * v / G)
    roll = max(-max_bank_rad, min(max_bank_rad, roll))
    climb = max(-max_climb, min(max_climb, altitude_gain * (alt_target - alt)))
    # thrust for the climb wanted; the climb flown gives way where the thrust runs out
    if guard:
        if air < v_min:
            thrust = THRUST_MAX
        else:
            thrust = climb_thrust(thrust, climb, air, thrust_at_v_min, v_min, v_max, speed_tau)
    if climb > 0.0 and guard:
        room = (air - v_min) / CLIMB_BAND_M_S
        climb *= 0.0 if room <= 0.0 else 1.0 if room >= 1.0 else room
    pitch = math.asin(max(-1.0, min(1.0, climb / v)))
    pitch = max(-max_pitch_rad, min(max_pitch_rad, pitch))
    return roll, pitch, thrust


@_jit
def climb_thrust(thrust, climb, v, thrust_at_v_min, v_min, v_max, speed_tau):
    """``thrust`` with what a climb at ``climb`` m/s costs at airspeed ``v`` paid for: the
    steady speed raised by ``tau g climb / v`` (``aircraft.step``), less for a descent."""
    if climb == 0.0:
        return thrust
    per_speed = (1.0 - thrust_at_v_min) / (v_max - v_min)
    paid = thrust + speed_tau * G * climb / v * per_speed
    return 0.0 if paid <= 0.0 else THRUST_MAX if paid >= THRUST_MAX else paid


@_jit
def max_turn_rate(speed: float, max_bank_rad: float) -> float:
    """Coordinated-turn rate at full bank: g tan(bank) / v."""
    return G * math.tan(max_bank_rad) / max(speed, 1.0)
