"""The autopilot's own guidance for its automatic modes (takeoff, Hold, RTL, land).

What PX4's fixed-wing navigator does when no offboard setpoints drive the plane: fly a
loiter circle (clockwise seen from above, as PX4's positive ``NAV_LOITER_RAD``) around a
centre at a target altitude, at trim thrust plus what a climb costs (as PX4's energy
controller: ``guidance.attitude_command``). The output is the same (roll, pitch, thrust)
the offboard ``SET_ATTITUDE_TARGET`` carries, so one kinematic model (``kinematics.py``)
flies both. Pure: math only.

Frames as in the rest of fmon: east/north metres, yaw counter-clockwise from east, roll
positive right wing down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fmon.core.aircraft import PlaneParams, Pose
from fmon.core.guidance import attitude_command, max_turn_rate, wrap

#: Heading error -> turn rate gain (1/s) of the circle follower.
HEADING_GAIN = 0.8
#: Climb rate per metre of altitude error (1/s).
ALTITUDE_GAIN = 0.3


@dataclass(frozen=True, slots=True)
class Circle:
    """A loiter circle: centre (local metres), radius and altitude (above home)."""

    east_m: float
    north_m: float
    radius_m: float
    alt_m: float


def loiter_heading(east: float, north: float, c: Circle) -> float:
    """Heading (paper yaw) that converges onto ``c`` flown clockwise.

    On the circle the heading is the clockwise tangent; off it the heading bends toward the
    circle by ``atan(radial error / radius)``, so from far away it points at the centre.
    """
    de, dn = east - c.east_m, north - c.north_m
    if math.hypot(de, dn) < 1e-6:
        return 0.0  # at the centre: any way out
    bearing = math.atan2(dn, de)  # from the centre to the plane
    error = math.hypot(de, dn) - c.radius_m
    return wrap(bearing - math.pi / 2.0 - math.atan(error / c.radius_m))


def loiter_command(
    pose: Pose, c: Circle, thrust: float, p: PlaneParams
) -> tuple[float, float, float]:
    """(roll, pitch, thrust) that fly the plane onto the loiter circle ``c``."""
    east, north, _, yaw, speed = pose
    v = max(speed, 1.0)
    omega_max = max_turn_rate(v, p.max_bank_rad)
    de, dn = east - c.east_m, north - c.north_m
    near = math.hypot(de, dn) < 2.0 * c.radius_m
    feed_forward = -v / c.radius_m if near else 0.0  # clockwise: yaw decreases
    error = wrap(loiter_heading(east, north, c) - yaw)
    omega = max(-omega_max, min(omega_max, feed_forward + HEADING_GAIN * error))
    cmd = attitude_command(omega, pose, c.alt_m, yaw, thrust, p, ALTITUDE_GAIN)
    return cmd.roll_rad, cmd.pitch_rad, cmd.thrust


def course_command(
    pose: Pose, yaw: float, alt_m: float, thrust: float, p: PlaneParams
) -> tuple[float, float, float]:
    """(roll, pitch, thrust) that hold a course ``yaw`` at ``alt_m``: a fixed-wing's Position
    mode with the sticks centred (it flies straight on)."""
    v = max(pose.speed_m_s, 1.0)
    omega_max = max_turn_rate(v, p.max_bank_rad)
    omega = max(-omega_max, min(omega_max, HEADING_GAIN * wrap(yaw - pose.yaw_rad)))
    cmd = attitude_command(omega, pose, alt_m, yaw, thrust, p, ALTITUDE_GAIN)
    return cmd.roll_rad, cmd.pitch_rad, cmd.thrust


def climb_out_command(alt: float, target_alt: float, p: PlaneParams) -> tuple[float, float, float]:
    """Wings level, full pitch and full thrust: the first metres of a takeoff."""
    pitch = p.max_pitch_rad if alt < target_alt else 0.0
    return 0.0, pitch, 1.0
