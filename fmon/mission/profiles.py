"""Profiles of a mission: fmon's defaults, or the paper as written."""

from __future__ import annotations

import msgspec

from fmon.mission.schema import Mission

#: every beyond-the-paper default, per section, at the paper's value (``paper_profile``)
PAPER = {
    "formation": {
        "adaptive_spacing": False, "minimum_test": "paper", "va_tau_s": 0.0,
        "fire_margin_m": 0.0, "refine": False, "fire_constraint": False, "away_from": "centre",
        "keep_inside": False, "patrol_speed_m_s": 0.0, "arrival_speed_m_s": 0.0,
        "reserve": False,
    },
    "guidance": {"fire_safe_turns": False, "sync_when_level": False},
    "mission": {"profile": "paper"},
}  # fmt: skip


def paper_profile(m: Mission) -> Mission:
    """The mission as the paper writes it: every beyond-the-paper option off (``PAPER``).

    Kept, because the paper cannot be flown without a reading of them (each documented
    where it is made): forces as velocities clipped to vel_max and eq. 7's relative deficit
    (core/placement.py), the fire spread that keeps a front burning (core/fire_spread.py),
    the camera angle of the paper's own geometry (core/sensing.py), conflicts resolved by
    turn arcs a fixed wing can fly (core/avoidance.py: the paper's jump to a heading outside
    the cones is not flyable), and the command's airspeed guard (``[guidance]
    airspeed_guard``, core/guidance.py: the paper's planes hold their speed; a kinematic
    plane whose climbs cost speed needs the thrust for them, or it stalls).
    """
    sections = {
        name: msgspec.structs.replace(getattr(m, name), **values) for name, values in PAPER.items()
    }
    return msgspec.structs.replace(m, **sections)
