"""Where a team starts: the line its UAVs leave the base from (sec. 6.1).

The paper lines its UAVs up across the direction to the fire. A team too long for the area
(many UAVs, or a base near its edge) is laid out in rows instead, each ``spacing_m`` ahead
of the last towards the fire and as long as the area allows (``box``: where a start point
may be); a team whose line fits starts exactly on the paper's line.
"""

from __future__ import annotations

import math

MAX_ROWS = 256


def start_line(
    base_m: tuple[float, float], toward_m: tuple[float, float], n: int, spacing_m: float,
    box: tuple[float, float, float, float] | None = None,
) -> list[tuple[float, float, float]]:  # fmt: skip
    """(east_m, north_m, yaw_rad) of ``n`` UAVs ``spacing_m`` apart on a line through
    ``base_m`` across the direction to ``toward_m``, each heading along that direction; with
    ``box`` (east_min, north_min, east_max, north_max), the rows that keep every point in
    it (fewer than ``n`` points when even ``MAX_ROWS`` rows cannot)."""
    be, bn = base_m
    yaw = math.atan2(toward_m[1] - bn, toward_m[0] - be)
    ahead, across = (math.cos(yaw), math.sin(yaw)), (-math.sin(yaw), math.cos(yaw))

    def row(k: int, m: int) -> list[tuple[float, float, float]]:
        ce, cn = be + k * spacing_m * ahead[0], bn + k * spacing_m * ahead[1]
        offsets = [(j - (m - 1) / 2.0) * spacing_m for j in range(m)]
        return [(ce + o * across[0], cn + o * across[1], yaw) for o in offsets]

    if box is None:
        return row(0, n)

    def fits(points: list[tuple[float, float, float]]) -> bool:
        return all(box[0] <= e <= box[2] and box[1] <= nn <= box[3] for e, nn, _ in points)

    out: list[tuple[float, float, float]] = []
    for k in range(MAX_ROWS):
        left = n - len(out)
        if left == 0:
            break
        m = left
        while m > 0 and not fits(row(k, m)):
            m -= 1
        out += row(k, m)
    return out
