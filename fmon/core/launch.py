"""Where a team starts: the line its UAVs leave the base from (sec. 6.1)."""

from __future__ import annotations

import math


def start_line(
    base_m: tuple[float, float], toward_m: tuple[float, float], n: int, spacing_m: float
) -> list[tuple[float, float, float]]:
    """(east_m, north_m, yaw_rad) of ``n`` UAVs ``spacing_m`` apart on a line through
    ``base_m`` across the direction to ``toward_m``, each heading along that direction."""
    be, bn = base_m
    yaw = math.atan2(toward_m[1] - bn, toward_m[0] - be)
    across = (-math.sin(yaw), math.cos(yaw))
    offsets = [(k - (n - 1) / 2.0) * spacing_m for k in range(n)]
    return [(be + o * across[0], bn + o * across[1], yaw) for o in offsets]
